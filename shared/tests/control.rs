//! The control layer against known answers: every behaviour policy of `data/policies/`
//! gives the numpy runner's deterministic actions (the data generator's,
//! `lab/datagen/policy_fixture.py`) to 1e-9; a policy drives the shipped Hopper model as
//! the model's own steps and the system's reward say, an ensemble of equal members is that
//! model with no disagreement, and bad inputs are errors. Run natively and in wasm (the
//! files are compiled in), so the two agree.

use rlsysid_core::{simulate, Ensemble, EnvKind, EpisodeSet, ForwardModel, GymTask, OpenLoop, Policy, PolicyAlgo};
use wasm_bindgen_test::wasm_bindgen_test;

macro_rules! policy_file {
    ($name:literal) => {
        ($name, include_bytes!(concat!("../../data/policies/", $name)).as_slice())
    };
}

const POLICIES: [(&str, &[u8]); 9] = [
    policy_file!("hopper-random.safetensors"),
    policy_file!("hopper-medium.safetensors"),
    policy_file!("hopper-expert.safetensors"),
    policy_file!("walker2d-random.safetensors"),
    policy_file!("walker2d-medium.safetensors"),
    policy_file!("walker2d-expert.safetensors"),
    policy_file!("halfcheetah-random.safetensors"),
    policy_file!("halfcheetah-medium.safetensors"),
    policy_file!("halfcheetah-expert.safetensors"),
];

fn policy(name: &str) -> Policy {
    let (_, bytes) = POLICIES.iter().find(|(n, _)| *n == name).unwrap();
    Policy::from_bytes(bytes).unwrap()
}

