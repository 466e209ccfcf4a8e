//! Mutation test of the HDF5 reader: a small valid file in each layout (D4RL v2 and Minari,
//! written with the helpers the other data tests use), truncated at many offsets and with
//! bytes flipped at many offsets (a fixed list), is loaded through `load_datasets` each
//! time: about 680 loads per file, 2.4 s for both files on a busy 2-core machine. Never a
//! panic: each load is an error or a consistent set (episodes of the file's dimensions, at
//! least 2 rows each). `catch_unwind` only reports which offset panicked; a panic is a bug
//! in the reader, not something this test tolerates.
//!
//! Found: one flipped byte in the dataspace of `infos/qpos` claimed 5.4 × 10^16 elements,
//! and reading it whole aborted the process ("memory allocation of 54043195528447104 bytes
//! failed"); the reader now checks a shape against the bytes the file stores first.
//!
//! The HDF5 C library prints its error stack for some damaged files; that is expected.

#[path = "data_support.rs"]
mod support;

use std::path::Path;
use std::time::Instant;

use rlsysid::data::{load_datasets, LoadOptions};
use support::{write_minari, MinariEpisode, Raw};

/// Offsets to cut or flip at: every one of the first 96 bytes (the superblock and root
/// group's header) and 200 spread over the file.
fn offsets(len: usize) -> Vec<usize> {
    let mut v: Vec<usize> = (0..96.min(len)).collect();
    v.extend((0..200).map(|i| i * len / 200));
    v.sort_unstable();
    v.dedup();
    v
}

/// Loads `bytes` as the file `path`; returns whether it loaded, panicking with `case` in
/// the message if the reader panicked or returned an inconsistent set.
fn load(path: &Path, bytes: &[u8], case: &str) -> bool {
    std::fs::write(path, bytes).unwrap();
    let opts = LoadOptions {
        min_len: 2,
        ..LoadOptions::default()
    };
    let r = std::panic::catch_unwind(|| load_datasets(&[path.to_path_buf()], &opts));
    match r {
        Err(_) => panic!("the reader panicked on {case}"),
        Ok(Err(e)) => {
            let e = e.to_string();
            assert!(!e.contains('\n') && !e.is_empty(), "{case}: not one line: {e}");
            false
        }
        Ok(Ok(set)) => {
            let dims = (set.qpos_names.len(), set.qvel_names.len(), set.action_names.len());
            assert!(!set.episodes.is_empty(), "{case}: loaded no episodes without an error");
            for e in &set.episodes {
                assert_eq!((e.nq, e.nv, e.na), dims, "{case}: episode {}", e.name);
                assert!(e.len() >= 2, "{case}: episode {} of {} rows", e.name, e.len());
            }
            true
        }
    }
}

fn mutate(name: &str, good: &Path) {
    let bytes = std::fs::read(good).unwrap();
    let dir = good.parent().unwrap();
    let path = dir.join(format!("mutated-{name}"));
    assert!(load(&path, &bytes, "the valid file"), "the valid {name} does not load");
    let t = Instant::now();
    let (mut cuts, mut flips, mut loaded) = (0, 0, 0);
    for at in offsets(bytes.len()) {
        // a truncated file is always refused
        assert!(
            !load(&path, &bytes[..at], &format!("{name} cut at {at}")),
            "{name} cut at {at} of {} loads",
            bytes.len()
        );
        cuts += 1;
        // every bit at each offset; the low bit too in the superblock and root header
        let masks: &[u8] = if at < 96 { &[0xff, 0x01] } else { &[0xff] };
        for &mask in masks {
            let mut b = bytes.clone();
            b[at] ^= mask;
            loaded += load(&path, &b, &format!("{name} byte {at} ^ {mask:#04x}")) as usize;
            flips += 1;
        }
    }
    eprintln!(
        "{name} ({} bytes): {cuts} truncations, {flips} flips ({loaded} still load) in {:.2} s",
        bytes.len(),
        t.elapsed().as_secs_f64()
    );
}

#[test]
fn damaged_d4rl_files_never_panic() {
    let dir = support::temp_dir("h5mut-d4rl");
    let good = dir.join("hopper-small-v2.hdf5");
    let mut r = Raw::hopper(24);
    r.timeouts[11] = true; // two episodes
    r.write(&good);
    mutate("hopper-small-v2.hdf5", &good);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn damaged_minari_files_never_panic() {
    let dir = support::temp_dir("h5mut-minari");
    let good = dir.join("main_data.hdf5");
    let eps = [
        MinariEpisode {
            steps: 10,
            states: 11,
            with_qpos: true,
        },
        MinariEpisode {
            steps: 6,
            states: 7,
            with_qpos: true,
        },
    ];
    write_minari(&good, &eps);
    mutate("main_data.hdf5", &good);
    let _ = std::fs::remove_dir_all(dir);
}
