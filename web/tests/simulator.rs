//! The simulator view's state: a behaviour policy driving a bundled Markov model
//! closed-loop from the start of the policy's real MuJoCo run. Known answers: the model's
//! return and length are what `rlsysid simulate` prints for the same model, policy and
//! start (`rlsysid simulate --model data/models/hopper-mixed-{rollout,ensemble}.safetensors
//! --policy data/policies/hopper-{random,medium,expert,offline}.safetensors --data
//! data/hopper-mixed-test-v2.hdf5 --episodes 1 --json OUT`, the first start of the test file,
//! which the real runs start from too); the real run's return is MuJoCo's as
//! `lab/offline/hacker_gap.py` recorded it (docs/results/offline/hacker-gap/hacker-gap.json,
//! first start; the offline policy's from `hacker_gap.py --record`'s file), less the one step
//! the episode file does not hold.

use rlsysid_core::{simulate, GymTask, OpenLoop};
use rlsysid_web::bundled::{self, BundledFile, BundledSystem, Part, PolicyLevel};
use rlsysid_web::state::simulator::{leaves_at, LEAVES_AT_RMS, MAX_STEPS};
use rlsysid_web::state::{Playground, Settings, View};

fn real() -> bool {
    bundled::default_system().real_runs.is_some()
}

/// (level, model label, return, length, terminated) as `rlsysid simulate` printed them.
const SIMULATE: [(PolicyLevel, &str, f64, usize, bool); 8] = [
    (PolicyLevel::Random, "ROLLOUT", 182.6514812691989, 231, true),
    (PolicyLevel::Medium, "ROLLOUT", 3247.7199554936615, 994, true),
    (PolicyLevel::Expert, "ROLLOUT", 1109.7095120344645, 354, true),
    (PolicyLevel::Random, "ROLLOUT ×5", 185.03568337477807, 182, true),
    (PolicyLevel::Medium, "ROLLOUT ×5", 1280.4698602047674, 413, true),
    (PolicyLevel::Expert, "ROLLOUT ×5", 3191.5083370531293, 1000, false),
    // the policy trained offline inside the models (data/policies/hopper-offline.safetensors)
    (PolicyLevel::Offline, "ROLLOUT", 913.8477279162468, 305, true),
    (PolicyLevel::Offline, "ROLLOUT ×5", 3114.096968222471, 1000, false),
];

/// (level, MuJoCo's return, length) of the real runs, first start.
const REAL: [(PolicyLevel, f64, usize); 4] = [
    (PolicyLevel::Random, 100.41721831323997, 105),
    (PolicyLevel::Medium, 1051.6700887775899, 342),
    (PolicyLevel::Expert, 1295.8954550033, 401),
    // the sum of the recorded file's float32 rewards
    (PolicyLevel::Offline, 1855.789918065071, 578),
];

#[test]
fn the_models_return_is_what_rlsysid_simulate_prints() {
    if !real() {
        eprintln!("skipped: no bundled real runs");
        return;
    }
    let mut p = Playground::with_bundled(Settings::default());
    // random, medium, expert (and an offline-trained policy where one is in data/policies/)
    let levels: Vec<PolicyLevel> = p.policies.iter().map(|x| x.level).collect();
    assert_eq!(
        levels[..3],
        [PolicyLevel::Random, PolicyLevel::Medium, PolicyLevel::Expert]
    );
    assert_eq!(
        levels,
        [
            PolicyLevel::Random,
            PolicyLevel::Medium,
            PolicyLevel::Expert,
            PolicyLevel::Offline
        ],
        "data/policies/hopper-offline.safetensors is bundled"
    );
    // one real run per policy, the offline one's included
    assert_eq!(p.real_runs.as_ref().unwrap().episodes.len(), 4);
    // opens on the medium policy in the rollout model
    let sim = p.simulation.as_ref().expect("a simulation");
    assert_eq!((sim.level, sim.model.as_str()), (PolicyLevel::Medium, "ROLLOUT"));
    assert_eq!(
        p.markov_models().iter().map(|(l, _)| l.as_str()).collect::<Vec<_>>(),
        ["ROLLOUT", "ROLLOUT ×5"]
    );
    for (level, model, ret, len, terminated) in SIMULATE {
        p.set_sim_level(level);
        p.set_sim_model(model);
        p.run_simulation_to_end();
        let sim = p.simulation.as_ref().unwrap();
        assert!(sim.done && sim.error.is_none());
        assert_eq!(
            (sim.model_len(), sim.sim.terminated),
            (len, terminated),
            "{level:?} in {model}"
        );
        assert!(
            (sim.model_return() - ret).abs() < 1e-9,
            "{level:?} in {model}: {} vs rlsysid simulate's {ret}",
            sim.model_return()
        );
        assert_eq!(sim.sim.disagreement.len(), if model.contains('×') { len } else { 0 });
    }
}

