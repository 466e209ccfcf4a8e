//! Each training setting declared once: its field, type, default per preset and learner,
//! flag, help and valid range, in one [`settings!`](crate::settings) item next to the code
//! that reads it. From that one item come the configuration struct (and so `config.json`),
//! the presets, the `train LEARNER` flags with their help and defaults, the range checks,
//! and the flag a refused run's message names: adding a hyperparameter is one edit.
//!
//! Why a declaration and not clap's derive: a derived flag is one of nine hand-kept places a
//! setting lived in (the field, its default, the flag, its `apply` line, a JSON-pointer table
//! for the help's defaults, a flag-name table for errors, a field enum, its path and its
//! range check), three of which were copies of the configuration's shape that had to agree.
//! ripgrep's `flags/defs.rs` has one item per flag for the same reason.
//!
//! This module holds the machinery and the two choices every default depends on ([`Preset`],
//! [`Algo`]); the declarations live with their learners (`sac.rs`, `sl.rs`) and in
//! [`config`](super::config).

use serde::{Deserialize, Serialize};

/// The learner.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Algo {
    /// Soft Actor-Critic with quantile critics on the forward-model MDP (the paper).
    Sac,
    /// The paper's supervised baseline (§4.1): one-step MSE on true windows.
    Sl,
    /// Supervised on K-step bootstrapped rollouts of a state-delta model (not in the paper).
    Rollout,
}

impl Algo {
    /// Every learner, in the order help lists them.
    pub const ALL: [Algo; 3] = [Algo::Sac, Algo::Sl, Algo::Rollout];

    /// The name in files, messages and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Algo::Sac => "sac",
            Algo::Sl => "sl",
            Algo::Rollout => "rollout",
        }
    }
}

impl std::fmt::Display for Algo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A named starting configuration; every flag overrides it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// The paper's network and counts (≈ half a day on 2 cores for SAC).
    Paper,
    /// Small networks and short runs: minutes on 2 cores.
    Quick,
}

impl Preset {
    /// The name in files and messages.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Quick => "quick",
        }
    }
}

/// What a default may depend on: the preset and the learner.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Defaults {
    pub preset: Preset,
    pub algo: Algo,
}

impl Defaults {
    pub fn quick(self) -> bool {
        self.preset == Preset::Quick
    }
    pub fn rollout(self) -> bool {
        self.algo == Algo::Rollout
    }
}

/// Where a setting's value must lie.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Range {
    /// Every value of the type.
    Any,
    /// An integer in [lo, hi].
    Int(u64, u64),
    /// A finite real number between the bounds; `true` excludes the bound.
    Real {
        lo: f64,
        lo_open: bool,
        hi: f64,
        hi_open: bool,
    },
    /// Hidden layers: at most [`MAX_LAYERS`] layers of 1 to [`MAX_WIDTH`] units.
    Layers,
}

impl Range {
    /// [lo, hi].
    pub const fn closed(lo: f64, hi: f64) -> Self {
        Range::Real {
            lo,
            lo_open: false,
            hi,
            hi_open: false,
        }
    }
    /// (lo, hi].
    pub const fn open_closed(lo: f64, hi: f64) -> Self {
        Range::Real {
            lo,
            lo_open: true,
            hi,
            hi_open: false,
        }
    }
    /// [lo, hi).
    pub const fn closed_open(lo: f64, hi: f64) -> Self {
        Range::Real {
            lo,
            lo_open: false,
            hi,
            hi_open: true,
        }
    }
    /// 1 to [`MAX_COUNT`]: counts of iterations, rows, transitions.
    pub const COUNT: Range = Range::Int(1, MAX_COUNT as u64);
    /// 0 to [`MAX_COUNT`].
    pub const COUNT0: Range = Range::Int(0, MAX_COUNT as u64);

    /// What a value in the range is, for the message.
    fn expected(self) -> String {
        match self {
            Range::Any => "anything".into(),
            Range::Int(lo, hi) => format!("between {lo} and {hi}"),
            Range::Real {
                lo,
                lo_open,
                hi,
                hi_open,
            } => format!(
                "a number in {}{}, {}{}",
                if lo_open { "(" } else { "[" },
                rlsysid_core::error::shown(lo),
                rlsysid_core::error::shown(hi),
                if hi_open { ")" } else { "]" }
            ),
            Range::Layers => format!("at most {MAX_LAYERS} layers of 1 to {MAX_WIDTH} units"),
        }
    }

