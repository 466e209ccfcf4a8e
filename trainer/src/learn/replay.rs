//! The replay buffer: each environment step stored once, as one feature row.
//!
//! Why rows and not windows: the agent's observation is a window of w rows (paper w = 20),
//! and consecutive observations share w − 1 of them. Storing (s, s') windows per transition
//! costs 2w rows; here a transition costs one row plus its action, reward, done flag and
//! two row indices, and windows are rebuilt at sampling time.
//!
//! Exactness: the environment's window is a FIFO, except after a rollout end that is not
//! the episode's end, where the whole window is reset to the true history. The buffer
//! mirrors that: at an episode start and after every such reset it appends the w rows of
//! the fresh window; otherwise it appends the newest row only. Every observation is then the
//! w consecutive rows ending at a recorded row index, and the rebuilt windows equal the
//! environment's observations bit for bit. (The extra rows cost w/h rows per step.)
//!
//! Both rows and transitions live in rings of fixed capacity (FIFO eviction, like d3rlpy's
//! `FIFOBuffer`); a transition is dropped as soon as a row it needs is overwritten.

use anyhow::{bail, ensure};
use rlsysid_core::io::st::{Parsed, Tensors};
use rlsysid_core::{Rng, Step};

use super::checkpoint::Checkpointed;

/// A sampled mini-batch, row-major.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Batch {
    pub size: usize,
    /// Observation ‖ action per sample (B × (w·d + nq)).
    pub obs_act: Vec<f32>,
    /// Next observation (B × w·d).
    pub next_obs: Vec<f32>,
    pub reward: Vec<f32>,
    /// 1 where the episode ended, else 0.
    pub done: Vec<f32>,
}

/// The buffer. It saves and restores itself ([`Checkpointed`]), so its rings stay private.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayBuffer {
    window: usize,
    row_dim: usize,
    act_dim: usize,
    /// Capacity in transitions.
    capacity: usize,
    /// Capacity in rows.
    row_capacity: usize,
    /// Rows ring: row g lives at slot g % row_capacity.
    rows: Vec<f32>,
    /// Rows ever written.
    rows_total: u64,
    /// Transition k lives at slot k % capacity.
    actions: Vec<f32>,
    rewards: Vec<f32>,
    dones: Vec<u8>,
    /// Global index of the newest row of s and of s'.
    obs_end: Vec<u64>,
    next_end: Vec<u64>,
    /// Transitions ever added, and how many of the newest are held.
    total: u64,
    len: usize,
    /// Newest row of the current observation (between `begin_episode` and the episode end).
    current: Option<u64>,
}

impl ReplayBuffer {
    /// A buffer for `capacity` transitions of windows of `window` rows × `row_dim`
    /// features and actions of `act_dim`. Rows are sized for a rollout length `horizon`
    /// (one reset window per h steps); with less room the oldest transitions go sooner.
    pub fn new(capacity: usize, window: usize, row_dim: usize, act_dim: usize, horizon: usize) -> Self {
        let capacity = capacity.max(1);
        let row_capacity = capacity + capacity.div_ceil(horizon.max(1)) * window + 2 * window + 1;
        ReplayBuffer {
            window,
            row_dim,
            act_dim,
            capacity,
            row_capacity,
            rows: Vec::new(),
            rows_total: 0,
            actions: Vec::new(),
            rewards: Vec::new(),
            dones: Vec::new(),
            obs_end: Vec::new(),
            next_end: Vec::new(),
            total: 0,
            len: 0,
            current: None,
        }
    }

    /// Number of transitions held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when no transition is held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Rows ever written: one per step plus a window per episode start and per reset
    /// (what the storage per transition is measured by).
    pub fn rows_total(&self) -> u64 {
        self.rows_total
    }

    /// Bytes of storage per transition at full capacity: one row and the reset windows'
    /// share of rows, the action, reward, done flag and two indices.
    pub fn bytes_per_transition(&self) -> f64 {
        let row_bytes = (self.row_capacity * self.row_dim * 4) as f64 / self.capacity as f64;
        row_bytes + (self.act_dim * 4 + 4 + 1 + 16) as f64
    }