#[test]
fn the_real_runs_are_mujocos_and_the_model_leaves_them() {
    if !real() {
        eprintln!("skipped: no bundled real runs");
        return;
    }
    let mut p = Playground::with_bundled(Settings::default());
    p.set_sim_model("ROLLOUT");
    for (level, ret, len) in REAL {
        p.set_sim_level(level);
        p.run_simulation_to_end();
        let sim = p.simulation.as_ref().unwrap();
        assert!(sim.recorded, "{level:?} has its real run");
        assert_eq!(sim.real_len(), Some(len), "{level:?}");
        // the file holds len − 1 transitions: MuJoCo's return but its last step's reward
        // (a few at most: 1 for being healthy, the forward speed, the control cost; the
        // step into a fall can pay less than nothing)
        let r = sim.real_return().unwrap();
        assert!((ret - r).abs() < 5.0, "{level:?}: {r} vs MuJoCo's {ret}");
        let at = sim
            .leaves_at()
            .expect("the rollout model leaves every real run of Hopper");
        assert!(at > 0 && at <= len.min(sim.model_len()), "{level:?}: leaves at {at}");
    }
    // medium: the real hopper falls at 342, the model keeps it up to 994, so they part
    // before the fall at the latest
    p.set_sim_level(PolicyLevel::Medium);
    p.run_simulation_to_end();
    assert!(p.simulation.as_ref().unwrap().leaves_at().unwrap() <= 342);
}

#[test]
fn chunked_steps_make_the_same_episode_as_one_call() {
    if !real() {
        return;
    }
    let mut p = Playground::with_bundled(Settings::default());
    p.set_sim_level(PolicyLevel::Expert);
    p.set_sim_model("ROLLOUT ×5");
    let mut n = 0;
    while p.step_simulation(web_time::Duration::ZERO) {
        n += 1;
    }
    assert!(n > 10, "advanced a chunk at a time ({n} chunks)");
    let sim = p.simulation.as_ref().unwrap();
    let m = p.models.iter().find(|m| m.label == "ROLLOUT ×5").unwrap();
    let members: Vec<OpenLoop> = m.model.members.iter().map(|x| OpenLoop::new(x).unwrap()).collect();
    let policy = &p
        .policies
        .iter()
        .find(|x| x.level == PolicyLevel::Expert)
        .unwrap()
        .policy;
    let start = &sim.real;
    let whole = simulate(
        &members,
        policy,
        &GymTask::v5(sim.meta().env),
        &start.qpos[..start.nq],
        &start.qvel[..start.nv],
        MAX_STEPS,
    )
    .unwrap();
    assert_eq!(whole, sim.sim);
}