#[wasm_bindgen_test(unsupported = test)]
fn every_behaviour_policy_acts_as_the_numpy_runner() {
    let fixture: serde_json::Value =
        serde_json::from_str(include_str!("../../tests/fixtures/policy-actions.json")).unwrap();
    let cases = fixture["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 72);
    let mut worst = 0.0f64;
    for c in cases {
        let p = policy(c["policy"].as_str().unwrap());
        let f = |k: &str| -> Vec<f64> { c[k].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect() };
        let (obs, want) = (f("obs"), f("action"));
        let mut got = vec![0.0; p.act_dim()];
        p.act(&obs, &mut got).unwrap();
        for (g, w) in got.iter().zip(&want) {
            worst = worst.max((g - w).abs());
        }
    }
    assert!(worst < 1e-9, "largest difference from the numpy runner {worst:e}");
    let p = policy("walker2d-expert.safetensors");
    assert_eq!(
        (p.env, p.algo, p.level.as_deref()),
        (EnvKind::Walker2d, PolicyAlgo::Ppo, Some("expert"))
    );
    assert_eq!((p.obs_dim(), p.act_dim()), (17, 6));
}

#[wasm_bindgen_test(unsupported = test)]
fn bad_policy_inputs_are_errors() {
    let p = policy("hopper-medium.safetensors");
    let mut a = vec![0.0; 3];
    assert!(p.act(&[0.0; 10], &mut a).is_err(), "an observation of another size");
    let mut obs = vec![0.0; 11];
    obs[4] = f64::NAN;
    let e = p.act(&obs, &mut a).unwrap_err().to_string();
    assert!(e.contains("observation[4]"), "{e}");
    assert!(Policy::from_bytes(b"not a policy").is_err());
    // a model file is not a policy: it has no `env` string metadata of a policy
    let model = include_bytes!("../../data/models/hopper-mixed-rollout.safetensors");
    assert!(Policy::from_bytes(model).is_err());
}

fn hopper() -> (ForwardModel, EpisodeSet) {
    let m = ForwardModel::from_bytes(include_bytes!("../../data/models/hopper-mixed-rollout.safetensors")).unwrap();
    let eps = EpisodeSet::from_bytes(include_bytes!(
        "../../data/models/hopper-mixed-test-episodes.safetensors"
    ))
    .unwrap();
    (m, eps)
}

#[wasm_bindgen_test(unsupported = test)]
fn a_policy_drives_the_model_by_its_own_steps_and_the_systems_reward() {
    let (m, eps) = hopper();
    let (ep, task, p) = (
        &eps.episodes[0],
        GymTask::v5(EnvKind::Hopper),
        policy("hopper-expert.safetensors"),
    );
    let (q0, v0) = (&ep.qpos[..6], &ep.qvel[..6]);
    let ol = OpenLoop::new(&m).unwrap();
    let s = simulate(std::slice::from_ref(&ol), &p, &task, q0, v0, 200).unwrap();
    assert!(!s.is_empty() && s.len() <= 200);
    assert_eq!(
        (s.qpos.len(), s.qvel.len(), s.actions.len()),
        (6 * (s.len() + 1), 6 * (s.len() + 1), 3 * s.len())
    );
    assert!(s.disagreement.is_empty(), "one model has no disagreement");
    assert_eq!(
        s.terminated,
        s.len() < 200,
        "an episode ends early only by the health rule"
    );
    // step by step: the policy's action on the state's observation, the model's own step,
    // the v5 reward on the predicted state
    let (mut q, mut v) = (q0.to_vec(), v0.to_vec());
    let (mut obs, mut act) = (vec![0.0; 11], vec![0.0; 3]);
    for t in 0..s.len() {
        task.observation(&q, &v, &mut obs);
        p.act(&obs, &mut act).unwrap();
        let a: Vec<f32> = act.iter().map(|&x| x as f32).collect();
        assert_eq!(&s.actions[3 * t..3 * t + 3], a.as_slice(), "step {t}");
        let (nq, nv) = ol.step(&q, &v, &a, 1).unwrap();
        let (r, done) = task.reward(m.meta.dt, &q, &nq, &nv, &a);
        assert_eq!(
            (s.rewards[t], &s.qpos[6 * (t + 1)..6 * (t + 2)]),
            (r, nq.as_slice()),
            "step {t}"
        );
        assert_eq!(done, t + 1 == s.len() && s.terminated, "step {t}");
        (q, v) = (nq, nv);
    }
    assert_eq!(s.ret(), s.rewards.iter().sum::<f64>());
}

#[wasm_bindgen_test(unsupported = test)]
fn an_ensemble_of_equal_members_is_its_member_with_no_disagreement() {
    let (m, eps) = hopper();
    let ep = &eps.episodes[1];
    let (task, p) = (GymTask::v5(EnvKind::Hopper), policy("hopper-medium.safetensors"));
    let one = OpenLoop::new(&m).unwrap();
    let single = simulate(std::slice::from_ref(&one), &p, &task, &ep.qpos[..6], &ep.qvel[..6], 100).unwrap();
    let three = vec![one.clone(), one.clone(), one];
    let ens = simulate(&three, &p, &task, &ep.qpos[..6], &ep.qvel[..6], 100).unwrap();
    assert_eq!((&ens.qpos, &ens.rewards), (&single.qpos, &single.rewards));
    assert_eq!(ens.disagreement, vec![0.0; ens.len()]);
    // the shipped ensemble's members disagree
    let shipped = Ensemble::from_bytes(include_bytes!("../../data/models/hopper-mixed-ensemble.safetensors")).unwrap();
    let members: Vec<OpenLoop> = shipped.members.iter().map(|m| OpenLoop::new(m).unwrap()).collect();
    let s = simulate(&members, &p, &task, &ep.qpos[..6], &ep.qvel[..6], 100).unwrap();
    assert!(
        s.disagreement.iter().all(|u| u.is_finite() && *u > 0.0),
        "{:?}",
        &s.disagreement[..3]
    );
    // a policy of another system is refused
    let cheetah = policy("halfcheetah-medium.safetensors");
    assert!(simulate(&members, &cheetah, &task, &ep.qpos[..6], &ep.qvel[..6], 10).is_err());
}
