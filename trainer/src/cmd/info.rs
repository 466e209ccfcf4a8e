//! `rlsysid info FILE...`: what a dataset holds, before training on it: format, env, dt,
//! dimensions, episodes and their lengths (what the `--min-len` filter will keep), value
//! ranges, and whether the observations agree with the positions (the consistency check).

use std::path::PathBuf;

use rlsysid::data::{inspect, FileInfo};
use rlsysid_core::EnvKind;

/// Arguments of `rlsysid info`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// D4RL v2 .hdf5 files, Minari main_data.hdf5 files or Minari dataset directories.
    #[arg(required = true, num_args = 1..)]
    pub files: Vec<PathBuf>,
    /// Print one JSON document (an array, one object per file) instead of text.
    #[arg(long)]
    pub json: bool,
    /// The env, for files that do not say (Walker2d and HalfCheetah share dimensions).
    #[arg(long, value_parser = parse_env)]
    pub env: Option<EnvKind>,
}

/// Parses `--env` (Hopper, walker2d, halfcheetah-medium-v2, ...).
pub fn parse_env(s: &str) -> Result<EnvKind, String> {
    EnvKind::parse(s).ok_or_else(|| format!("unknown env `{s}`; known: Hopper, Walker2d, HalfCheetah"))
}

/// Runs the command: every file is described; a file that cannot be read is reported and
/// makes the exit status non-zero, after the others have been shown.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let mut failed = Vec::new();
    let mut json = Vec::new();
    for (i, path) in args.files.iter().enumerate() {
        match inspect(path, args.env) {
            Ok(info) => {
                if args.json {
                    json.push(serde_json::to_value(&info)?);
                } else {
                    out(&format!("{}{}", if i > 0 { "\n" } else { "" }, text(&info)))?;
                }
            }
            Err(e) => {
                if args.json {
                    json.push(serde_json::json!({ "path": path.display().to_string(), "error": e.to_string() }));
                } else if args.files.len() > 1 {
                    // with one file the final error is this line; printed here too it came twice
                    eprintln!("error: {e}");
                }
                failed.push(e.to_string());
            }
        }
    }
    if args.json {
        out(&format!("{}\n", serde_json::to_string_pretty(&json)?))?;
    }
    match failed.len() {
        0 => Ok(()),
        1 if args.files.len() == 1 => anyhow::bail!("{}", failed[0]),
        n => anyhow::bail!("{n} of {} files could not be read (see above)", args.files.len()),
    }
}

/// Writes to stdout; a closed pipe (`rlsysid info F | head`) is not an error.
fn out(s: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut o = std::io::stdout().lock();
    match o.write_all(s.as_bytes()).and_then(|_| o.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => Ok(r?),
    }
}

/// The human-readable description of one file.
fn text(i: &FileInfo) -> String {
    let mut s = String::new();
    let mut line = |l: String| {
        s.push_str(&l);
        s.push('\n');
    };
    line(i.path.clone());
    line(format!("  format       {}", i.format));
    match (&i.env, &i.env_problem) {
        (Some(e), _) => line(format!("  env          {e}")),
        (None, Some(p)) => line(format!("  env          unknown: {p}")),
        (None, None) => line("  env          unknown".into()),
    }
    line(match i.dt {
        Some(dt) => format!(
            "  dt           {dt} s ({})",
            if i.dt_from_file {
                "from the file"
            } else {
                "the env's default"
            }
        ),
        None => "  dt           unknown".into(),
    });
    line(format!(
        "  dims         obs {}, act {}, nq {}, nv {}",
        i.obs_dim, i.act_dim, i.nq, i.nv
    ));
    line(format!("  rows         {}", i.rows));
    let l = &i.lengths;
    line(format!(
        "  episodes     {}  (length min {} / median {} / max {})",
        i.episodes, l.min, l.median, l.max
    ));
    line(format!(
        "  >= 100 rows  {} episodes, {} rows;  >= 500 rows  {} episodes, {} rows",
        l.at_least_100, l.rows_in_at_least_100, l.at_least_500, l.rows_in_at_least_500
    ));
    for lv in &i.levels {
        let n = |x: Option<u64>| x.map_or("?".into(), |v| v.to_string());
        let f = |x: Option<f64>, d: usize| x.map_or("?".into(), |v| format!("{v:.d$}"));
        line(format!(
            "  level        {:<14} {} episodes, {} rows, return {} (normalised {})",
            lv.name,
            n(lv.episodes),
            n(lv.rows),
            f(lv.return_mean, 0),
            f(lv.normalised, 1)
        ));
    }
    let c = &i.consistency;
    line(match (c.checked, c.passed, &c.problem) {
        (true, true, _) => format!(
            "  consistency  passed: observations == {} ({})",
            c.layout.as_deref().unwrap_or("?"),
            c.tolerance
        ),
        (_, _, Some(p)) => format!("  consistency  FAILED: {p}"),
        _ => "  consistency  not checked".into(),
    });
    if i.ranges.is_empty() {
        line("  ranges       none (no rows)".into());
        return s;
    }
    line("  ranges".into());
    let w = i.ranges.iter().map(|r| r.name.len()).max().unwrap_or(0);
    for r in &i.ranges {
        line(format!(
            "    {:<7} {:<w$}  [{:>10.4}, {:>10.4}]",
            r.group, r.name, r.min, r.max
        ));
    }
    s
}
