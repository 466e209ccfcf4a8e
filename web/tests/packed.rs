//! The page's packed copies of the bundled files (`bundled::unpack`, what
//! `scripts/web-assets.sh` writes into `assets/`): every bundled file comes back bit for
//! bit, and a packed copy without the `training` summary loads as the same model.

use rlsysid_web::bundled::{pack, unpack, PACKED_SUFFIX, SYSTEMS};

#[test]
fn every_bundled_file_unpacks_to_itself() {
    let mut n = 0;
    for sys in SYSTEMS {
        for f in sys.all_files() {
            let bytes = f.bytes.expect("natively the bundled bytes are in the binary");
            let packed = pack(bytes).unwrap();
            assert_eq!(packed.len(), bytes.len(), "{}", f.file);
            assert_eq!(unpack(&packed).unwrap(), bytes, "{}", f.file);
            n += 1;
        }
    }
    assert!(n > 0);
}

#[test]
fn odd_lengths_and_short_files() {
    // a data section that is not a whole number of words keeps its tail as it is
    let mut file = 2u64.to_le_bytes().to_vec();
    file.extend_from_slice(b"{}");
    file.extend((0u8..11).map(|b| b * 7));
    assert_eq!(unpack(&pack(&file).unwrap()).unwrap(), file);
    assert!(unpack(&[1, 2, 3]).is_err());
    assert!(unpack(&100u64.to_le_bytes()).is_err());
}

/// The page's copies `scripts/web-assets.sh` wrote into `web/dist/assets/`, where a page
/// was built: unpacked, an episodes file is the bundled file byte for byte, and every
/// tensor of a model but its log σ heads has the bundled file's bytes (the packer's
/// Python and `unpack` agree).
#[test]
fn the_built_pages_copies_unpack_to_the_bundled_files() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("dist/assets");
    if !dir.is_dir() {
        eprintln!("no page built ({} is missing): nothing to check", dir.display());
        return;
    }
    let tensors = |b: &[u8]| -> Vec<(String, Vec<u8>)> {
        let st = safetensors::SafeTensors::deserialize(b).unwrap();
        let mut v: Vec<_> = st.tensors().into_iter().map(|(n, t)| (n, t.data().to_vec())).collect();
        v.sort();
        v
    };
    let mut n = 0;
    for sys in SYSTEMS {
        for f in sys.all_files() {
            let copy = dir.join(format!("{}{PACKED_SUFFIX}", f.file));
            let Ok(packed) = std::fs::read(&copy) else {
                continue;
            };
            // a page built before its file changed (data/ moves on without a rebuild) is
            // stale, not wrong: it is checked at its next build
            let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
            let modified = |p: &std::path::Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
            let newer = ["data/models", "data/policies", "tests/fixtures"]
                .iter()
                .filter_map(|d| modified(&root.join(d).join(f.file)))
                .any(|src| modified(&copy).is_some_and(|c| src > c));
            if newer {
                eprintln!("{}: changed since the page was built, not checked", f.file);
                continue;
            }
            let file = unpack(&packed).unwrap();
            let bytes = f.bytes.unwrap();
            if f.label == "episodes" || f.label == "real runs" {
                assert_eq!(file, bytes, "{}", f.file);
            } else {
                for ((name, a), (name_b, b)) in tensors(&file).into_iter().zip(tensors(bytes)) {
                    assert_eq!(name, name_b, "{}", f.file);
                    if !name.contains(".log_std.") {
                        assert_eq!(a, b, "{} {name}", f.file);
                    }
                }
            }
            n += 1;
        }
    }
    eprintln!("{n} packed copies checked");
}
