//! The MuJoCo systems the project knows: their dimensions, time step and variable names
//! (docs/method.md §1.3), so files can be recognised and variables labelled.

use serde::{Deserialize, Serialize};

/// The largest magnitude a position, velocity or action of an episode may have. No state of
/// these systems comes near it (their positions are metres and radians, velocities tens per
/// second, actions in [−1, 1]); the bound is what keeps every rollout, metric and plot of
/// the episode finite in f32 (a qpos of 3 × 10³⁸ once made the error plot's axis loop for
/// ever, and squares of values above ≈ 10¹⁹ overflow f32).
pub const MAX_ABS_VALUE: f32 = 1e6;

/// The largest magnitude of a number in a model (weights, scaler bounds, Δ ranges, the
/// hedge): far above any trained model's (|w| < 10³) and the Δ ranges fitted on episodes
/// within [`MAX_ABS_VALUE`], far below where one layer overflows f32 (a weight of
/// 3 × 10³⁸ made every prediction NaN).
pub const MAX_MODEL_ABS: f32 = 1e9;

/// The widths of a system's rows: positions (nq), velocities (nv), actions (na).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Dims {
    pub nq: usize,
    pub nv: usize,
    pub na: usize,
}

impl Dims {
    /// Size of the Gymnasium (and D4RL) observation with the current x position excluded:
    /// qpos[1:] ‖ qvel, nq − 1 + nv.
    pub fn obs_dim(self) -> usize {
        self.nq - 1 + self.nv
    }
}

/// A known MuJoCo locomotion system.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum EnvKind {
    Hopper,
    Walker2d,
    HalfCheetah,
}

impl EnvKind {
    /// Every known env, in a fixed order.
    pub const ALL: [EnvKind; 3] = [EnvKind::Hopper, EnvKind::Walker2d, EnvKind::HalfCheetah];

