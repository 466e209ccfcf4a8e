//! The offline learner's run: TD3+BC ([`td3bc`](super::td3bc)) on batches that mix the
//! data's recorded transitions with the model's branched rollouts
//! ([`branch`](super::branch)), in a run folder with a configuration, checkpoints that a
//! killed run resumes from bit for bit, a metrics log and the policy files.
//!
//! The policy a run hands out is chosen by the model, never by the real simulator: every
//! `eval_every` updates the actor is scored in the model from fixed recorded start states,
//! and the actor of highest *penalised* model return (Σ r − λ Σ u: what the model is sure
//! of) is kept as `policy.safetensors`; the last actor is `policy-last.safetensors`.

use std::path::Path;

use anyhow::{bail, Context};
use rlsysid_core::io::st::{self, Parsed, Tensors};
use rlsysid_core::{EnvKind, EpisodeSet, GymTask, Policy, Rng};
use serde::{Deserialize, Serialize};

use super::branch::{BranchStats, Branching, ModelEnv, ModelScore};
use super::config::OfflineConfig;
use super::policy_file::policy_bytes;
use super::relu_mlp::ReluMlp;
use super::td3bc::{Td3Bc, UpdateStats};
use super::transitions::{recorded, Recorded, Ring, Transitions};
use crate::learn::checkpoint::{load_vars, save_vars, Checkpointed};
use crate::learn::run::progress_bar;
use crate::learn::run_dir::{RunDir, CHECKPOINT_FILE, CONFIG_FILE, METRICS_FILE};
use crate::provenance::DataFile;

/// The policy chosen by the model's penalised score.
pub const POLICY_FILE: &str = "policy.safetensors";
/// The last update's policy.
pub const LAST_FILE: &str = "policy-last.safetensors";
/// The largest checkpoint read back (a model buffer of 2²⁶ rows would be ≈ 10 GB; the
/// default 100 000 rows ≈ 15 MB).
const MAX_CHECKPOINT_BYTES: u64 = 4 << 30;

/// What a run was given, by content: the model and the data files.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Inputs {
    pub model: DataFile,
    pub data: Vec<DataFile>,
    /// Episodes shorter than this many rows were dropped from the data.
    pub min_len: usize,
}

/// `config.json` of an offline run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunFile {
    pub kind: String,
    pub env: EnvKind,
    pub settings: OfflineConfig,
    pub inputs: Inputs,
}

/// The kind `config.json` names.
pub const KIND: &str = "offline-policy-run";

/// One scoring of the actor, as `metrics.jsonl` holds it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalRecord {
    pub update: u64,
    pub model: ModelScore,
    pub last_update: UpdateStats,
    pub branch: BranchStats,
    /// Process CPU seconds of the run so far (summed over resumed segments).
    pub cpu_s: f64,
}

/// The state a checkpoint carries beside the tensors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Progress {
    updates: u64,
    rng: Rng,
    agent_rng: Rng,
    ring_pos: usize,
    /// (update, the --select score) of the kept policy.
    best: Option<(u64, f64)>,
    branch: BranchStats,
    cpu_s: f64,
}

/// A run in memory.
pub struct OfflineRun {
    pub file: RunFile,
    pub agent: Td3Bc,
    pub rec: Recorded,
    pub model: ModelEnv,
    pub ring: Ring,
    pub rng: Rng,
    pub best_actor: ReluMlp,
    pub best: Option<(u64, f64)>,
    pub branch: BranchStats,
    pub starts: Vec<(Vec<f32>, Vec<f32>)>,
    cpu_at_start: f64,
    cpu_before: f64,
    dir: RunDir,
    batch: Transitions,
}

/// Process CPU seconds (user + system), where the system says (Linux's /proc).
pub fn cpu_seconds() -> f64 {
    let Ok(s) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // the fields after the command name (which may hold spaces) in parentheses
    let rest = s.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let tick = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok()).unwrap_or(0.0);
    // utime and stime are fields 14 and 15 of stat, 12 and 13 after the state
    (tick(11) + tick(12)) / 100.0
}