#[test]
fn leaving_is_the_first_row_off_by_more_than_the_threshold() {
    if !real() {
        return;
    }
    let p = Playground::with_bundled(Settings::default());
    let meta = &p.models[0].model.members[0].meta;
    let nq = meta.layout.nq;
    let real: Vec<f32> = (0..10 * nq).map(|i| (i % 7) as f32 * 0.1).collect();
    // the same rows, the same length: never
    assert_eq!(leaves_at(meta, &real, &real, nq, Some(10)), None);
    // still running, shorter: not yet
    assert_eq!(leaves_at(meta, &real, &real[..4 * nq], nq, None), None);
    // ended shorter without parting: where it ended (one fell, the other did not)
    assert_eq!(leaves_at(meta, &real, &real[..4 * nq], nq, Some(4)), Some(4));
    // every position off by 2·threshold in scaled units from row 6 on: row 6
    let s = &meta.scalers.qpos;
    let mut off = real.clone();
    for t in 6..10 {
        for j in 0..nq {
            let x = &mut off[t * nq + j];
            *x = s.unscale(j, s.scale(j, *x) + 2.0 * LEAVES_AT_RMS as f32);
        }
    }
    assert_eq!(leaves_at(meta, &real, &off, nq, Some(10)), Some(6));
    // off by half the threshold: never
    let mut near = real.clone();
    for t in 2..10 {
        for j in 0..nq {
            let x = &mut near[t * nq + j];
            *x = s.unscale(j, s.scale(j, *x) + 0.5 * LEAVES_AT_RMS as f32);
        }
    }
    assert_eq!(leaves_at(meta, &real, &near, nq, Some(10)), None);
}

#[test]
fn the_view_switch_and_a_system_without_policies() {
    let mut p = Playground::new(Settings::default());
    assert_eq!(p.view, View::Forecasts);
    p.set_view(View::Simulator);
    assert_eq!(p.view, View::Simulator);
    // the user's own episodes and model: no policies, no simulation, no error
    p.load_bytes(
        "eps",
        include_bytes!("../../tests/fixtures/fixture-episodes.safetensors"),
    )
    .unwrap();
    p.load_bytes(
        "model",
        include_bytes!("../../tests/fixtures/fixture-model.safetensors"),
    )
    .unwrap();
    assert!(p.simulation.is_none() && p.sim_error.is_none());
}

/// A system whose files are not in the binary, as in the browser.
static FETCHED: BundledSystem = BundledSystem {
    name: "Fixture",
    episodes: BundledFile {
        label: "episodes",
        file: "fixture-episodes.safetensors",
        real: false,
        size: 1,
        bytes: None,
    },
    models: &[BundledFile {
        label: "model",
        file: "fixture-model.safetensors",
        real: false,
        size: 1,
        bytes: None,
    }],
    policies: &[],
    real_runs: None,
    missing: &[],
};

#[test]
fn a_system_not_in_the_binary_is_downloaded_then_opened() {
    let mut p = Playground::new(Settings::default());
    p.open_bundled(&FETCHED);
    assert!(
        p.episodes.is_none() && p.models.is_empty(),
        "nothing until the files come"
    );
    assert_eq!(p.system_selected(), Some("Fixture"));
    assert!(p
        .message
        .as_ref()
        .unwrap()
        .text
        .starts_with("downloading Fixture's episodes and models"));
    let asked = p.take_fetch_requests();
    assert!(asked.len() == 1 && std::ptr::eq(asked[0].0, &FETCHED) && asked[0].1 == Part::Forecasts);
    assert!(p.take_fetch_requests().is_empty(), "asked for once");
    // a late answer for another system changes nothing
    p.receive_system("Walker2d", Part::Forecasts, vec![]);
    assert!(p.episodes.is_none() && p.fetching.is_some());
    let eps = include_bytes!("../../tests/fixtures/fixture-episodes.safetensors").to_vec();
    let model = include_bytes!("../../tests/fixtures/fixture-model.safetensors").to_vec();
    p.receive_system("Fixture", Part::Forecasts, vec![Ok(eps.clone()), Ok(model)]);
    assert_eq!(p.system.as_deref(), Some("Fixture"));
    assert!(p.fetching.is_none());
    assert_eq!((p.episode_count(), p.models.len()), (2, 1));
    assert!(!p.message.as_ref().unwrap().error, "{:?}", p.message);
    // a failed download says which file and why; the rest loads
    p.open_bundled(&FETCHED);
    p.receive_system(
        "Fixture",
        Part::Forecasts,
        vec![Ok(eps), Err("HTTP 404 Not Found".into())],
    );
    let m = p.message.clone().unwrap();
    assert!(m.error, "{m:?}");
    assert_eq!(
        m.text,
        "could not download `assets/fixture-model.safetensors.planes`: HTTP 404 Not Found"
    );
    assert_eq!((p.episode_count(), p.models.len()), (2, 0));
}