    /// Whether the real number `v` lies in the range: `Err(expected)` if not.
    fn real(self, v: f64) -> Result<(), String> {
        let ok = match self {
            Range::Any => true,
            Range::Int(lo, hi) => v.fract() == 0.0 && v >= lo as f64 && v <= hi as f64,
            Range::Real {
                lo,
                lo_open,
                hi,
                hi_open,
            } => v.is_finite() && if lo_open { v > lo } else { v >= lo } && if hi_open { v < hi } else { v <= hi },
            Range::Layers => false,
        };
        if ok {
            Ok(())
        } else {
            Err(self.expected())
        }
    }
}

/// Most iterations (episodes, rounds) and most transitions in a buffer: far above any run
/// this program can finish, low enough that counts times sizes stay exact in u64.
pub const MAX_COUNT: usize = 1_000_000_000;
/// Widest layer accepted (the paper's is 512).
pub const MAX_WIDTH: usize = 1 << 16;
/// Deepest network accepted (the paper's has 6 hidden layers).
pub const MAX_LAYERS: usize = 64;

/// A setting outside its range: the message names the setting by its path in
/// `config.json`; the CLI names it by its flag instead.
#[derive(Clone, Debug, PartialEq)]
pub struct OutOfRange {
    /// The setting's path (`sac.gamma`).
    pub path: &'static str,
    /// What it must be ("between 1 and 4096", "a number in [0, 1)").
    pub expected: String,
    /// What it is, as written.
    pub value: String,
}

/// A type a setting can have: how a flag's text becomes one, and how it meets a range.
pub trait Value: Sized {
    /// A switch (a flag without a value that sets `true`).
    const SWITCH: bool = false;
    /// Parses a flag's text; `Err`: why not, for clap's message.
    fn parse(s: &str) -> Result<Self, String>;
    /// `Err((expected, value as written))` where the value is outside `range`.
    fn within(&self, range: Range) -> Result<(), (String, String)>;
}

fn parsed<T: std::str::FromStr>(s: &str, what: &str) -> Result<T, String> {
    s.trim().parse().map_err(|_| format!("`{s}` is not {what}"))
}

macro_rules! integer_value {
    ($($t:ty),*) => {$(
        impl Value for $t {
            fn parse(s: &str) -> Result<Self, String> {
                parsed(s, "a whole number ≥ 0")
            }
            fn within(&self, range: Range) -> Result<(), (String, String)> {
                range.real(*self as f64).map_err(|e| (e, self.to_string()))
            }
        }
    )*};
}
integer_value!(usize, u64);

macro_rules! real_value {
    ($($t:ty),*) => {$(
        impl Value for $t {
            fn parse(s: &str) -> Result<Self, String> {
                parsed(s, "a number")
            }
            fn within(&self, range: Range) -> Result<(), (String, String)> {
                // 1e308 as written, not as 309 digits
                range.real(*self as f64).map_err(|e| (e, rlsysid_core::error::shown(*self as f64)))
            }
        }
    )*};
}
real_value!(f64, f32);

impl Value for bool {
    const SWITCH: bool = true;
    fn parse(s: &str) -> Result<Self, String> {
        parsed(s, "true or false")
    }
    fn within(&self, _: Range) -> Result<(), (String, String)> {
        Ok(())
    }
}

/// Hidden layers, `512,512,512` on the command line.
impl Value for Vec<usize> {
    fn parse(s: &str) -> Result<Self, String> {
        s.split(',')
            .map(|w| parsed(w, "a list of layer widths such as 128,128,128"))
            .collect()
    }
    fn within(&self, range: Range) -> Result<(), (String, String)> {
        if range != Range::Layers {
            return Ok(());
        }
        if self.len() > MAX_LAYERS {
            return Err((format!("at most {MAX_LAYERS} layers"), format!("{} layers", self.len())));
        }
        match self.iter().find(|&&w| !(1..=MAX_WIDTH).contains(&w)) {
            Some(w) => Err((format!("layers of between 1 and {MAX_WIDTH} units"), w.to_string())),
            None => Ok(()),
        }
    }
}

/// An optional number: `none` on the command line.
impl<T: Value> Value for Option<T> {
    fn parse(s: &str) -> Result<Self, String> {
        if s.trim() == "none" {
            return Ok(None);
        }
        T::parse(s).map(Some).map_err(|e| format!("{e} (nor `none`)"))
    }
    fn within(&self, range: Range) -> Result<(), (String, String)> {
        self.as_ref().map_or(Ok(()), |v| v.within(range))
    }
}

