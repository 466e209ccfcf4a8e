//! The learned model's side of the offline learner: short rollouts branched from recorded
//! states (MBPO, MOPO), each step scored by the system's Gymnasium v5 reward on the
//! predicted state, penalised by the ensemble's disagreement and ended by the health rule
//! (and optionally by MOReL's halt), and the actor's score in the model.
//!
//! A rollout step from N states: every member predicts its next state
//! ([`OpenLoop::step`], no hedge — see `rlsysid_core::control::simulate`); each row goes on
//! from the prediction of one member drawn at random (MBPO's and MOPO's choice: the spread
//! of futures a policy meets is the members', where their mean would hide it), and its
//! disagreement u is that of [`simulate`](rlsysid_core::simulate): the root of the summed
//! per-variable variance of the members' next states. Reward r − λu; done where the
//! predicted state is unhealthy (the drawn member's, or with [`Terminate::AnyMember`] any
//! member's: a fall one member predicts ends the row); with a halt threshold, u above it ends the rollout in an
//! absorbing state paid −κ (MOReL). A prediction that is not finite ends its row as a halt
//! too, so one diverging member cannot stop the run.

use rlsysid_core::{GymTask, OpenLoop, Policy, Rng};

use super::td3bc::Td3Bc;
use super::transitions::{Recorded, Transitions};

/// The model's rollout settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Branching {
    pub horizon: usize,
    pub starts: usize,
    pub explore_noise: f64,
    pub penalty: f64,
    pub halt: Option<f64>,
    pub halt_penalty: f64,
    pub terminate: Terminate,
}

/// Whose predicted state the health rule reads to end a model row.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Terminate {
    /// The member the row goes on with (MOPO's: the known termination function on the
    /// predicted next state).
    Sampled,
    /// Any member's: the row ends where one member predicts a fall. Pessimism about falls
    /// only — a member that disagrees about the gait but not about health costs nothing
    /// beyond λu — so the critic learns that states some member sees falling from are
    /// terminal, where an ensemble mean or one drawn member would average the fall away.
    AnyMember,
}

crate::setting_choice!(Terminate);

/// What a round of rollouts saw.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BranchStats {
    pub transitions: usize,
    /// Mean disagreement u of the steps.
    pub u_mean: f64,
    /// Mean reward before the penalty.
    pub reward_mean: f64,
    /// Fractions of the rollouts ended by the health rule, by a halt (or a non-finite
    /// prediction).
    pub terminated: f64,
    pub halted: f64,
}

/// The members (one model, or an ensemble's) with the system's task.
pub struct ModelEnv {
    pub members: Vec<OpenLoop>,
    pub task: GymTask,
    pub dt: f64,
}

impl ModelEnv {
    /// One step of every member from `n` states: per member (qpos, qvel) rows.
    fn predict(&self, q: &[f32], v: &[f32], a: &[f32], n: usize) -> anyhow::Result<Vec<(Vec<f32>, Vec<f32>)>> {
        Ok(self
            .members
            .iter()
            .map(|m| m.step(q, v, a, n))
            .collect::<rlsysid_core::Result<_>>()?)
    }