#[test]
fn natively_every_bundled_file_is_in_the_binary_and_named_for_the_page() {
    for sys in bundled::SYSTEMS {
        for f in sys.all_files() {
            let b = f.bytes.expect("natively in the binary");
            assert_eq!(b.len() as u64, f.size, "{}", f.file);
            // the page's packed copy (scripts/web-assets.sh writes it; bundled::unpack)
            assert_eq!(f.url(), format!("assets/{}{}", f.file, bundled::PACKED_SUFFIX));
        }
        if sys.episodes.real {
            assert!(
                sys.policies.iter().map(|(l, _)| *l).take(3).eq([
                    PolicyLevel::Random,
                    PolicyLevel::Medium,
                    PolicyLevel::Expert
                ]),
                "{}: the three behaviour policies first",
                sys.name
            );
        }
    }
}

/// A system whose simulator files are not in the binary, as in the browser.
static FETCHED_SIM: BundledSystem = BundledSystem {
    name: "Hopper",
    episodes: BundledFile {
        label: "episodes",
        file: "hopper-mixed-test-min100-episodes.safetensors",
        real: true,
        size: 1,
        bytes: Some(include_bytes!(
            "../../data/models/hopper-mixed-test-min100-episodes.safetensors"
        )),
    },
    models: &[BundledFile {
        label: "rollout",
        file: "hopper-mixed-rollout.safetensors",
        real: true,
        size: 1,
        bytes: Some(include_bytes!("../../data/models/hopper-mixed-rollout.safetensors")),
    }],
    policies: &[(
        PolicyLevel::Medium,
        BundledFile {
            label: "medium",
            file: "hopper-medium.safetensors",
            real: true,
            size: 1,
            bytes: None,
        },
    )],
    real_runs: Some(BundledFile {
        label: "real runs",
        file: "hopper-behaviour-real-episodes.safetensors",
        real: true,
        size: 1,
        bytes: None,
    }),
    missing: &[],
};

#[test]
fn the_simulators_files_are_downloaded_when_its_view_is_first_shown() {
    let mut p = Playground::new(Settings::default());
    p.open_bundled(&FETCHED_SIM);
    // the forecasts at once, no simulator files asked for yet
    assert_eq!(p.models.len(), 1);
    assert!(p.take_fetch_requests().is_empty() && p.policies.is_empty());
    p.set_view(View::Simulator);
    let asked = p.take_fetch_requests();
    assert!(asked.len() == 1 && asked[0].1 == Part::Simulator);
    assert!(p
        .sim_error
        .as_ref()
        .unwrap()
        .starts_with("downloading Hopper's policies and real runs"));
    p.set_view(View::Forecasts);
    p.set_view(View::Simulator);
    assert!(p.take_fetch_requests().is_empty(), "asked for once");
    let policy = include_bytes!("../../data/policies/hopper-medium.safetensors").to_vec();
    let runs = include_bytes!("../../data/models/hopper-behaviour-real-episodes.safetensors").to_vec();
    p.receive_system("Hopper", Part::Simulator, vec![Ok(policy), Ok(runs)]);
    assert!(p.sim_error.is_none(), "{:?}", p.sim_error);
    p.run_simulation_to_end();
    let sim = p.simulation.as_ref().expect("a simulation once they came");
    assert_eq!((sim.level, sim.model_len()), (PolicyLevel::Medium, SIMULATE[1].3));
    assert!((sim.model_return() - SIMULATE[1].2).abs() < 1e-9);
}

#[test]
fn files_that_came_before_the_host_was_asked_are_not_asked_for() {
    // the browser downloads the first system's files before it starts the app
    let mut p = Playground::new(Settings::default());
    p.open_bundled(&FETCHED);
    let eps = include_bytes!("../../tests/fixtures/fixture-episodes.safetensors").to_vec();
    let model = include_bytes!("../../tests/fixtures/fixture-model.safetensors").to_vec();
    p.receive_system("Fixture", Part::Forecasts, vec![Ok(eps), Ok(model)]);
    assert_eq!((p.episode_count(), p.models.len()), (2, 1));
    assert!(p.take_fetch_requests().is_empty());
}