impl OfflineRun {
    /// A new run in `dir` (refused if it holds one) from the model's members and the data.
    pub fn create(
        dir: &Path,
        settings: OfflineConfig,
        inputs: Inputs,
        model: ModelEnv,
        set: &EpisodeSet,
    ) -> anyhow::Result<Self> {
        let file = RunFile {
            kind: KIND.into(),
            env: set.env,
            settings,
            inputs,
        };
        let config = serde_json::to_string_pretty(&file)?;
        Self::build(file, model, set, || {
            let d = RunDir::create(dir)?;
            let written = d
                .write(CONFIG_FILE, config.as_bytes())
                .and_then(|()| d.write(METRICS_FILE, b""));
            match written {
                Ok(()) => Ok(d),
                Err(e) => {
                    // nothing half-written: the folder goes again if this run made it
                    let _ = std::fs::remove_file(d.file(CONFIG_FILE));
                    let _ = std::fs::remove_file(d.file(METRICS_FILE));
                    d.abandon();
                    Err(e)
                }
            }
        })
    }

    /// Reads a run folder's `config.json` (for `--resume`: which model and data to load).
    pub fn read_file(dir: &Path) -> anyhow::Result<RunFile> {
        let path = dir.join(CONFIG_FILE);
        let bytes = (|| -> anyhow::Result<Vec<u8>> {
            let (mut f, _) = rlsysid_core::io::files::open_regular(&path, "run configuration", 1 << 20)?;
            let mut b = Vec::new();
            std::io::Read::read_to_end(&mut f, &mut b)?;
            Ok(b)
        })()
        .with_context(|| format!("--resume {}: not an offline run folder", dir.display()))?;
        let file: RunFile = serde_json::from_slice(&bytes)
            .with_context(|| format!("{}: not an offline run's configuration", path.display()))?;
        if file.kind != KIND {
            bail!("{}: kind `{}`, not an offline run", path.display(), file.kind);
        }
        Ok(file)
    }

    /// The run of folder `dir` continued from its checkpoint (or from the start where it
    /// has none yet).
    pub fn resume(dir: &Path, file: RunFile, model: ModelEnv, set: &EpisodeSet) -> anyhow::Result<Self> {
        let mut run = Self::build(file, model, set, || RunDir::open(dir))?;
        let path = dir.join(CHECKPOINT_FILE);
        if path.exists() {
            let bytes = st::read_file(&path, "checkpoint", MAX_CHECKPOINT_BYTES)?;
            let p = st::parse(&bytes, "checkpoint")?;
            run.load(&p).with_context(|| format!("reading {}", path.display()))?;
        }
        Ok(run)
    }

    /// The run's parts, then its folder (`dir`: created or opened only once everything
    /// else is built, so a refused run leaves nothing behind).
    fn build(
        file: RunFile,
        model: ModelEnv,
        set: &EpisodeSet,
        dir: impl FnOnce() -> anyhow::Result<RunDir>,
    ) -> anyhow::Result<Self> {
        let s = &file.settings;
        let task = GymTask::v5(set.env);
        let rec = recorded(set, &task, s.bc_top);
        if rec.trans.is_empty() {
            bail!("the data holds no transition (episodes of at least 2 rows)");
        }
        let (od, ad) = (rec.trans.obs_dim, rec.trans.act_dim);
        let agent = Td3Bc::new(s.agent(), od, ad, s.seed)?;
        let mut pick = Rng::new(s.seed ^ 0x57A7_7E55);
        let (nq, nv) = (set.env.nq(), set.env.nv());
        let starts = (0..s.eval_starts)
            .map(|_| {
                let ep = &set.episodes[pick.below(set.episodes.len())];
                (ep.qpos[..nq].to_vec(), ep.qvel[..nv].to_vec())
            })
            .collect();
        let dir = dir()?;
        Ok(OfflineRun {
            best_actor: agent.actor.deep_copy()?,
            agent,
            ring: Ring::new(od, ad, s.model_capacity),
            rng: Rng::new(s.seed ^ 0xB4A7_C4E5),
            best: None,
            branch: BranchStats::default(),
            starts,
            cpu_at_start: cpu_seconds(),
            cpu_before: 0.0,
            batch: Transitions::sized(od, ad, s.batch_size),
            rec,
            model,
            dir,
            file,
        })
    }

    fn cpu(&self) -> f64 {
        self.cpu_before + cpu_seconds() - self.cpu_at_start
    }

    /// The actor `a` as a core policy (the bytes of its policy file).
    fn policy_of(&self, a: &ReluMlp, meta: &[(String, String)]) -> anyhow::Result<(Vec<u8>, Policy)> {
        let bytes = policy_bytes(a, &self.rec.norm, &self.file.env.name().to_ascii_lowercase(), meta)?;
        let p = Policy::from_bytes(&bytes)?;
        Ok((bytes, p))
    }