    /// One round of rollouts of `agent` (its actions with exploration noise) branched from
    /// `b.starts` recorded states drawn at random.
    pub fn branch(
        &self,
        agent: &Td3Bc,
        rec: &Recorded,
        b: &Branching,
        rng: &mut Rng,
    ) -> anyhow::Result<(Transitions, BranchStats)> {
        let (nq, nv) = (self.task.env.nq(), self.task.env.nv());
        let (od, ad) = (rec.trans.obs_dim, rec.trans.act_dim);
        let mut q = Vec::with_capacity(b.starts * nq);
        let mut v = Vec::with_capacity(b.starts * nv);
        for _ in 0..b.starts {
            let i = rng.below(rec.trans.len());
            q.extend_from_slice(&rec.qpos[i * nq..(i + 1) * nq]);
            v.extend_from_slice(&rec.qvel[i * nv..(i + 1) * nv]);
        }
        let mut out = Transitions::new(od, ad);
        let mut st = BranchStats::default();
        let (mut raw, mut obs) = (vec![0f64; od], vec![0f32; b.starts * od]);
        let mut next_obs = vec![0f32; od];
        let k = self.members.len() as f64;
        let mut n = b.starts;
        for _ in 0..b.horizon {
            if n == 0 {
                break;
            }
            obs.resize(n * od, 0.0);
            for i in 0..n {
                self.task
                    .observation(&q[i * nq..(i + 1) * nq], &v[i * nv..(i + 1) * nv], &mut raw);
                rec.norm.apply(&raw, &mut obs[i * od..(i + 1) * od]);
            }
            let mut a = agent.act(&obs, n)?;
            for x in a.iter_mut() {
                *x = (*x as f64 + b.explore_noise * rng.normal()).clamp(-1.0, 1.0) as f32;
            }
            let next = self.predict(&q, &v, &a, n)?;
            let (mut q2, mut v2) = (Vec::with_capacity(n * nq), Vec::with_capacity(n * nv));
            for i in 0..n {
                let (qs, vs) = (i * nq..(i + 1) * nq, i * nv..(i + 1) * nv);
                let mut var = 0.0;
                for j in 0..nq + nv {
                    let x = |m: &(Vec<f32>, Vec<f32>)| {
                        if j < nq {
                            m.0[i * nq + j] as f64
                        } else {
                            m.1[i * nv + j - nq] as f64
                        }
                    };
                    let mean = next.iter().map(x).sum::<f64>() / k;
                    var += next.iter().map(|m| (x(m) - mean).powi(2)).sum::<f64>() / k;
                }
                let u = var.sqrt();
                let m = &next[rng.below(next.len())];
                let (nq_, nv_) = (&m.0[qs.clone()], &m.1[vs]);
                let finite = u.is_finite() && nq_.iter().chain(nv_).all(|x| x.is_finite());
                let act = &a[i * ad..(i + 1) * ad];
                let o = &obs[i * od..(i + 1) * od];
                if !finite || b.halt.is_some_and(|h| u > h) {
                    out.push(o, act, -b.halt_penalty as f32, o, true, 0.0);
                    st.halted += 1.0;
                    continue;
                }
                let (r, mut done) = self.task.reward(self.dt, &q[qs.clone()], nq_, nv_, act);
                if b.terminate == Terminate::AnyMember && !done {
                    done = next.iter().any(|m| {
                        let (mq, mv) = (&m.0[qs.clone()], &m.1[i * nv..(i + 1) * nv]);
                        self.task.reward(self.dt, &q[qs.clone()], mq, mv, act).1
                    });
                }
                self.task.observation(nq_, nv_, &mut raw);
                rec.norm.apply(&raw, &mut next_obs);
                out.push(o, act, (r - b.penalty * u) as f32, &next_obs, done, 0.0);
                st.u_mean += u;
                st.reward_mean += r;
                if done {
                    st.terminated += 1.0;
                } else {
                    q2.extend_from_slice(nq_);
                    v2.extend_from_slice(nv_);
                }
            }
            n = q2.len() / nq;
            (q, v) = (q2, v2);
        }
        let steps = (out.len() as f64 - st.halted).max(1.0);
        st.transitions = out.len();
        st.u_mean /= steps;
        st.reward_mean /= steps;
        st.terminated /= b.starts as f64;
        st.halted /= b.starts as f64;
        Ok((out, st))
    }

    /// The model's score of `policy` from each start (qpos, qvel): its return and
    /// penalised return (Σ r − λ Σ u) in the ensemble's mean, and each member's return on
    /// its own, deterministic actions, by the core's one simulator
    /// ([`rlsysid_core::simulate`], the same as `rlsysid simulate` and the hacker gap's).
    pub fn score(
        &self,
        policy: &Policy,
        starts: &[(Vec<f32>, Vec<f32>)],
        steps: usize,
        penalty: f64,
    ) -> anyhow::Result<ModelScore> {
        let mut s = ModelScore::default();
        let n = starts.len() as f64;
        for (q, v) in starts {
            let sim = rlsysid_core::simulate(&self.members, policy, &self.task, q, v, steps)?;
            let u: f64 = sim.disagreement.iter().sum();
            s.ret += sim.ret() / n;
            s.penalised += (sim.ret() - penalty * u) / n;
            s.len += sim.len() as f64 / n;
            s.u_mean += u / sim.len().max(1) as f64 / n;
        }
        if self.members.len() > 1 {
            for m in &self.members {
                let mut r = 0.0;
                for (q, v) in starts {
                    let one = std::slice::from_ref(m);
                    r += rlsysid_core::simulate(one, policy, &self.task, q, v, steps)?.ret() / n;
                }
                s.members.push(r);
            }
        }
        s.worst_member = s.members.iter().copied().fold(s.ret, f64::min);
        Ok(s)
    }
}

/// The model's estimate of a policy (means over the start states).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ModelScore {
    /// The return in the ensemble's mean.
    pub ret: f64,
    /// The same less λ Σ u.
    pub penalised: f64,
    pub len: f64,
    pub u_mean: f64,
    /// Each member's return on its own (empty for one model).
    #[serde(default)]
    pub members: Vec<f64>,
    /// The lowest of those and the mean's: MOReL's pessimism, a policy is as good as the
    /// member that thinks least of it (a fall one member predicts is not averaged away).
    #[serde(default)]
    pub worst_member: f64,
}

impl ModelScore {
    /// The mean of the members' own returns (the mean's return for one model).
    pub fn members_mean(&self) -> f64 {
        if self.members.is_empty() {
            self.ret
        } else {
            self.members.iter().sum::<f64>() / self.members.len() as f64
        }
    }
}

/// By which score a run keeps its policy.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Select {
    /// The ensemble mean's return less λ Σ u.
    Penalised,
    /// The lowest of the members' own returns (and the mean's).
    WorstMember,
    /// The mean of the members' own returns: the policy's expected return over the
    /// ensemble, each member one plausible dynamics (the mean's return for one model). The
    /// ensemble mean is a smoother system than any member — averaging their next states
    /// averages their falls away — so its return flatters a policy that one member in
    /// five sees falling; this counts that member's fall at a fifth of its weight.
    MembersMean,
}

