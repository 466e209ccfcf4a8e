//! Property tests of the trainer's own readers, beside the core's (`shared/tests/
//! fuzz_files.rs`: model, episode and ensemble files) and the HDF5 mutations
//! (`data_h5_mutation.rs`): the bounded regular-file reader every command opens files with,
//! and the `metrics.jsonl` reader behind `rlsysid curves` and the end of a run, over
//! arbitrary and damaged logs. A few seconds in all.

use std::io::Write;

use proptest::prelude::*;
use proptest::test_runner::Config;
use rlsysid::eval::curves::training_curves;
use rlsysid_core::io::files::read_regular;

fn temp(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("rlsysid-fuzz-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A number as a metrics line may hold it, from the ordinary to the absurd.
fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        (-1e3f64..1e3).prop_map(|x| x.to_string()),
        (0u64..u64::MAX).prop_map(|x| x.to_string()),
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("1e39".to_string()),
        Just("1e-300".to_string()),
        Just("0".to_string()),
        Just("\"NaN\"".to_string()),
        Just("null".to_string()),
        Just("-0.0".to_string()),
    ]
}

/// One line of a metrics log: a plausible object with fields drawn from the ones a run
/// writes, or damaged text.
fn line() -> impl Strategy<Value = String> {
    let key = prop::sample::select(vec![
        "episode",
        "round",
        "grad_steps",
        "elapsed_s",
        "actor_loss",
        "critic_loss",
        "alpha",
        "log_prob",
        "loss",
        "eval_rmse",
        "holdout_rmse",
        "eval_rollout_reward",
    ]);
    prop_oneof![
        // the counters a line needs to be drawn, then series of any value
        4 => (number(), number(), prop::collection::vec((key.clone(), number()), 0..8)).prop_map(|(u, t, kv)| {
            let mut fields = vec![format!("\"grad_steps\":{u}"), format!("\"elapsed_s\":{t}")];
            fields.extend(kv.iter().map(|(k, v)| format!("\"{k}\":{v}")));
            format!("{{{}}}", fields.join(","))
        }),
        1 => prop::collection::vec((key, number()), 0..8).prop_map(|kv| {
            let fields: Vec<String> = kv.iter().map(|(k, v)| format!("\"{k}\":{v}")).collect();
            format!("{{{}}}", fields.join(","))
        }),
        1 => "[ -~]{0,40}",
        1 => Just("{\"grad_steps\":".to_string()),
    ]
}

proptest! {
    #![proptest_config(Config { cases: 24, failure_persistence: None, ..Config::default() })]

    /// Any log draws or says there is nothing to draw, in bounded time; never a panic.
    #[test]
    fn metrics_logs_never_panic_or_hang(lines in prop::collection::vec(line(), 0..24)) {
        let text = lines.join("\n");
        let t0 = std::time::Instant::now();
        let _ = training_curves(&text, "fuzz");
        prop_assert!(t0.elapsed().as_secs() < 20, "took {:?} on {text}", t0.elapsed());
    }
}

proptest! {
    #![proptest_config(Config { cases: 64, failure_persistence: None, ..Config::default() })]

    /// A regular file is read whole exactly when it is within the limit.
    #[test]
    fn regular_files_are_read_exactly_within_their_limit(len in 0usize..5000, limit in 0u64..6000) {
        let d = temp("read");
        let p = d.join(format!("f-{len}-{limit}"));
        let bytes: Vec<u8> = (0..len).map(|i| (i * 7 % 251) as u8).collect();
        std::fs::File::create(&p).unwrap().write_all(&bytes).unwrap();
        let r = read_regular(&p, "test file", limit);
        std::fs::remove_file(&p).unwrap();
        if len as u64 <= limit {
            prop_assert_eq!(r.unwrap(), bytes);
        } else {
            let e = r.unwrap_err().to_string();
            prop_assert!(e.contains("-byte limit for a test file"), "{}", e);
        }
    }
}
