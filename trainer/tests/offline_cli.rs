//! `rlsysid offline` on a tiny configuration (seconds): the policy it writes is an SB3 SAC
//! actor that the core and the data generator's numpy runner both play, with the same
//! actions; a run stopped and resumed ends where an uninterrupted one does; what it cannot
//! take (a model of another system, a windowed model, settings out of range, flags with
//! --resume) is a one-line error with nothing left behind.
//!
//! The numpy check needs `python3` with `numpy` (as `train_python.rs`); without it it FAILS
//! and says so.

mod common;

use std::path::Path;
use std::process::Command;

use common::{bin, data, fresh};
use rlsysid_core::Policy;

/// The tiny configuration: 60 updates of 16 × 16 networks, rollouts of 3 steps from 16
/// states every 20 updates, two 50-step scorings.
const TINY: &[&str] = &[
    "--updates",
    "60",
    "--batch-size",
    "32",
    "--hidden",
    "16,16",
    "--horizon",
    "3",
    "--rollout-every",
    "20",
    "--rollout-starts",
    "16",
    "--eval-every",
    "30",
    "--eval-starts",
    "2",
    "--eval-steps",
    "50",
    "--save-every",
    "20",
    "--no-progress",
];

fn offline(out: &Path, extra: &[&str]) -> std::process::Output {
    bin()
        .arg("offline")
        .arg("--model")
        .arg(data("models/hopper-mixed-ensemble.safetensors"))
        .arg("--data")
        .arg(data("hopper-test-v2.hdf5"))
        .arg("--out")
        .arg(out)
        .args(TINY)
        .args(extra)
        .output()
        .unwrap()
}