    /// Bytes now allocated for the data held.
    pub fn bytes_used(&self) -> usize {
        self.rows.len() * 4
            + self.actions.len() * 4
            + self.rewards.len() * 4
            + self.dones.len()
            + 16 * self.obs_end.len()
    }

    fn push_row(&mut self, row: &[f32]) -> u64 {
        let g = self.rows_total;
        let slot = (g % self.row_capacity as u64) as usize;
        if slot * self.row_dim == self.rows.len() {
            self.rows.extend_from_slice(row);
        } else {
            self.rows[slot * self.row_dim..(slot + 1) * self.row_dim].copy_from_slice(row);
        }
        self.rows_total += 1;
        // drop transitions whose oldest needed row was just overwritten
        let oldest_kept = self.rows_total.saturating_sub(self.row_capacity as u64);
        while self.len > 0 {
            let k = ((self.total - self.len as u64) % self.capacity as u64) as usize;
            if self.obs_end[k] + 1 < oldest_kept + self.window as u64 {
                self.len -= 1;
            } else {
                break;
            }
        }
        g
    }

    fn push_window(&mut self, obs: &[f32]) -> u64 {
        let mut last = 0;
        for r in obs.chunks_exact(self.row_dim) {
            last = self.push_row(r);
        }
        last
    }

    /// Starts an episode whose first observation is `obs` (a fresh window of w rows).
    pub fn begin_episode(&mut self, obs: &[f32]) {
        assert_eq!(obs.len(), self.window * self.row_dim, "observation is not a window");
        self.current = Some(self.push_window(obs));
    }

    /// Records the transition (current observation, policy output `u`, `step`).
    pub fn push(&mut self, u: &[f32], step: &Step) {
        let Some(s) = self.current else {
            panic!("push before begin_episode")
        };
        assert_eq!(u.len(), self.act_dim, "action size");
        let next = if step.rollout_end && !step.done {
            self.push_window(&step.obs)
        } else {
            self.push_row(&step.obs[(self.window - 1) * self.row_dim..])
        };
        let slot = (self.total % self.capacity as u64) as usize;
        if slot == self.rewards.len() {
            self.actions.extend_from_slice(u);
            self.rewards.push(step.reward);
            self.dones.push(u8::from(step.done));
            self.obs_end.push(s);
            self.next_end.push(next);
        } else {
            self.actions[slot * self.act_dim..(slot + 1) * self.act_dim].copy_from_slice(u);
            self.rewards[slot] = step.reward;
            self.dones[slot] = u8::from(step.done);
            self.obs_end[slot] = s;
            self.next_end[slot] = next;
        }
        self.total += 1;
        self.len = (self.len + 1).min(self.capacity);
        self.current = if step.done { None } else { Some(next) };
    }

    fn write_window(&self, end: u64, out: &mut Vec<f32>) {
        let w = self.window as u64;
        for g in end + 1 - w..=end {
            let slot = (g % self.row_capacity as u64) as usize;
            out.extend_from_slice(&self.rows[slot * self.row_dim..(slot + 1) * self.row_dim]);
        }
    }

    /// The i-th held transition (0 = oldest): (s, u, r, s', done), windows rebuilt.
    pub fn get(&self, i: usize) -> (Vec<f32>, Vec<f32>, f32, Vec<f32>, bool) {
        assert!(i < self.len, "transition {i} of {}", self.len);
        let k = ((self.total - self.len as u64 + i as u64) % self.capacity as u64) as usize;
        let (mut s, mut s2) = (Vec::new(), Vec::new());
        self.write_window(self.obs_end[k], &mut s);
        self.write_window(self.next_end[k], &mut s2);
        let u = self.actions[k * self.act_dim..(k + 1) * self.act_dim].to_vec();
        (s, u, self.rewards[k], s2, self.dones[k] != 0)
    }