    fn metadata(&self, score: &ModelScore, update: u64) -> anyhow::Result<Vec<(String, String)>> {
        let f = &self.file;
        Ok(vec![
            (
                "trainer".into(),
                "rlsysid offline: TD3+BC on recorded and MOPO-penalised model transitions".into(),
            ),
            ("model_file".into(), serde_json::to_string(&f.inputs.model)?),
            ("data_files".into(), serde_json::to_string(&f.inputs.data)?),
            ("config".into(), serde_json::to_string(&f.settings)?),
            ("updates".into(), update.to_string()),
            ("model_return".into(), format!("{:.2}", score.ret)),
            ("model_penalised_return".into(), format!("{:.2}", score.penalised)),
            ("model_episode_length".into(), format!("{:.1}", score.len)),
            ("model_worst_member_return".into(), format!("{:.2}", score.worst_member)),
            (
                "model_members_mean_return".into(),
                format!("{:.2}", score.members_mean()),
            ),
            ("env_id".into(), GymTask::v5(f.env).gym_id().into()),
            ("env_kwargs".into(), r#"{"terminate_when_unhealthy": true}"#.into()),
        ])
    }

    /// Scores the actor in the model; keeps it (and writes `policy.safetensors`) where its
    /// `--select` score is the best so far.
    fn score(&mut self, last: UpdateStats) -> anyhow::Result<EvalRecord> {
        let s = &self.file.settings;
        let (_, p) = self.policy_of(&self.agent.actor, &[])?;
        let score = self.model.score(&p, &self.starts, s.eval_steps, s.penalty)?;
        let update = self.agent.updates;
        if s.keep_scored {
            let meta = self.metadata(&score, update)?;
            let (bytes, _) = self.policy_of(&self.agent.actor, &meta)?;
            let dir = self.dir.file("scored");
            std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
            crate::atomic::write_atomic(&dir.join(format!("update-{update}.safetensors")), &bytes)
                .with_context(|| format!("writing {}", dir.display()))?;
        }
        let value = s.select.of(&score);
        if self.best.is_none_or(|(_, b)| value > b) {
            self.best = Some((update, value));
            self.best_actor = self.agent.actor.deep_copy()?;
            let meta = self.metadata(&score, update)?;
            let (bytes, _) = self.policy_of(&self.best_actor, &meta)?;
            self.dir.write(POLICY_FILE, &bytes)?;
        }
        Ok(EvalRecord {
            update,
            model: score.clone(),
            last_update: last,
            branch: self.branch,
            cpu_s: self.cpu(),
        })
    }

    /// Trains to the configured updates (or `stop_after` more), checkpointing; `progress`
    /// shows a bar. Returns whether the run is finished.
    pub fn train(&mut self, stop_after: Option<u64>, progress: bool) -> anyhow::Result<bool> {
        let s = self.file.settings.clone();
        let total = s.updates as u64;
        let stop_at = stop_after.map_or(total, |k| (self.agent.updates + k).min(total));
        let pb = if progress {
            Some(progress_bar(total, self.agent.updates, "update")?)
        } else {
            None
        };
        let mut metrics = std::fs::OpenOptions::new()
            .append(true)
            .open(self.dir.file(METRICS_FILE))
            .context("opening metrics.jsonl")?;
        let branching = Branching {
            horizon: s.horizon,
            starts: s.rollout_starts,
            explore_noise: s.explore_noise,
            penalty: s.penalty,
            halt: s.halt,
            halt_penalty: s.halt_penalty,
            terminate: s.terminate,
        };
        while self.agent.updates < stop_at {
            let u = self.agent.updates;
            if s.horizon > 0 && u.is_multiple_of(s.rollout_every as u64) {
                let (t, st) = self.model.branch(&self.agent, &self.rec, &branching, &mut self.rng)?;
                self.ring.extend(&t);
                self.branch = st;
            }
            let model_rows = if self.ring.is_empty() { 0 } else { s.model_rows() };
            let real_rows = s.batch_size - model_rows;
            self.rec.trans.sample_into(real_rows, &mut self.rng, &mut self.batch, 0);
            if model_rows > 0 {
                self.ring
                    .rows
                    .sample_into(model_rows, &mut self.rng, &mut self.batch, real_rows);
            }
            let stats = self.agent.update(&self.batch)?;
            if !stats.critic_loss.is_finite() {
                bail!(
                    "the critics' loss is not finite at update {}: lower --critic-lr or --penalty",
                    self.agent.updates
                );
            }
            let u = self.agent.updates;
            if u.is_multiple_of(s.eval_every as u64) || u == total {
                let rec = self.score(stats)?;
                if let Some(pb) = &pb {
                    pb.set_message(format!(
                        "model return {:.0} (penalised {:.0}, {:.0} steps), u {:.3}",
                        rec.model.ret, rec.model.penalised, rec.model.len, rec.branch.u_mean
                    ));
                }
                use std::io::Write;
                writeln!(metrics, "{}", serde_json::to_string(&rec)?).context("writing metrics.jsonl")?;
            }
            if u.is_multiple_of(s.save_every as u64) || u == total || u == stop_at {
                self.save()?;
            }
            if let Some(pb) = &pb {
                pb.set_position(u);
            }
        }
        if let Some(pb) = pb {
            pb.finish_and_clear();
        }
        let done = self.agent.updates >= total;
        if done {
            let (_, p) = self.policy_of(&self.agent.actor, &[])?;
            let score = self.model.score(&p, &self.starts, s.eval_steps, s.penalty)?;
            let meta = self.metadata(&score, self.agent.updates)?;
            let (bytes, _) = self.policy_of(&self.agent.actor, &meta)?;
            self.dir.write(LAST_FILE, &bytes)?;
        }
        Ok(done)
    }

    /// The kept policy's update and --select score.
    pub fn best(&self) -> Option<(u64, f64)> {
        self.best
    }

    /// The run folder.
    pub fn dir(&self) -> &Path {
        self.dir.path()
    }

    fn save(&self) -> anyhow::Result<()> {
        let mut t = Tensors::new();
        self.agent.save("agent.", &mut t)?;
        save_vars(best_named(&self.best_actor), &mut t)?;
        let r = &self.ring.rows;
        let n = r.len();
        t.f32("ring.obs", &[n, r.obs_dim], &r.obs);
        t.f32("ring.act", &[n, r.act_dim], &r.act);
        t.f32("ring.rew", &[n], &r.rew);
        t.f32("ring.next", &[n, r.obs_dim], &r.next);
        t.f32("ring.done", &[n], &r.done);
        let progress = Progress {
            updates: self.agent.updates,
            rng: self.rng.clone(),
            agent_rng: self.agent.rng.clone(),
            ring_pos: self.ring.pos,
            best: self.best,
            branch: self.branch,
            cpu_s: self.cpu(),
        };
        let bytes = t.to_bytes(serde_json::to_string(&progress)?)?;
        self.dir.write(CHECKPOINT_FILE, &bytes)
    }

    fn load(&mut self, p: &Parsed) -> anyhow::Result<()> {
        let progress: Progress = serde_json::from_str(p.meta_json()).context("the checkpoint's progress")?;
        self.agent.load("agent.", p)?;
        load_vars(best_named(&self.best_actor), p)?;
        let (od, ad) = (self.ring.rows.obs_dim, self.ring.rows.act_dim);
        let (shape, rew) = p.f32_any("ring.rew")?;
        let n = shape.first().copied().unwrap_or(0);
        if n > self.ring.capacity || progress.ring_pos >= self.ring.capacity.max(1) {
            bail!("the checkpoint's model buffer does not fit --model-capacity");
        }
        let r = &mut self.ring.rows;
        r.obs = p.f32("ring.obs", &[n, od])?;
        r.act = p.f32("ring.act", &[n, ad])?;
        r.rew = rew;
        r.next = p.f32("ring.next", &[n, od])?;
        r.done = p.f32("ring.done", &[n])?;
        r.bc = vec![0.0; n];
        self.ring.pos = progress.ring_pos;
        self.agent.updates = progress.updates;
        self.agent.rng = progress.agent_rng;
        self.rng = progress.rng;
        self.best = progress.best;
        self.branch = progress.branch;
        self.cpu_before = progress.cpu_s;
        self.cpu_at_start = cpu_seconds();
        Ok(())
    }
}

fn best_named(a: &ReluMlp) -> Vec<(String, &candle_core::Var)> {
    a.vars
        .iter()
        .enumerate()
        .map(|(i, v)| (format!("best.{i}"), v))
        .collect()
}
