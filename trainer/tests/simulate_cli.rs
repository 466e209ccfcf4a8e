//! `rlsysid simulate`: a shipped Markov model driven by a behaviour policy gives what the
//! core's closed loop gives, an ensemble reports its members' disagreement, and what a
//! simulator cannot take (a windowed model, a policy of another system, no episodes) is a
//! one-line error with nothing written.

mod common;

use common::{bin, data, fresh};

fn simulate(args: &[&str]) -> std::process::Output {
    bin().arg("simulate").args(args).output().unwrap()
}

#[test]
fn a_policy_drives_a_shipped_model_and_an_ensemble() {
    let dir = fresh("simulate");
    let out = dir.join("sim.json");
    let (model, ens) = (
        data("models/hopper-mixed-rollout.safetensors"),
        data("models/hopper-mixed-ensemble.safetensors"),
    );
    let (policy, test) = (
        data("policies/hopper-expert.safetensors"),
        data("hopper-mixed-test-v2.hdf5"),
    );
    for (m, members) in [(&model, 1), (&ens, 5)] {
        let o = bin()
            .arg("simulate")
            .arg("--model")
            .arg(m)
            .arg("--policy")
            .arg(&policy)
            .arg("--data")
            .arg(&test)
            .args(["--episodes", "2", "--max-steps", "50", "--json"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        assert_eq!(doc["members"], members);
        let p = &doc["policies"][0];
        assert_eq!(p["level"], "expert");
        let eps = p["episodes"].as_array().unwrap();
        assert_eq!(eps.len(), 2);
        for e in eps {
            let len = e["length"].as_u64().unwrap();
            assert!((1..=50).contains(&len), "{e}");
            assert_eq!(e["terminated"].as_bool().unwrap(), len < 50, "{e}");
            assert!(e["return"].as_f64().unwrap().is_finite());
            assert_eq!(e["mean_disagreement"].is_null(), members == 1, "{e}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn what_a_simulator_cannot_take_is_one_line() {
    let dir = fresh("simulate-bad");
    let out = dir.join("sim.json");
    let out_s = out.display().to_string();
    let d = |n: &str| data(n).display().to_string();
    let (model, sac) = (
        d("models/hopper-mixed-rollout.safetensors"),
        d("models/hopper-mixed-sac.safetensors"),
    );
    let (hopper, cheetah, test) = (
        d("policies/hopper-medium.safetensors"),
        d("policies/halfcheetah-medium.safetensors"),
        d("hopper-mixed-test-v2.hdf5"),
    );
    for (args, want) in [
        (
            vec!["--model", &sac, "--policy", &hopper],
            "a simulator steps a Markov model",
        ),
        (
            vec!["--model", &model, "--policy", &cheetah],
            "controls HalfCheetah, and the model is of Hopper",
        ),
        (vec!["--model", &model, "--policy", &model], "--policy"),
        (
            vec!["--model", &model, "--policy", &hopper, "--episodes", "0"],
            "at least 1",
        ),
    ] {
        let o = simulate(&[args.as_slice(), &["--data", &test, "--json", &out_s]].concat());
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{args:?}: {err}");
        assert!(lines[0].contains(want), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} wrote {out_s}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
