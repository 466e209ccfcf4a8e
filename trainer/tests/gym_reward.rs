//! The core's Gymnasium v5 reward and termination (`rlsysid_core::engine::gym`) against what the
//! real simulator recorded in the bundled D4RL-like files (`data/<env>-mixed-*-v2.hdf5`,
//! simulated by Gymnasium 1.4's `Hopper-v5`, `Walker2d-v5`, `HalfCheetah-v5`).
//!
//! Row t of a file holds the state before step t (`infos/qpos`, `infos/qvel`, float64),
//! the action and the reward of step t. Inside an episode the state after step t is row
//! t + 1, so every reward but the episode's last is recomputed from the file's states and
//! must equal the recorded one to 1e-5 (the rewards are stored as float32). The last
//! row's next state is only in `next_observations` (without rootx, velocities clipped),
//! enough for its termination: `terminals` must be true exactly where the state after the
//! step is unhealthy, on every row.

use std::path::PathBuf;

use rlsysid_core::{EnvKind, GymTask};

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data").join(name)
}

fn matrix<T: hdf5::H5Type + Copy>(f: &hdf5::File, key: &str) -> (Vec<T>, usize) {
    let ds = f.dataset(key).unwrap();
    let shape = ds.shape();
    let cols = shape.get(1).copied().unwrap_or(1);
    (ds.read_raw().unwrap(), cols)
}

fn check(name: &str, env: EnvKind) -> (usize, usize) {
    let f = hdf5::File::open(data(name)).unwrap();
    let dt: f64 = f.attr("dt").unwrap().read_scalar().unwrap();
    assert!((dt - env.dt()).abs() < 1e-12, "{name}: dt {dt}");
    let (qpos, nq) = matrix::<f64>(&f, "infos/qpos");
    let (qvel, nv) = matrix::<f64>(&f, "infos/qvel");
    let (act, na) = matrix::<f32>(&f, "actions");
    let (next_obs, no) = matrix::<f32>(&f, "next_observations");
    let (rewards, _) = matrix::<f32>(&f, "rewards");
    let (terms, _) = matrix::<bool>(&f, "terminals");
    let (touts, _) = matrix::<bool>(&f, "timeouts");
    assert_eq!(
        (nq, nv, na, no),
        (env.nq(), env.nv(), env.act_dim(), env.obs_dim()),
        "{name}"
    );
    let task = GymTask::v5(env);
    let n = rewards.len();
    let (mut rewards_checked, mut terminal_rows) = (0, 0);
    let mut worst = 0.0f64;
    for t in 0..n {
        let last = terms[t] || touts[t] || t + 1 == n;
        let a = &act[t * na..(t + 1) * na];
        if !last {
            let (q0, q1) = (&qpos[t * nq..(t + 1) * nq], &qpos[(t + 1) * nq..(t + 2) * nq]);
            let v1 = &qvel[(t + 1) * nv..(t + 2) * nv];
            let (r, term) = task.reward(dt, q0, q1, v1, a);
            let d = (r - rewards[t] as f64).abs();
            worst = worst.max(d);
            assert!(d < 1e-5, "{name} row {t}: reward {r} but {} recorded", rewards[t]);
            assert!(!term, "{name} row {t}: unhealthy inside an episode");
            rewards_checked += 1;
        } else {
            // the state after the last step, from its observation: rootx is not in it (the
            // health test does not read it) and the velocities are clipped to ±10, inside
            // Hopper's ±100 state range either way
            let o = &next_obs[t * no..(t + 1) * no];
            let mut q = vec![0.0f32; nq];
            q[1..].copy_from_slice(&o[..nq - 1]);
            let v = &o[nq - 1..];
            let unhealthy = !task.is_healthy(&q, v);
            assert_eq!(
                terms[t],
                task.terminate_when_unhealthy && unhealthy,
                "{name} row {t}: terminal flag {} but the next state is {}",
                terms[t],
                if unhealthy { "unhealthy" } else { "healthy" }
            );
            terminal_rows += usize::from(terms[t]);
        }
    }
    println!("{name}: {rewards_checked} rewards, worst difference {worst:.2e}, {terminal_rows} terminal rows");
    (rewards_checked, terminal_rows)
}

#[test]
fn gym_v5_rewards_and_terminations_match_the_recorded_ones() {
    for (name, env) in [
        ("hopper-mixed-train-v2.hdf5", EnvKind::Hopper),
        ("hopper-mixed-test-v2.hdf5", EnvKind::Hopper),
        ("walker2d-mixed-train-v2.hdf5", EnvKind::Walker2d),
        ("walker2d-mixed-test-v2.hdf5", EnvKind::Walker2d),
        ("halfcheetah-mixed-train-v2.hdf5", EnvKind::HalfCheetah),
        ("halfcheetah-mixed-test-v2.hdf5", EnvKind::HalfCheetah),
    ] {
        let (rewards, terminals) = check(name, env);
        assert!(rewards > 7000, "{name}: only {rewards} rewards checked");
        // Hopper and Walker2d episodes end by falling; HalfCheetah's never terminate
        assert_eq!(
            terminals > 0,
            env != EnvKind::HalfCheetah,
            "{name}: {terminals} terminal rows"
        );
    }
}
