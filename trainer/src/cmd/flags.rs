//! The declared training settings ([`rlsysid::learn::settings`]) as `train LEARNER` flags:
//! one clap argument per setting a learner has, its help the declaration's doc with the
//! presets' defaults appended, its text checked by the setting's own parser; the values
//! given become [`Overrides`]; a refused configuration's message names the flags.
//!
//! Nothing here lists a setting: every flag, default, range and help comes from the one
//! declaration of its setting, so a new hyperparameter is a new line there and nothing here.

use std::ffi::OsString;

use clap::parser::ValueSource;
use clap::{Arg, ArgAction, ArgMatches, Command};
use rlsysid::learn::limits::field;
use rlsysid::learn::settings::{shown, Declared, Setting};
use rlsysid::learn::{Algo, Group, Preset, TrainConfig};

/// The settings a learner's command line gave, as their flags' texts.
#[derive(Clone, Debug, Default)]
pub struct Overrides(pub Vec<(Group, &'static Setting, String)>);

impl Overrides {
    /// Those of `group`.
    pub fn of(&self, group: Group) -> impl Iterator<Item = &(Group, &'static Setting, String)> {
        self.0.iter().filter(move |(g, _, _)| *g == group)
    }

    /// Sets every given setting of the groups `keep` accepts in `c`.
    pub fn apply(&self, c: &mut TrainConfig, keep: impl Fn(Group) -> bool) -> anyhow::Result<()> {
        for (g, s, text) in self.0.iter().filter(|(g, _, _)| keep(*g)) {
            c.set(*g, s.name, text)
                .map_err(|e| anyhow::anyhow!("{}: {e}", s.shown()))?;
        }
        Ok(())
    }
}

/// The learner a subcommand name names.
pub fn algo_of(name: &str) -> Option<Algo> {
    Algo::ALL.into_iter().find(|a| a.name() == name)
}

/// A setting's clap id: its path, unique across learners (`sac.batch_size`, `sl.batch_size`).
fn id(s: &Setting) -> &'static str {
    s.path
}

/// The settings of `algo` that are flags.
fn flags(algo: Algo) -> impl Iterator<Item = (Group, &'static Setting, &'static str)> {
    TrainConfig::settings(algo).filter_map(|(g, s)| s.flag.map(|f| (g, s, f)))
}

/// `[default: X]`, or `[quick: X, paper: Y]` where the presets differ: the defaults the run
/// would get, read from the declarations through the configuration they make.
fn default_shown(algo: Algo, group: Group, s: &Setting) -> String {
    let [q, p] = [Preset::Quick, Preset::Paper].map(|preset| {
        let mut c = TrainConfig::for_learner(preset, algo);
        c.bound_checkpoint_interval();
        if group == Group::SacWarmStart {
            c.start_from(String::new());
        }
        shown(&c.get(group, s.name))
    });
    if q == p {
        format!("[default: {q}]")
    } else {
        format!("[quick: {q}, paper: {p}]")
    }
}

/// The clap arguments of `algo`'s settings, each with its help and defaults.
pub fn args(algo: Algo) -> Vec<Arg> {
    flags(algo)
        .map(|(g, s, long)| arg(s, long, g.heading(), &default_shown(algo, g, s)))
        .collect()
}

/// The clap argument of setting `s`: `--long`, its doc as help with `defaults` after it.
fn arg(s: &Setting, long: &'static str, heading: &'static str, defaults: &str) -> Arg {
    let help: Vec<&str> = s.help.lines().map(str::trim).collect();
    let short = help
        .iter()
        .take_while(|l| !l.is_empty())
        .copied()
        .collect::<Vec<_>>()
        .join(" ");
    let long_help = help.join(" ").trim().to_string();
    let arg = Arg::new(id(s))
        .long(long)
        .help_heading(heading)
        .help(format!("{short} {defaults}"))
        .long_help(format!("{long_help} {defaults}"));
    if s.switch {
        return arg.action(ArgAction::SetTrue);
    }
    let check = s.check_text;
    arg.action(ArgAction::Set)
        .value_name("VALUE")
        // `--lr -1` is a value for the range check to name, not a flag `-1`
        .allow_negative_numbers(true)
        .value_parser(move |t: &str| check(t).map(|()| t.to_string()))
}

/// The settings given on the command line of `algo`'s subcommand.
pub fn given(algo: Algo, m: &ArgMatches) -> Overrides {
    Overrides(
        flags(algo)
            .filter(|(_, s, _)| m.value_source(id(s)) == Some(ValueSource::CommandLine))
            .map(|(g, s, _)| {
                let text = if s.switch {
                    "true".to_string()
                } else {
                    m.get_one::<String>(id(s)).cloned().unwrap_or_default()
                };
                (g, s, text)
            })
            .collect(),
    )
}

/// The flag that sets `path` (a field a refusal names), for the one-line message: a
/// declared setting's `--flag`, else the run's own flags.
pub fn flag_of(path: &str) -> String {
    let declared = Algo::ALL
        .into_iter()
        .flat_map(TrainConfig::settings)
        .find(|(_, s)| s.path == path);
    if let Some((_, s)) = declared {
        return s.flag.map_or_else(|| s.name.replace('_', " "), |f| format!("--{f}"));
    }
    match path {
        field::THREADS => "--threads",
        field::INIT => "the --init-from model",
        field::DATA => "--data",
        field::EVAL_DATA => "--eval-data",
        field::FORCE_THREADS => "--force-threads",
        field::MAX_BYTES => "--max-memory",
        other => other,
    }
    .into()
}

/// The learners whose `train LEARNER` has flag `--long`.
fn owners(long: &str) -> Vec<&'static str> {
    Algo::ALL
        .into_iter()
        .filter(|&a| flags(a).any(|(_, _, f)| f == long))
        .map(Algo::name)
        .collect()
}