/// A choice: the names clap's `ValueEnum` gives it (`state-delta`).
#[macro_export]
macro_rules! setting_choice {
    ($($t:ty),*) => {$(
        impl $crate::learn::settings::Value for $t {
            fn parse(s: &str) -> Result<Self, String> {
                <$t as clap::ValueEnum>::from_str(s.trim(), false).map_err(|_| {
                    let names: Vec<String> = <$t as clap::ValueEnum>::value_variants()
                        .iter()
                        .filter_map(|v| clap::ValueEnum::to_possible_value(v).map(|p| p.get_name().to_string()))
                        .collect();
                    format!("`{s}` is not one of {}", names.join(", "))
                })
            }
            fn within(&self, _: $crate::learn::settings::Range) -> Result<(), (String, String)> {
                Ok(())
            }
        }
    )*};
}
crate::setting_choice!(rlsysid_core::Dynamics, rlsysid_core::RewardKind);

/// One declared setting, as the command line and the messages see it.
#[derive(Clone, Copy, Debug)]
pub struct Setting {
    /// The field's name in its struct.
    pub name: &'static str,
    /// Its path in `config.json` (`sac.gamma`; `seed` for the flattened run settings).
    pub path: &'static str,
    /// The flag's long name (`gamma` for `--gamma`); `None`: set by the learner only.
    pub flag: Option<&'static str>,
    /// The doc comment: the flag's help (first line short, the rest long).
    pub help: &'static str,
    /// A switch: the flag takes no value.
    pub switch: bool,
    /// The learners whose `train LEARNER` has the flag.
    pub learners: &'static [Algo],
    /// Whether a flag's text parses as the setting's type (`Err`: why not).
    pub check_text: fn(&str) -> Result<(), String>,
}

impl Setting {
    /// `--gamma`, or the path where the setting has no flag.
    pub fn shown(&self) -> String {
        self.flag
            .map_or_else(|| self.path.replace('_', " "), |f| format!("--{f}"))
    }
}

/// A struct of declared settings (made by [`settings!`](crate::settings)).
pub trait Declared: Sized {
    /// Its settings, in the order help lists them.
    const SETTINGS: &'static [Setting];
    /// Every setting at its default for the preset and learner.
    fn defaults(d: Defaults) -> Self;
    /// Sets setting `name` from a flag's text (a switch's text is `true`).
    fn set(&mut self, name: &str, text: &str) -> Result<(), String>;
    /// Setting `name`'s value as `config.json` holds it.
    fn get(&self, name: &str) -> serde_json::Value;
    /// Every setting within its range.
    fn check(&self) -> Result<(), OutOfRange>;
}