    /// The canonical name ("Hopper", "Walker2d", "HalfCheetah").
    pub fn name(self) -> &'static str {
        match self {
            EnvKind::Hopper => "Hopper",
            EnvKind::Walker2d => "Walker2d",
            EnvKind::HalfCheetah => "HalfCheetah",
        }
    }

    /// Parses a name case-insensitively, also D4RL-style ids such as `hopper-medium-v2`.
    pub fn parse(s: &str) -> Option<EnvKind> {
        let l = s.to_ascii_lowercase();
        let l = l.trim();
        if l.starts_with("hopper") {
            Some(EnvKind::Hopper)
        } else if l.starts_with("walker") {
            Some(EnvKind::Walker2d)
        } else if l.starts_with("halfcheetah") || l.starts_with("half_cheetah") || l.starts_with("cheetah") {
            Some(EnvKind::HalfCheetah)
        } else {
            None
        }
    }

    /// Number of positions (MuJoCo's nq: the length of qpos).
    pub fn nq(self) -> usize {
        match self {
            EnvKind::Hopper => 6,
            _ => 9,
        }
    }

    /// Number of velocities (MuJoCo's nv: the length of qvel). Equal to [`nq`](Self::nq)
    /// for these systems, whose joints are all hinges and slides, but a different quantity
    /// (a free or ball joint has more positions than velocities): use each where it is meant.
    pub fn nv(self) -> usize {
        match self {
            EnvKind::Hopper => 6,
            _ => 9,
        }
    }

    /// The widths of this system's rows: (nq, nv, na).
    pub fn dims(self) -> Dims {
        Dims {
            nq: self.nq(),
            nv: self.nv(),
            na: self.act_dim(),
        }
    }

    /// Number of action dimensions.
    pub fn act_dim(self) -> usize {
        match self {
            EnvKind::Hopper => 3,
            _ => 6,
        }
    }

    /// Observation size in D4RL files: qpos[1:] ‖ qvel ([`Dims::obs_dim`]).
    pub fn obs_dim(self) -> usize {
        self.dims().obs_dim()
    }

    /// Control time step in seconds (frame_skip × timestep).
    pub fn dt(self) -> f64 {
        match self {
            EnvKind::HalfCheetah => 0.05,
            _ => 0.008,
        }
    }

    /// The time steps accepted for this env's data and models: a tenth to ten times
    /// [`dt`](Self::dt) (frame skips of 1 to 40 of MuJoCo's default step). Outside it a file
    /// is not this env's, or its `dt` is damaged (a dt of 10⁴⁰ made velocities 0 and the
    /// error plot loop for ever).
    pub fn dt_range(self) -> (f64, f64) {
        (self.dt() / 10.0, self.dt() * 10.0)
    }

    /// Checks `dt` against [`dt_range`](Self::dt_range); the message names the range.
    pub fn check_dt(self, dt: f64) -> std::result::Result<(), String> {
        let (lo, hi) = self.dt_range();
        if dt.is_finite() && dt >= lo && dt <= hi {
            return Ok(());
        }
        Err(format!(
            "dt {} s is outside the {lo} to {hi} s a {} time step may be",
            crate::error::shown(dt),
            self.name()
        ))
    }

    /// Whether D4RL/Gymnasium clip the velocities of the observation to ±10.
    pub fn obs_velocity_clip(self) -> Option<f64> {
        match self {
            EnvKind::HalfCheetah => None,
            _ => Some(10.0),
        }
    }

    /// Names of the position variables (the prediction targets), in qpos order.
    pub fn qpos_names(self) -> Vec<String> {
        let v: &[&str] = match self {
            EnvKind::Hopper => &["rootx", "rootz", "rooty", "thigh", "leg", "foot"],
            EnvKind::Walker2d => &[
                "rootx",
                "rootz",
                "rooty",
                "thigh",
                "leg",
                "foot",
                "thigh_left",
                "leg_left",
                "foot_left",
            ],
            EnvKind::HalfCheetah => &[
                "rootx", "rootz", "rooty", "bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot",
            ],
        };
        v.iter().map(|s| s.to_string()).collect()
    }

    /// Names of the velocity variables (nv of them): `<position>_vel`, one per joint as
    /// every joint of these systems has one position and one velocity.
    pub fn qvel_names(self) -> Vec<String> {
        self.qpos_names().into_iter().map(|n| format!("{n}_vel")).collect()
    }

    /// Names of the action dimensions: `a0`, `a1`, ...
    pub fn action_names(self) -> Vec<String> {
        (0..self.act_dim()).map(|i| format!("a{i}")).collect()
    }

    /// The envs whose (obs, act) dimensions these are. Walker2d and HalfCheetah share
    /// (17, 6), so two come back for those: the caller must look at dt or a name, or ask.
    pub fn from_dims(obs: usize, act: usize) -> Vec<EnvKind> {
        EnvKind::ALL
            .into_iter()
            .filter(|e| e.obs_dim() == obs && e.act_dim() == act)
            .collect()
    }
}

impl std::fmt::Display for EnvKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wasm_bindgen_test::wasm_bindgen_test;

    #[wasm_bindgen_test(unsupported = test)]
    fn observation_size_counts_velocities_by_nv() {
        // a system with a ball joint: 4 + 3 positions, 3 + 3 velocities
        assert_eq!(Dims { nq: 7, nv: 6, na: 2 }.obs_dim(), 12);
        for env in EnvKind::ALL {
            let d = env.dims();
            assert_eq!((d.nq, d.nv, d.na), (env.nq(), env.nv(), env.act_dim()));
            assert_eq!(env.obs_dim(), d.nq - 1 + d.nv, "{env}");
            assert_eq!(env.qvel_names().len(), env.nv(), "{env}");
            assert_eq!(env.qpos_names().len(), env.nq(), "{env}");
        }
        assert_eq!(EnvKind::Hopper.obs_dim(), 11);
        assert_eq!(EnvKind::Walker2d.obs_dim(), 17);
    }
}