/// A one-line message for a parse error of `train` that clap would explain in several
/// lines or in the wrong terms: a flag of another learner (naming the learners that have
/// it), or a flag `--resume` would not apply. `None`: clap's own message is right.
pub fn explain_parse_error(argv: &[OsString], e: &clap::Error) -> Option<String> {
    use clap::error::{ContextKind, ContextValue, ErrorKind};
    if e.kind() != ErrorKind::UnknownArgument || argv.get(1).is_none_or(|c| c != "train") {
        return None;
    }
    let Some(ContextValue::String(arg)) = e.get(ContextKind::InvalidArg) else {
        return None;
    };
    let name = arg.split('=').next().unwrap_or(arg);
    let long = name.strip_prefix("--")?;
    let learner = argv.get(2).and_then(|a| a.to_str()).filter(|a| algo_of(a).is_some());
    let Some(learner) = learner else {
        return resume_refusal(argv);
    };
    if long == "resume" {
        return Some(format!(
            "--resume continues a run of any learner with its own settings: `rlsysid train --resume DIR`, without `{learner}`"
        ));
    }
    let owners: Vec<_> = owners(long).into_iter().filter(|o| *o != learner).collect();
    if owners.is_empty() {
        return None;
    }
    let learners = if owners.len() == 1 { "learner" } else { "learners" };
    Some(format!(
        "{name} is a flag of the {} {learners}, not of {learner} (`rlsysid train {learner} --help` lists its flags)",
        owners.join(" and ")
    ))
}

/// The flags `train --resume DIR …` will not apply, all of them in one line (`None`: not
/// a resume).
fn resume_refusal(argv: &[OsString]) -> Option<String> {
    const TAKEN: [&str; 5] = [
        "--resume",
        "--stop-after",
        "--threads",
        "--force-threads",
        "--no-progress",
    ];
    let args: Vec<String> = argv.iter().map(|a| a.to_string_lossy().into_owned()).collect();
    let at = args
        .iter()
        .position(|a| a == "--resume" || a.starts_with("--resume="))?;
    let dir = match args[at].strip_prefix("--resume=") {
        Some(d) => d.to_string(),
        None => args.get(at + 1).cloned().unwrap_or_else(|| "DIR".into()),
    };
    let refused: Vec<&str> = args
        .iter()
        .filter(|a| a.starts_with("--"))
        .map(|a| a.split('=').next().unwrap_or(a))
        .filter(|a| !TAKEN.contains(a))
        .collect();
    Some(format!(
        "--resume {dir} continues the run's saved configuration and data; {} would not apply (only --stop-after, --threads, --force-threads and --no-progress may be given with --resume)",
        refused.join(", ")
    ))
}

/// The flags of a declared struct outside `train` (the offline learner's): one argument
/// per setting with a flag, its help the declaration's doc and `defaults`' value.
pub fn declared_args<T: Declared>(defaults: &T, heading: &'static str) -> Vec<Arg> {
    T::SETTINGS
        .iter()
        .filter_map(|s| {
            let long = s.flag?;
            Some(arg(
                s,
                long,
                heading,
                &format!("[default: {}]", shown(&defaults.get(s.name))),
            ))
        })
        .collect()
}