/// Declares settings: a struct whose fields each carry their doc (the help), default
/// (a function of [`Defaults`]), flag (`Some("long-name")` or `None`), [`Range`] and the
/// learners that have the flag; or, with `impl`, the same for a struct defined elsewhere
/// (the core's `ModelConfig`, whose other fields keep their `Default`).
///
/// ```ignore
/// settings! {
///     /// SAC's hyperparameters.
///     pub struct SacConfig in "sac." {
///         /// Discount γ in [0, 1).
///         gamma: f64 = |_| 0.99, Some("gamma"), Range::closed_open(0.0, 1.0), &[Algo::Sac];
///     }
/// }
/// ```
#[macro_export]
macro_rules! settings {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident in $group:literal {
            $(
                $(#[doc = $doc:literal])+
                $(#[serde($($serde:tt)*)])*
                $field:ident: $ty:ty = $default:expr, $flag:expr, $range:expr, $learners:expr;
            )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
        $vis struct $name {
            $(
                $(#[doc = $doc])+
                $(#[serde($($serde)*)])*
                pub $field: $ty,
            )*
        }
        $crate::settings!(@impl $name, $group, { $( $(#[doc = $doc])+ $field: $ty = $default, $flag, $range, $learners; )* }, {});
    };
    (
        impl $name:ident in $group:literal {
            $(
                $(#[doc = $doc:literal])+
                $field:ident: $ty:ty = $default:expr, $flag:expr, $range:expr, $learners:expr;
            )*
        }
    ) => {
        $crate::settings!(@impl $name, $group, { $( $(#[doc = $doc])+ $field: $ty = $default, $flag, $range, $learners; )* }, { ..Default::default() });
    };
    (@impl $name:path, $group:literal, {
        $( $(#[doc = $doc:literal])+ $field:ident: $ty:ty = $default:expr, $flag:expr, $range:expr, $learners:expr; )*
    }, { $($rest:tt)* }) => {
        impl $crate::learn::settings::Declared for $name {
            const SETTINGS: &'static [$crate::learn::settings::Setting] = &[$(
                $crate::learn::settings::Setting {
                    name: stringify!($field),
                    path: concat!($group, stringify!($field)),
                    flag: $flag,
                    help: concat!($($doc, "\n"),+),
                    switch: <$ty as $crate::learn::settings::Value>::SWITCH,
                    learners: $learners,
                    check_text: |t| <$ty as $crate::learn::settings::Value>::parse(t).map(|_| ()),
                },
            )*];

            fn defaults(d: $crate::learn::settings::Defaults) -> Self {
                Self {
                    $( $field: {
                        let f: fn($crate::learn::settings::Defaults) -> $ty = $default;
                        f(d)
                    }, )*
                    $($rest)*
                }
            }

            fn set(&mut self, name: &str, text: &str) -> Result<(), String> {
                match name {
                    $( stringify!($field) => {
                        self.$field = <$ty as $crate::learn::settings::Value>::parse(text)?;
                        Ok(())
                    } )*
                    _ => Err(format!("no setting `{name}` in {}", $group)),
                }
            }

            fn get(&self, name: &str) -> serde_json::Value {
                match name {
                    $( stringify!($field) => serde_json::to_value(&self.$field).unwrap_or_default(), )*
                    _ => serde_json::Value::Null,
                }
            }

            fn check(&self) -> Result<(), $crate::learn::settings::OutOfRange> {
                $(
                    <$ty as $crate::learn::settings::Value>::within(&self.$field, $range).map_err(|(expected, value)| {
                        $crate::learn::settings::OutOfRange {
                            path: concat!($group, stringify!($field)),
                            expected,
                            value,
                        }
                    })?;
                )*
                Ok(())
            }
        }
    };
}

/// A configuration value as a flag takes it: `128,128,128`, `state-delta`, `none`.
pub fn shown(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::Null => "none".into(),
        serde_json::Value::String(s) => s.replace('_', "-"),
        serde_json::Value::Array(xs) => xs.iter().map(shown).collect::<Vec<_>>().join(","),
        // an f32 setting's 0.1 reaches JSON as 0.10000000149011612: shown as the f32 it is
        serde_json::Value::Number(n) if n.is_f64() => match n.as_f64() {
            Some(x) if (x as f32) as f64 == x => format!("{}", x as f32),
            _ => n.to_string(),
        },
        v => v.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_parse_and_meet_their_ranges() {
        assert_eq!(<Option<f64>>::parse("none"), Ok(None));
        assert_eq!(<Option<f64>>::parse("-1.5"), Ok(Some(-1.5)));
        assert!(<Option<f64>>::parse("x").is_err());
        assert_eq!(<Vec<usize>>::parse("4,5"), Ok(vec![4, 5]));
        assert!(<Vec<usize>>::parse("4,-5").is_err());
        assert_eq!(
            0.99f64.within(Range::closed_open(0.0, 1.0)),
            Ok(()),
            "γ = 0.99 is in [0, 1)"
        );
        let (expected, value) = 1.0f64.within(Range::closed_open(0.0, 1.0)).unwrap_err();
        assert_eq!((expected.as_str(), value.as_str()), ("a number in [0, 1)", "1"));
        assert!(f64::NAN.within(Range::closed(0.0, 1.0)).is_err());
        assert_eq!(0usize.within(Range::COUNT).unwrap_err().0, "between 1 and 1000000000");
        assert!(vec![1usize; 65].within(Range::Layers).is_err());
        assert!(vec![0usize].within(Range::Layers).is_err());
        assert!(vec![512usize; 6].within(Range::Layers).is_ok());
        assert_eq!(
            rlsysid_core::Dynamics::parse("state-delta"),
            Ok(rlsysid_core::Dynamics::StateDelta)
        );
        assert!(rlsysid_core::Dynamics::parse("both")
            .unwrap_err()
            .contains("position-delta"));
    }
}