    /// A batch of `n` transitions drawn uniformly with replacement (as d3rlpy).
    pub fn sample(&self, n: usize, rng: &mut Rng) -> Batch {
        assert!(self.len > 0, "sampling an empty replay buffer");
        let od = self.window * self.row_dim;
        let mut b = Batch {
            size: n,
            obs_act: Vec::with_capacity(n * (od + self.act_dim)),
            next_obs: Vec::with_capacity(n * od),
            reward: Vec::with_capacity(n),
            done: Vec::with_capacity(n),
        };
        let oldest = self.total - self.len as u64;
        for _ in 0..n {
            let k = ((oldest + rng.below(self.len) as u64) % self.capacity as u64) as usize;
            self.write_window(self.obs_end[k], &mut b.obs_act);
            b.obs_act
                .extend_from_slice(&self.actions[k * self.act_dim..(k + 1) * self.act_dim]);
            self.write_window(self.next_end[k], &mut b.next_obs);
            b.reward.push(self.rewards[k]);
            b.done.push(f32::from(self.dones[k]));
        }
        b
    }
}

/// The rings and their positions (`{prefix}.scalars` = capacity, row capacity, rows ever
/// written, transitions ever added, transitions held). The capacities come from the
/// configuration the buffer was built with and must equal the saved ones; the observation
/// in progress (`current`) is not saved, as a checkpoint is written between episodes.
impl Checkpointed for ReplayBuffer {
    fn save(&self, prefix: &str, t: &mut Tensors) -> anyhow::Result<()> {
        t.u64(
            format!("{prefix}.scalars"),
            &[
                self.capacity as u64,
                self.row_capacity as u64,
                self.rows_total,
                self.total,
                self.len as u64,
            ],
        );
        t.f32(format!("{prefix}.rows"), &[self.rows.len()], &self.rows);
        t.f32(format!("{prefix}.actions"), &[self.actions.len()], &self.actions);
        t.f32(format!("{prefix}.rewards"), &[self.rewards.len()], &self.rewards);
        t.u8(format!("{prefix}.dones"), &self.dones);
        t.u64(format!("{prefix}.obs_end"), &self.obs_end);
        t.u64(format!("{prefix}.next_end"), &self.next_end);
        Ok(())
    }
    fn load(&mut self, prefix: &str, p: &Parsed) -> anyhow::Result<()> {
        let s = p.u64(&format!("{prefix}.scalars"))?;
        let [capacity, row_capacity, rows_total, total, len] = s[..] else {
            bail!("tensor `{prefix}.scalars` holds {} values, expected 5", s.len());
        };
        ensure!(
            capacity == self.capacity as u64 && row_capacity == self.row_capacity as u64,
            "the saved replay buffer holds {capacity} transitions in {row_capacity} rows, the configuration {} in {}",
            self.capacity,
            self.row_capacity
        );
        self.rows = p.f32_any(&format!("{prefix}.rows"))?.1;
        self.actions = p.f32_any(&format!("{prefix}.actions"))?.1;
        self.rewards = p.f32_any(&format!("{prefix}.rewards"))?.1;
        self.dones = p.u8(&format!("{prefix}.dones"))?;
        self.obs_end = p.u64(&format!("{prefix}.obs_end"))?;
        self.next_end = p.u64(&format!("{prefix}.next_end"))?;
        self.rows_total = rows_total;
        self.total = total;
        self.len = len as usize;
        let n = self.rewards.len();
        let consistent = self.dones.len() == n
            && self.obs_end.len() == n
            && self.next_end.len() == n
            && self.actions.len() == n * self.act_dim
            && self.rows.len().is_multiple_of(self.row_dim.max(1))
            && self.rows.len() <= self.row_capacity * self.row_dim
            && n <= self.capacity
            && self.len <= n;
        ensure!(consistent, "the replay buffer's saved arrays disagree");
        Ok(())
    }
}