/// Sets in `c` every setting of `T` given on the command line `m`; returns their flags
/// (a resumed run refuses them).
pub fn apply_declared<T: Declared>(c: &mut T, m: &ArgMatches) -> anyhow::Result<Vec<String>> {
    let mut given = Vec::new();
    for s in T::SETTINGS {
        if m.try_get_raw(id(s)).is_err() || m.value_source(id(s)) != Some(ValueSource::CommandLine) {
            continue;
        }
        let text = if s.switch {
            "true".to_string()
        } else {
            m.get_one::<String>(id(s)).cloned().unwrap_or_default()
        };
        c.set(s.name, &text)
            .map_err(|e| anyhow::anyhow!("{}: {e}", s.shown()))?;
        given.push(s.shown());
    }
    Ok(given)
}

/// `cmd` (a learner's subcommand, named for it) with its settings' flags.
pub fn with_settings(cmd: Command) -> Command {
    match algo_of(cmd.get_name()) {
        Some(algo) => cmd.args(args(algo)),
        None => cmd,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The defaults help shows are the presets' (quick 120 rounds for rollout, paper 300).
    #[test]
    fn help_shows_the_preset_defaults() {
        let help = |algo: Algo, long: &str| {
            let a = args(algo).into_iter().find(|a| a.get_long() == Some(long)).unwrap();
            a.get_help().unwrap().to_string()
        };
        assert!(help(Algo::Rollout, "rounds").ends_with("[quick: 120, paper: 300]"));
        assert!(help(Algo::Sac, "gamma").ends_with("[default: 0.99]"));
        assert!(help(Algo::Sac, "batch-size").ends_with("[quick: 256, paper: 1024]"));
        assert!(help(Algo::Sl, "batch-size").ends_with("[default: 1024]"));
        assert!(help(Algo::Sac, "critic-warmup").ends_with("[default: 20]"));
        assert!(help(Algo::Rollout, "state-clamp").ends_with("[default: 0.1]"));
        assert_eq!(flag_of("sac.gamma"), "--gamma");
        assert_eq!(flag_of("model.delta_margin"), "delta margin");
        assert_eq!(owners("dynamics"), ["sac", "rollout"]);
    }

    rlsysid::settings! {
        /// A learner's settings with one more hyperparameter than any real one.
        struct Extra in "extra." {
            /// Momentum β of a new optimiser, in [0, 1).
            beta: f64 = |d| if d.quick() { 0.5 } else { 0.9 }, Some("beta"), rlsysid::learn::settings::Range::closed_open(0.0, 1.0), &[Algo::Sac];
        }
    }

    /// Adding a hyperparameter is one edit: the one declaration above is the flag with its
    /// help and the presets' defaults, the range a refusal names by the flag, and the field
    /// `config.json` holds, through the same code as every real setting.
    #[test]
    fn one_declaration_is_the_flag_the_range_and_the_saved_field() {
        use rlsysid::learn::settings::{Declared, Defaults};
        let (s, quick) = (
            &Extra::SETTINGS[0],
            Defaults {
                preset: Preset::Quick,
                algo: Algo::Sac,
            },
        );
        let paper = Defaults {
            preset: Preset::Paper,
            ..quick
        };
        let shown = |d| super::shown(&Extra::defaults(d).get("beta"));
        let defaults = format!("[quick: {}, paper: {}]", shown(quick), shown(paper));
        let cmd = Command::new("sac").arg(arg(s, s.flag.unwrap(), "Extra", &defaults));
        let help = cmd.clone().render_help().to_string();
        assert!(help.contains("--beta <VALUE>"), "{help}");
        assert!(
            help.contains("Momentum β of a new optimiser, in [0, 1). [quick: 0.5, paper: 0.9]"),
            "{help}"
        );
        // a value of the wrong type is clap's usage error; one out of range is the check's
        assert!(cmd.clone().try_get_matches_from(["sac", "--beta", "x"]).is_err());
        let m = cmd.try_get_matches_from(["sac", "--beta", "1.5"]).unwrap();
        let mut c = Extra::defaults(quick);
        c.set("beta", m.get_one::<String>("extra.beta").unwrap()).unwrap();
        let e: rlsysid::learn::ConfigError = c.check().unwrap_err().into();
        let msg = e.render(&|path| {
            if path == s.path {
                format!("--{}", s.flag.unwrap())
            } else {
                path.into()
            }
        });
        assert_eq!(msg, "--beta must be a number in [0, 1), not 1.5");
        assert_eq!(serde_json::to_value(&c).unwrap(), serde_json::json!({"beta": 1.5}));
    }
}
