//! Results over seeds: the run folders of a sweep (`scripts/sweep/sweep.py`), grouped by
//! system and learner, as mean ± std and min / max over seeds of the rollout RMSE and the
//! skill per h, with the trivial predictors hold and constvel beside them.
//!
//! A result in this field is a mean over seeds with its spread; one seed says little when
//! two learners are a few per cent apart. Each run folder holds its own evaluation
//! (`DIR/eval/eval.json`, written by `rlsysid eval` inside the sweep's task, so that the
//! evaluation runs where the training ran), and its training configuration
//! (`DIR/config.json`: the learner and the seed). This module only reads and aggregates:
//! nothing is trained or rolled out here.
//!
//! Why the sample standard deviation (n − 1): the seeds are a sample of the seeds a user
//! could have drawn, and with 3–5 of them the population form understates the spread by
//! 10–20 %. One seed has a spread of 0 and says so (n = 1 in every row).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use rlsysid_core::io::files;
use serde::{Deserialize, Serialize};

use super::plot::{rmse_vs_h, BandedLine, DashedLine, RmseVsH, YAxis};
use super::EvalReport;

/// Where a sweep's run keeps its evaluation, relative to the run folder.
pub const RUN_EVAL: &str = "eval/eval.json";
/// The run's training configuration (written by `rlsysid train`).
pub const RUN_CONFIG: &str = "config.json";
/// Larger than any eval.json of one model (per-episode rows included) on D4RL-size files.
const MAX_EVAL_BYTES: u64 = 512 << 20;
const MAX_CONFIG_BYTES: u64 = 16 << 20;
/// Folders below a given path searched for runs: OUT/system/learner-sN is depth 2.
const MAX_DEPTH: usize = 4;
/// More runs than any sweep here has; a bound so that a wrong path cannot walk a disk.
pub const MAX_RUNS: usize = 10_000;
/// The order learners are listed in, then any other alphabetically.
const LEARNER_ORDER: [&str; 3] = ["rollout", "sac", "sl"];

/// One run of a sweep: its learner, seed and evaluation.
#[derive(Clone, Debug)]
pub struct SeedRun {
    pub dir: PathBuf,
    pub learner: String,
    pub seed: u64,
    pub report: EvalReport,
}

/// Mean, sample standard deviation (n − 1; 0 for one value), min and max of n values.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    pub n: usize,
    pub mean: f64,
    pub std: f64,
    pub min: f64,
    pub max: f64,
}

impl Spread {
    /// None for no values.
    pub fn of(xs: &[f64]) -> Option<Spread> {
        let n = xs.len();
        if n == 0 {
            return None;
        }
        let mean = xs.iter().sum::<f64>() / n as f64;
        let std = if n > 1 {
            (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        let min = xs.iter().copied().fold(f64::INFINITY, f64::min);
        let max = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Some(Spread { n, mean, std, min, max })
    }
}

/// One learner at one h, over its seeds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeedRow {
    pub learner: String,
    pub horizon: usize,
    pub seeds: Vec<u64>,
    pub rmse: Spread,
    /// Skill against hold (1 − RMSE/RMSE_hold, in each run's own scaling).
    pub skill: Option<Spread>,
}

/// A trivial predictor at one h, over the runs (its value differs between runs only
/// where their scalers do, which the same training files do not).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrivialRow {
    pub predictor: String,
    pub horizon: usize,
    pub rmse: Spread,
}

/// A run as the report names it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunRef {
    pub learner: String,
    pub seed: u64,
    pub dir: String,
}

/// One system's table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SystemTable {
    pub env: String,
    /// The test data every run of this system was evaluated on.
    pub data: String,
    pub episodes: usize,
    pub horizons: Vec<usize>,
    pub learners: Vec<String>,
    /// Learners outer, horizons inner.
    pub rows: Vec<SeedRow>,
    pub trivial: Vec<TrivialRow>,
    pub runs: Vec<RunRef>,
}

impl SystemTable {
    pub fn row(&self, learner: &str, h: usize) -> Option<&SeedRow> {
        self.rows.iter().find(|r| r.learner == learner && r.horizon == h)
    }

    pub fn trivial_row(&self, predictor: &str, h: usize) -> Option<&TrivialRow> {
        self.trivial.iter().find(|r| r.predictor == predictor && r.horizon == h)
    }

    fn trivial_names(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for r in &self.trivial {
            if !out.contains(&r.predictor) {
                out.push(r.predictor.clone());
            }
        }
        out
    }
}

