//! What the body view draws at the time shown: the true row of the episode and each finished
//! model's predicted row at the same time, for one panel's horizon, with where the row
//! stands between the panel's resets to the truth; and the episode's name, level and place
//! in the file for the panel's title. Only the current row is looked at: slices into the
//! episode and the rollouts, nothing copied, so a frame costs the same for any episode
//! length.

use rlsysid_core::{EnvKind, Episode};

use super::loaded::ModelKind;
use super::playback::since_reset;
use super::playground::Playground;
use crate::bundled::{self, EpisodeLevel};

/// One model's prediction at the time shown.
#[derive(Clone, Copy, Debug)]
pub struct Ghost<'a> {
    pub label: &'a str,
    pub kind: ModelKind,
    /// The model's colour slot.
    pub colour: usize,
    /// The predicted positions (nq) at the row shown.
    pub qpos: &'a [f32],
}

/// One panel's scene at the time shown.
#[derive(Clone, Debug)]
pub struct Scene<'a> {
    pub env: EnvKind,
    /// The row shown, of `len`.
    pub t: usize,
    pub len: usize,
    /// The control step, s (row t is at t·dt seconds).
    pub dt: f64,
    /// The panel's horizon.
    pub horizon: usize,
    /// The true positions at row t.
    pub truth: &'a [f32],
    /// Each finished model's prediction at row t, in the order of the panel's runs.
    pub ghosts: Vec<Ghost<'a>>,
    /// The last reset row at or before t, and the rows since it (at a reset row itself the
    /// prediction drawn is still the last of the segment before).
    pub reset: usize,
    pub since_reset: usize,
}

/// The episode shown, named for a reader: "episode 11 of 31, expert, 532 steps".
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeInfo<'a> {
    /// Its index among the loaded episodes (0-based; shown 1-based).
    pub index: usize,
    pub count: usize,
    /// Its name in the file (`<file>#<index>` for exported episodes).
    pub name: &'a str,
    pub len: usize,
    /// Its behaviour level, from the data file (None where it is not one of the D4RL-like
    /// test files' episodes).
    pub level: Option<EpisodeLevel>,
}

impl EpisodeInfo<'_> {
    /// "episode 11 of 31, expert, 532 steps" (without a level when none is known).
    pub fn headline(&self) -> String {
        let level = self.level.map_or(String::new(), |l| format!(", {}", l.level));
        format!(
            "episode {} of {}{level}, {} steps",
            self.index + 1,
            self.count,
            self.len
        )
    }
}

impl Playground {
    /// The control step of the loaded episodes, s (the system's dt when none are loaded).
    pub fn dt(&self) -> f64 {
        self.episodes.as_ref().map_or(EnvKind::Hopper.dt(), |e| e.set.dt)
    }

    /// The row shown of the episode shown (0 without one).
    pub fn frame(&self) -> usize {
        self.playback.row(self.episode().map_or(0, Episode::len))
    }

    /// Moves the time on by `elapsed` seconds when playing; true when the row shown changed.
    pub fn tick(&mut self, elapsed: f64) -> bool {
        let (dt, len) = (self.dt(), self.episode().map_or(0, Episode::len));
        self.playback.tick(elapsed, dt, len)
    }

    /// Shows row `t` (clamped to the episode).
    pub fn seek(&mut self, t: usize) {
        let len = self.episode().map_or(0, Episode::len);
        self.playback.seek(t, len);
    }

    /// Plays or pauses.
    pub fn toggle_play(&mut self) {
        let len = self.episode().map_or(0, Episode::len);
        self.playback.toggle(len);
    }

    /// The episode shown, named: its place among the loaded episodes, its level, its length.
    pub fn episode_info(&self) -> Option<EpisodeInfo<'_>> {
        let index = self.settings.episode?;
        let ep = self.episode()?;
        Some(EpisodeInfo {
            index,
            count: self.episode_count(),
            name: &ep.name,
            len: ep.len(),
            level: bundled::episode_level(&ep.name, ep.len()),
        })
    }

    /// The level of loaded episode `i`, if the data file records one.
    pub fn episode_level(&self, i: usize) -> Option<EpisodeLevel> {
        let ep = self.episodes.as_ref()?.set.episodes.get(i)?;
        bundled::episode_level(&ep.name, ep.len())
    }

    /// The rows where panel `pi`'s rollouts restart from the truth, after row 0 (h, 2h, …
    /// below the last row, as the core resets them).
    pub fn reset_rows(&self, pi: usize) -> impl Iterator<Item = usize> {
        let len = self.episode().map_or(0, Episode::len);
        let h = self.panels.get(pi).map_or(1, |p| p.horizon.max(1));
        (0..len.saturating_sub(1)).step_by(h).skip(1)
    }

    /// Panel `pi`'s scene at the row shown (None without an episode).
    pub fn scene(&self, pi: usize) -> Option<Scene<'_>> {
        let ep = self.episode()?;
        let panel = self.panels.get(pi)?;
        let t = self.frame();
        let ghosts = panel
            .runs
            .iter()
            .filter_map(|run| {
                let r = run.rollout()?;
                (t < r.len && r.nq == ep.nq).then(|| Ghost {
                    label: &run.label,
                    kind: run.kind,
                    colour: run.colour,
                    qpos: &r.qpos[t * r.nq..(t + 1) * r.nq],
                })
            })
            .collect();
        let (reset, since) = since_reset(t, panel.horizon);
        Some(Scene {
            env: self.episodes.as_ref()?.set.env,
            t,
            len: ep.len(),
            dt: self.dt(),
            horizon: panel.horizon,
            truth: ep.qpos_row(t),
            ghosts,
            reset,
            since_reset: since,
        })
    }
}