impl Select {
    /// The score `s` is ranked by.
    pub fn of(self, s: &ModelScore) -> f64 {
        match self {
            Select::Penalised => s.penalised,
            Select::WorstMember => s.worst_member,
            Select::MembersMean => s.members_mean(),
        }
    }
}

crate::setting_choice!(Select);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::td3bc::AgentConfig;
    use crate::control::transitions::recorded;
    use rlsysid_core::{open_file, EnvKind, Episode, EpisodeSet, Loaded};

    /// The shipped Hopper ensemble, and recorded Hopper states sinking through the health
    /// rule's height 0.7 (rootz 0.69 … 0.75 falling at 1.5 m/s), where its members disagree
    /// about which of them are still healthy after one step.
    fn hopper() -> (ModelEnv, Recorded) {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../data/models/hopper-mixed-ensemble.safetensors"
        );
        let Loaded::Ensemble(e) = open_file(&std::fs::read(path).unwrap()).unwrap() else {
            panic!("{path} is not an ensemble")
        };
        let members: Vec<OpenLoop> = e.members.iter().map(|m| OpenLoop::new(m).unwrap()).collect();
        let env = ModelEnv {
            task: GymTask::v5(EnvKind::Hopper),
            dt: members[0].meta().dt,
            members,
        };
        let mut set = EpisodeSet::for_env(EnvKind::Hopper);
        for (k, z) in (0..25).map(|k| (k, 0.69 + 0.0025 * k as f32)) {
            let qpos = [0.5, z, 0.1, -0.4, -0.3, 0.2].repeat(2);
            let qvel = [0.5, -1.5, 0.8, -1.0, 0.5, 0.0].repeat(2);
            let act = vec![0.2; 6];
            set.episodes
                .push(Episode::new(format!("e{k}"), qpos, qvel, act, (6, 6, 3)).unwrap());
        }
        let rec = recorded(&set, &env.task, 1.0);
        (env, rec)
    }

    /// With `--terminate any-member` a row ends exactly where some member's next state is
    /// unhealthy (counted here from the members' own predictions), which includes every row
    /// the drawn member ends; and the case is not trivial: some rows end under one rule only.
    #[test]
    fn any_member_termination_ends_the_rows_some_member_sees_falling() {
        let (env, rec) = hopper();
        let cfg = AgentConfig {
            hidden: vec![8],
            actor_lr: 3e-4,
            critic_lr: 3e-4,
            gamma: 0.99,
            tau: 0.005,
            policy_noise: 0.2,
            noise_clip: 0.5,
            policy_every: 2,
            alpha: 2.5,
        };
        let agent = Td3Bc::new(cfg, rec.trans.obs_dim, rec.trans.act_dim, 0).unwrap();
        let mut b = Branching {
            horizon: 1,
            starts: 400,
            explore_noise: 0.0,
            penalty: 0.0,
            halt: None,
            halt_penalty: 0.0,
            terminate: Terminate::Sampled,
        };
        let (sampled, s_stats) = env.branch(&agent, &rec, &b, &mut Rng::new(7)).unwrap();
        b.terminate = Terminate::AnyMember;
        let (any, a_stats) = env.branch(&agent, &rec, &b, &mut Rng::new(7)).unwrap();
        // the same starts and actions (noise 0, one step): rows pair up
        assert_eq!(sampled.len(), any.len());
        let (od, ad) = (rec.trans.obs_dim, rec.trans.act_dim);
        let mut expected = 0;
        for i in 0..any.len() {
            assert_eq!(sampled.obs[i * od..(i + 1) * od], any.obs[i * od..(i + 1) * od]);
            // which recorded state this row started from: its observation names it
            let j = (0..rec.trans.len())
                .find(|&j| rec.trans.obs[j * od..(j + 1) * od] == any.obs[i * od..(i + 1) * od])
                .unwrap();
            let (q, v) = (&rec.qpos[j * 6..(j + 1) * 6], &rec.qvel[j * 6..(j + 1) * 6]);
            let a = &any.act[i * ad..(i + 1) * ad];
            let falls = env.members.iter().any(|m| {
                let (q2, v2) = m.step(q, v, a, 1).unwrap();
                env.task.reward(env.dt, q, &q2, &v2, a).1
            });
            expected += usize::from(falls);
            assert_eq!(any.done[i] > 0.5, falls, "row {i} from state {j}");
            assert!(
                sampled.done[i] <= any.done[i],
                "row {i}: the drawn member's fall is a fall of some member"
            );
        }
        let ends = |t: &Transitions| t.done.iter().filter(|&&d| d > 0.5).count();
        assert_eq!(ends(&any), expected);
        assert!(
            ends(&any) > ends(&sampled) && ends(&sampled) > 0,
            "{} vs {}",
            ends(&any),
            ends(&sampled)
        );
        assert!(a_stats.terminated > s_stats.terminated);
    }
}