fn ok(o: &std::process::Output) {
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

const NUMPY: &str = r#"
import json, sys
sys.path.insert(0, sys.argv[1])
import numpy as np
from policy_np import load_policy
p = load_policy(sys.argv[2])
obs = np.array(json.loads(sys.argv[3]))
print(json.dumps([list(p.act(o, None, deterministic=True)[0]) for o in obs]))
"#;

#[test]
fn the_policy_is_played_alike_by_the_core_and_the_numpy_runner() {
    let dir = fresh("offline-tiny");
    let run = dir.join("run");
    let o = offline(&run, &[]);
    ok(&o);
    let metrics = std::fs::read_to_string(run.join("metrics.jsonl")).unwrap();
    assert_eq!(metrics.lines().count(), 2, "{metrics}");
    let first: serde_json::Value = serde_json::from_str(metrics.lines().next().unwrap()).unwrap();
    assert_eq!(first["update"], 30);
    assert!(first["branch"]["transitions"].as_u64().unwrap() > 0, "{first}");
    let path = run.join("policy.safetensors");
    let p = Policy::read(&path).unwrap();
    assert_eq!((p.obs_dim(), p.act_dim(), p.level.as_deref()), (11, 3, Some("offline")));
    assert!(Policy::read(&run.join("policy-last.safetensors")).is_ok());
    // the same actions from the numpy runner of lab/datagen (the behaviour policies' player)
    let obs: Vec<Vec<f64>> = (0..4)
        .map(|k| (0..11).map(|i| ((i * 7 + k * 3) as f64 * 0.31).sin()).collect())
        .collect();
    let lab = data("../lab/datagen");
    let out = Command::new("python3")
        .arg("-c")
        .arg(NUMPY)
        .arg(&lab)
        .arg(&path)
        .arg(serde_json::to_string(&obs).unwrap())
        .output()
        .unwrap_or_else(|e| panic!("python3 is not available ({e}); install Python 3 with numpy"));
    assert!(
        out.status.success(),
        "the numpy runner (python3 with numpy) failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let np: Vec<Vec<f64>> = serde_json::from_slice(&out.stdout).unwrap();
    for (o, a_np) in obs.iter().zip(&np) {
        let mut a = vec![0.0; 3];
        p.act(o, &mut a).unwrap();
        for (x, y) in a.iter().zip(a_np) {
            assert!((x - y).abs() < 1e-6, "core {a:?}, numpy {a_np:?}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_stopped_run_resumes_to_the_same_policy() {
    let dir = fresh("offline-resume");
    let (whole, parts) = (dir.join("whole"), dir.join("parts"));
    ok(&offline(&whole, &[]));
    let o = offline(&parts, &["--stop-after", "25"]);
    ok(&o);
    assert!(String::from_utf8_lossy(&o.stdout).contains("stopped at update 25 of 60"));
    assert!(!parts.join("policy-last.safetensors").exists());
    let o = bin()
        .arg("offline")
        .arg("--resume")
        .arg(&parts)
        .arg("--no-progress")
        .output()
        .unwrap();
    ok(&o);
    for f in ["policy.safetensors", "policy-last.safetensors"] {
        let (a, b) = (
            Policy::read(&whole.join(f)).unwrap(),
            Policy::read(&parts.join(f)).unwrap(),
        );
        assert!(a == b, "{f} differs after a resume");
    }
    assert_eq!(
        std::fs::read_to_string(whole.join("metrics.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["model"].clone())
            .collect::<Vec<_>>(),
        std::fs::read_to_string(parts.join("metrics.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["model"].clone())
            .collect::<Vec<_>>()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// One line on stderr, a failure status, and no run folder left.
fn refused(o: &std::process::Output, out: &Path, says: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "accepted: {err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains(says), "{err}");
    assert!(!out.exists(), "{} was left behind", out.display());
}

#[test]
fn what_the_learner_cannot_take_is_one_line() {
    let dir = fresh("offline-bad");
    let out = dir.join("run");
    let with_model = |model: &str| {
        bin()
            .arg("offline")
            .arg("--model")
            .arg(data(model))
            .arg("--data")
            .arg(data("hopper-test-v2.hdf5"))
            .arg("--out")
            .arg(&out)
            .args(TINY)
            .output()
            .unwrap()
    };
    refused(
        &with_model("models/walker2d-mixed-ensemble.safetensors"),
        &out,
        "is a model of Walker2d, and --data holds Hopper episodes",
    );
    refused(
        &with_model("models/hopper-sac.safetensors"),
        &out,
        "steps a Markov model (window 1)",
    );
    refused(
        &offline(&out, &["--real-ratio", "1.5"]),
        &out,
        "--real-ratio must be a number in [0, 1]",
    );
    refused(&offline(&out, &["--bc-top", "0"]), &out, "--bc-top must be");
    // flags with --resume would not apply
    ok(&offline(&out, &["--stop-after", "5"]));
    let o = bin()
        .arg("offline")
        .arg("--resume")
        .arg(&out)
        .args(["--alpha", "1"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("--alpha would not apply"), "{err}");
    // a new run into a folder that holds one
    let o = offline(&out, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("already holds a run"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--select worst-member` ranks by the lowest member's own return, which is at most the
/// ensemble mean's, `--select members-mean` by the mean of the members' own returns;
/// `--keep-scored` keeps every scored actor, and the kept policy is the scored actor of the
/// highest such score.
#[test]
fn the_member_rules_and_the_kept_actors() {
    let dir = fresh("offline-select");
    for rule in ["worst-member", "members-mean"] {
        let run = dir.join(rule);
        ok(&offline(&run, &["--select", rule, "--keep-scored"]));
        let lines: Vec<serde_json::Value> = std::fs::read_to_string(run.join("metrics.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        let mut best = (0u64, f64::NEG_INFINITY);
        for l in &lines {
            let m = &l["model"];
            let members: Vec<f64> = serde_json::from_value(m["members"].clone()).unwrap();
            assert_eq!(members.len(), 5);
            let worst = m["worst_member"].as_f64().unwrap();
            let lowest = members.iter().copied().fold(m["ret"].as_f64().unwrap(), f64::min);
            assert!((worst - lowest).abs() < 1e-9, "{m}");
            let score = if rule == "worst-member" {
                worst
            } else {
                members.iter().sum::<f64>() / 5.0
            };
            if score > best.1 {
                best = (l["update"].as_u64().unwrap(), score);
            }
            assert!(run.join(format!("scored/update-{}.safetensors", l["update"])).exists());
        }
        let kept = Policy::read(&run.join("policy.safetensors")).unwrap();
        let scored = Policy::read(&run.join(format!("scored/update-{}.safetensors", best.0))).unwrap();
        assert!(
            kept == scored,
            "{rule}: the kept policy is not the scored actor of update {}",
            best.0
        );
        let config: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.join("config.json")).unwrap()).unwrap();
        assert_eq!(config["settings"]["select"], rule);
        assert_eq!(config["settings"]["terminate"], "sampled");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