/// Everything `report.json` holds: one table per system, systems in name order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeedReport {
    pub systems: Vec<SystemTable>,
}

/// The run folders (holding [`RUN_EVAL`]) at or below each path, at most [`MAX_DEPTH`]
/// folders down, in path order; symbolic links are not followed.
pub fn find_runs(paths: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in paths {
        if !p.is_dir() {
            bail!("{} is not a folder (give run folders or a sweep's folder)", p.display());
        }
        let before = out.len();
        walk(p, 0, &mut out)?;
        if out.len() == before {
            bail!(
                "{} holds no run folder with {RUN_EVAL} (at most {MAX_DEPTH} folders down)",
                p.display()
            );
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}

fn walk(dir: &Path, depth: usize, out: &mut Vec<PathBuf>) -> anyhow::Result<()> {
    if dir.join(RUN_EVAL).is_file() {
        out.push(dir.to_path_buf());
        if out.len() > MAX_RUNS {
            bail!("more than {MAX_RUNS} run folders below the given paths");
        }
        return Ok(());
    }
    if depth == MAX_DEPTH {
        return Ok(());
    }
    let mut children = Vec::new();
    for entry in std::fs::read_dir(dir).with_context(|| format!("listing {}", dir.display()))? {
        let entry = entry.with_context(|| format!("listing {}", dir.display()))?;
        // file_type does not follow links: a link to a folder is not walked
        if entry.file_type().map(|t| t.is_dir()).unwrap_or(false) {
            children.push(entry.path());
        }
    }
    children.sort();
    for c in children {
        walk(&c, depth + 1, out)?;
    }
    Ok(())
}

/// Reads a run folder's learner and seed (config.json) and evaluation (eval/eval.json).
pub fn load_run(dir: &Path) -> anyhow::Result<SeedRun> {
    let config = files::read_text(&dir.join(RUN_CONFIG), "run configuration", MAX_CONFIG_BYTES)?;
    let config: serde_json::Value = serde_json::from_str(&config)
        .with_context(|| format!("{}: not a run configuration", dir.join(RUN_CONFIG).display()))?;
    let learner = config["algo"].as_str().map(str::to_string);
    let seed = config["seed"].as_u64();
    let (Some(learner), Some(seed)) = (learner, seed) else {
        bail!(
            "{}: no `algo` and `seed` (is this an rlsysid run's configuration?)",
            dir.join(RUN_CONFIG).display()
        );
    };
    let path = dir.join(RUN_EVAL);
    let text = files::read_text(&path, "evaluation (eval.json)", MAX_EVAL_BYTES)?;
    let report: EvalReport = serde_json::from_str(&text)
        .with_context(|| format!("{}: not an eval.json written by rlsysid eval", path.display()))?;
    if report.models.len() != 1 {
        bail!(
            "{}: evaluates {} models; a sweep run's evaluation has its own model only",
            path.display(),
            report.models.len()
        );
    }
    check_numbers(&report).with_context(|| format!("{}: not an evaluation rlsysid eval writes", path.display()))?;
    Ok(SeedRun {
        dir: dir.to_path_buf(),
        learner,
        seed,
        report,
    })
}

/// The largest RMSE an evaluation reports: the bound every model number has
/// ([`rlsysid_core::envs::MAX_MODEL_ABS`]); `eval` fails where a rollout goes beyond it.
const MAX_RMSE: f64 = rlsysid_core::envs::MAX_MODEL_ABS as f64;

/// Refuses an evaluation whose numbers `rlsysid eval` cannot have written: no horizon, an
/// RMSE that is negative, not finite or beyond [`MAX_RMSE`], a skill above 1 or not
/// finite. Checked where it is read, so that the report never averages such a number
/// into a mean of ± inf or a `std` of null.
fn check_numbers(r: &EvalReport) -> anyhow::Result<()> {
    if r.horizons.is_empty() {
        bail!("it has no horizon");
    }
    for e in r.entries.iter().chain(&r.trivial) {
        let at = || format!("{} at h = {}", e.model, e.horizon);
        for (what, x) in [
            ("mean", e.rmse.mean),
            ("std", e.rmse.std),
            ("min", e.rmse.min),
            ("max", e.rmse.max),
        ] {
            if !(0.0..=MAX_RMSE).contains(&x) {
                bail!(
                    "the RMSE {what} of {} is {}, not in [0, {MAX_RMSE:e}]",
                    at(),
                    rlsysid_core::error::shown(x)
                );
            }
        }
        if let Some(k) = e.skill {
            if !(-MAX_RMSE..=1.0).contains(&k) {
                bail!(
                    "the skill of {} is {}, not in [−{MAX_RMSE:e}, 1]",
                    at(),
                    rlsysid_core::error::shown(k)
                );
            }
        }
    }
    Ok(())
}

fn learner_rank(l: &str) -> (usize, String) {
    let k = LEARNER_ORDER
        .iter()
        .position(|x| *x == l)
        .unwrap_or(LEARNER_ORDER.len());
    (k, l.to_string())
}

/// Groups runs by system and learner; refuses two runs of one system, learner and seed,
/// and runs of one system evaluated on different data or horizons (their numbers would
/// not be comparable).
pub fn aggregate(runs: &[SeedRun]) -> anyhow::Result<SeedReport> {
    let mut by_env: BTreeMap<&str, Vec<&SeedRun>> = BTreeMap::new();
    for r in runs {
        by_env.entry(r.report.env.as_str()).or_default().push(r);
    }
    let mut systems = Vec::new();
    for (env, runs) in by_env {
        let first = runs[0];
        for r in &runs[1..] {
            let (a, b) = (&first.report, &r.report);
            let differs = if a.data != b.data || a.episodes != b.episodes {
                Some(format!(
                    "on different data ({} / {}): evaluate them on the same test files",
                    a.data, b.data
                ))
            } else if a.horizons != b.horizons {
                Some(format!("at different horizons ({:?} / {:?})", a.horizons, b.horizons))
            } else {
                None
            };
            if let Some(how) = differs {
                bail!(
                    "{} and {} are both {env} runs but were evaluated {how}",
                    first.dir.display(),
                    r.dir.display()
                );
            }
        }
        let mut seen: BTreeMap<(&str, u64), &Path> = BTreeMap::new();
        for r in &runs {
            if let Some(other) = seen.insert((r.learner.as_str(), r.seed), &r.dir) {
                bail!(
                    "{} and {} are both {env} {} seed {}: a seed counts once",
                    other.display(),
                    r.dir.display(),
                    r.learner,
                    r.seed
                );
            }
        }
        let mut learners: Vec<String> = runs.iter().map(|r| r.learner.clone()).collect();
        learners.sort_by_key(|l| learner_rank(l));
        learners.dedup();
        let horizons = first.report.horizons.clone();
        let mut rows = Vec::new();
        for l in &learners {
            let mine: Vec<&&SeedRun> = runs.iter().filter(|r| &r.learner == l).collect();
            for &h in &horizons {
                let mut rmse = Vec::new();
                let mut skill = Vec::new();
                let mut seeds = Vec::new();
                for r in &mine {
                    let label = &r.report.models[0].label;
                    let e = r.report.entry(label, h).with_context(|| {
                        format!("{}: no entry of {label} at h = {h}", r.dir.join(RUN_EVAL).display())
                    })?;
                    rmse.push(e.rmse.mean);
                    skill.extend(e.skill);
                    seeds.push(r.seed);
                }
                seeds.sort_unstable();
                // skill only where every seed has one (hold exact somewhere makes it None)
                let skill = if skill.len() == rmse.len() {
                    Spread::of(&skill)
                } else {
                    None
                };
                rows.push(SeedRow {
                    learner: l.clone(),
                    horizon: h,
                    seeds,
                    rmse: Spread::of(&rmse).expect("a learner of this system has a run"),
                    skill,
                });
            }
        }
        // trivial predictors: `hold@label` → `hold`, over every run of the system
        let mut trivial_vals: Vec<(String, usize, Vec<f64>)> = Vec::new();
        for r in &runs {
            for e in &r.report.trivial {
                let name = e.model.split('@').next().unwrap_or(&e.model).to_string();
                match trivial_vals.iter_mut().find(|(n, h, _)| *n == name && *h == e.horizon) {
                    Some((_, _, v)) => v.push(e.rmse.mean),
                    None => trivial_vals.push((name, e.horizon, vec![e.rmse.mean])),
                }
            }
        }
        let trivial = trivial_vals
            .into_iter()
            .filter_map(|(predictor, horizon, v)| {
                Spread::of(&v).map(|rmse| TrivialRow {
                    predictor,
                    horizon,
                    rmse,
                })
            })
            .collect();
        let mut refs: Vec<RunRef> = runs
            .iter()
            .map(|r| RunRef {
                learner: r.learner.clone(),
                seed: r.seed,
                dir: r.dir.display().to_string(),
            })
            .collect();
        refs.sort_by(|a, b| {
            learner_rank(&a.learner)
                .cmp(&learner_rank(&b.learner))
                .then(a.seed.cmp(&b.seed))
        });
        systems.push(SystemTable {
            env: env.to_string(),
            // the sweep gives its runs absolute paths, so that they hold on a cluster; the
            // table of a sweep in the repository then names the repository's file
            data: crate::provenance::below_cwd(&first.report.data),
            episodes: first.report.episodes.len(),
            horizons,
            learners,
            rows,
            trivial,
            runs: refs,
        });
    }
    Ok(SeedReport { systems })
}

fn cell(s: &Spread) -> String {
    if s.n > 1 {
        format!("{:.4} ± {:.4} ({:.4}–{:.4})", s.mean, s.std, s.min, s.max)
    } else {
        format!("{:.4}", s.mean)
    }
}

/// The tables as Markdown: per system, RMSE and skill over seeds per learner and h.
pub fn markdown(r: &SeedReport) -> String {
    let mut s = String::from("# Results over seeds\n\n");
    s.push_str(
        "Mean ± sample std (min–max) over seeds of each run's mean episode RMSE (scaled qpos) and of its skill against hold (1 − RMSE/RMSE_hold), on the system's test data; hold and constvel beside them.\n",
    );
    for t in &r.systems {
        let head = |s: &mut String, first: &str| {
            s.push_str(&format!("| {first} | seeds |"));
            for h in &t.horizons {
                s.push_str(&format!(" h = {h} |"));
            }
            s.push_str("\n|---|---|");
            for _ in &t.horizons {
                s.push_str("---|");
            }
            s.push('\n');
        };
        s.push_str(&format!(
            "\n## {} ({}, {} episodes)\n\n### RMSE\n\n",
            t.env, t.data, t.episodes
        ));
        head(&mut s, "learner");
        for l in &t.learners {
            let n = t.row(l, t.horizons[0]).map_or(0, |r| r.rmse.n);
            s.push_str(&format!("| {l} | {n} |"));
            for &h in &t.horizons {
                s.push_str(&format!(" {} |", t.row(l, h).map_or("–".into(), |r| cell(&r.rmse))));
            }
            s.push('\n');
        }
        for name in t.trivial_names() {
            s.push_str(&format!("| {name} (trivial) | – |"));
            for &h in &t.horizons {
                s.push_str(&format!(
                    " {} |",
                    t.trivial_row(&name, h)
                        .map_or("–".into(), |r| format!("{:.4}", r.rmse.mean))
                ));
            }
            s.push('\n');
        }
        s.push_str("\n### Skill against hold\n\n");
        head(&mut s, "learner");
        for l in &t.learners {
            let n = t.row(l, t.horizons[0]).map_or(0, |r| r.rmse.n);
            s.push_str(&format!("| {l} | {n} |"));
            for &h in &t.horizons {
                let c = t.row(l, h).and_then(|r| r.skill.as_ref()).map_or("–".into(), |sk| {
                    if sk.n > 1 {
                        format!("{:.3} ± {:.3} ({:.3}–{:.3})", sk.mean, sk.std, sk.min, sk.max)
                    } else {
                        format!("{:.3}", sk.mean)
                    }
                });
                s.push_str(&format!(" {c} |"));
            }
            s.push('\n');
        }
        s.push_str("\nRuns: ");
        let runs: Vec<String> = t
            .runs
            .iter()
            .map(|r| format!("{} s{} (`{}`)", r.learner, r.seed, r.dir))
            .collect();
        s.push_str(&runs.join(", "));
        s.push('\n');
    }
    s
}

/// One CSV for all systems: a row per system × learner (or trivial predictor) × h.
pub fn csv(r: &SeedReport) -> String {
    let mut s = String::from(
        "env,learner,horizon,seeds,rmse_mean,rmse_std,rmse_min,rmse_max,skill_mean,skill_std,skill_min,skill_max\n",
    );
    for t in &r.systems {
        for row in &t.rows {
            let sk = row.skill.map_or(",,,".to_string(), |k| {
                format!("{},{},{},{}", k.mean, k.std, k.min, k.max)
            });
            s.push_str(&format!(
                "{},{},{},{},{},{},{},{},{sk}\n",
                t.env, row.learner, row.horizon, row.rmse.n, row.rmse.mean, row.rmse.std, row.rmse.min, row.rmse.max
            ));
        }
        for row in &t.trivial {
            s.push_str(&format!(
                "{},{},{},,{},{},{},{},,,,\n",
                t.env, row.predictor, row.horizon, row.rmse.mean, row.rmse.std, row.rmse.min, row.rmse.max
            ));
        }
    }
    s
}

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow::anyhow!("drawing the seed plot: {e}")
}

/// RMSE against h for one system: each learner's mean over seeds with mean ± std shaded
/// (the paper's figure with the seeds' spread), hold and constvel dashed. The y axis is
/// logarithmic past a 20-fold spread of the means, as `error_vs_h.png`'s.
pub fn plot(t: &SystemTable) -> anyhow::Result<Vec<u8>> {
    let y = YAxis::fit(
        t.rows.iter().map(|r| (r.rmse.mean, r.rmse.std)),
        t.trivial.iter().map(|r| r.rmse.mean),
    );
    anyhow::ensure!(y.top.is_finite(), "an RMSE of {} is not finite", t.env);
    let lines = t
        .learners
        .iter()
        .map(|l| {
            let n = t.horizons.iter().find_map(|&h| t.row(l, h)).map_or(0, |r| r.rmse.n);
            BandedLine::over(format!("{l} (mean ± std, {n} seeds)"), &t.horizons, |h| {
                t.row(l, h).map(|r| (r.rmse.mean, r.rmse.std))
            })
        })
        .collect();
    let dashed = t
        .trivial_names()
        .iter()
        .map(|name| DashedLine::trivial(name, &t.horizons, |h| t.trivial_row(name, h).map(|r| r.rmse.mean)))
        .collect();
    let p = RmseVsH {
        caption: format!("{}: rollout RMSE vs h over seeds ({} runs)", t.env, t.runs.len()),
        horizons: &t.horizons,
        y,
        log_y_desc: "RMSE (log scale)",
        band_alpha: 0.2,
        lines,
        dashed,
        dashed_marks: false,
    };
    rmse_vs_h(&p, err)
}

/// The file name of a system's plot: `hopper.png` for Hopper.
pub fn plot_name(env: &str) -> String {
    let stem: String = env
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .collect::<String>()
        .to_lowercase();
    format!("{}.png", if stem.is_empty() { "system" } else { &stem })
}

/// Whether `name` is a file a report writes (the names `write_files` may replace and
/// clear in a report's folder): its tables; its plots are replaced, never cleared.
pub fn is_report_output(name: &str) -> bool {
    matches!(name, "report.json" | "report.md" | "report.csv")
}

/// Each system's plot file, in the order of `r.systems`: [`plot_name`], and where two
/// systems' names give one file (`Hopper` and `hopper`), the later ones numbered
/// (`hopper-2.png`), so that no plot overwrites another.
pub fn plot_names(r: &SeedReport) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for t in &r.systems {
        let base = plot_name(&t.env);
        let mut name = base.clone();
        let mut k = 1;
        while out.contains(&name) {
            k += 1;
            name = format!("{}-{k}.png", base.trim_end_matches(".png"));
        }
        out.push(name);
    }
    out
}

