//! The model and critic files must load in Python's `safetensors` package (docs/method.md §5).
//! This test needs `python3` with `safetensors` and `numpy`; without them it FAILS and says
//! how to install them (CI: `pip install safetensors numpy`).

use std::path::PathBuf;
use std::process::Command;

use rlsysid::data::{load_datasets, LoadOptions};
use rlsysid::learn::{Limits, Run, RunOptions, SacLearner, TrainConfig};

const SCRIPT: &str = r#"
import json, sys
from safetensors import safe_open
from safetensors.numpy import load_file
m = load_file(sys.argv[1])
c = load_file(sys.argv[2])
with safe_open(sys.argv[1], framework="numpy") as f:
    meta = json.loads(f.metadata()["rlsysid"])
assert meta["algorithm"] == "sac", meta["algorithm"]
h = meta["network"]["hidden"]
assert m["actor.trunk.0.weight"].shape == (h[0], meta["network"]["input_dim"]), m["actor.trunk.0.weight"].shape
assert m["actor.mu.weight"].shape == (meta["network"]["output_dim"], h[-1])
assert c["critic0.head.weight"].shape[0] == meta["training"]["config"]["sac"]["n_quantiles"]
assert all(k.startswith(("critic", "target")) for k in c)
print("ok", len(m), len(c))
"#;

#[test]
fn model_files_load_in_python_safetensors() {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/hopper-train-v2.hdf5");
    let train = load_datasets(
        &[p],
        &LoadOptions {
            min_len: 100,
            ..LoadOptions::default()
        },
    )
    .unwrap();
    let mut c = TrainConfig::for_learner(rlsysid::learn::Preset::Quick, rlsysid::learn::Algo::Sac);
    c.model.hidden = vec![8];
    let s = c.learner.sac_mut().unwrap();
    s.schedule.episodes = 2;
    s.sac.critic_hidden = vec![8];
    s.sac.batch_size = 16;
    c.run.eval_every = 0;
    let dir = std::env::temp_dir().join(format!("rlsysid-py-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut t = Run::<SacLearner>::new(c, train, None, &dir, &Limits::default()).unwrap();
    assert!(t.train(&RunOptions::default()).unwrap());
    let out = Command::new("python3")
        .arg("-c")
        .arg(SCRIPT)
        .arg(dir.join("model.safetensors"))
        .arg(dir.join("critics.safetensors"))
        .output();
    let out = match out {
        Ok(o) => o,
        Err(e) => panic!("python3 is not available ({e}); install Python 3 and `pip install safetensors numpy`"),
    };
    let stderr = String::from_utf8_lossy(&out.stderr);
    if stderr.contains("ModuleNotFoundError") {
        panic!("Python lacks a package this test needs: {stderr}\ninstall with `pip install safetensors numpy`");
    }
    assert!(out.status.success(), "Python could not read the files:\n{stderr}");
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("ok"));
    let _ = std::fs::remove_dir_all(&dir);
}