/// Every output of a report, rendered in memory: report.json, report.md, report.csv and a
/// plot per system.
pub fn render(r: &SeedReport) -> anyhow::Result<Vec<(String, Vec<u8>)>> {
    let mut files = vec![
        ("report.json".to_string(), serde_json::to_vec_pretty(r)?),
        ("report.md".to_string(), markdown(r).into_bytes()),
        ("report.csv".to_string(), csv(r).into_bytes()),
    ];
    for (t, name) in r.systems.iter().zip(plot_names(r)) {
        files.push((name, plot(t)?));
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_of_known_values() {
        // 1, 2, 3, 4: mean 2.5, sample variance 5/3
        let s = Spread::of(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!(s.n, 4);
        assert!((s.mean - 2.5).abs() < 1e-15);
        assert!((s.std - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert_eq!((s.min, s.max), (1.0, 4.0));
        let one = Spread::of(&[0.3]).unwrap();
        assert_eq!((one.n, one.mean, one.std, one.min, one.max), (1, 0.3, 0.0, 0.3, 0.3));
        assert!(Spread::of(&[]).is_none());
    }

    #[test]
    fn plot_names() {
        assert_eq!(plot_name("Hopper"), "hopper.png");
        assert_eq!(plot_name("HalfCheetah"), "halfcheetah.png");
        assert_eq!(plot_name("../x"), "x.png");
        assert_eq!(plot_name("/"), "system.png");
    }
}
