//! Writes the ensemble the browser test drops on the page (tests/browser/run.mjs): the test
//! fixture's model and a second member of its system initialised from another seed, so
//! that the two disagree and the band is wide enough to see on the bundled Hopper episodes.
//! Made at test time rather than committed so that it always matches the core's file format.
//!
//!   cargo run -p rlsysid-web --no-default-features --example test_ensemble -- OUT.safetensors

use rlsysid_core::uncertainty::ensemble::Ensemble;
use rlsysid_core::ForwardModel;

const MODEL: &[u8] = include_bytes!("../../tests/fixtures/fixture-model.safetensors");

fn main() {
    let out = std::env::args().nth(1).expect("usage: test_ensemble OUT.safetensors");
    let a = ForwardModel::from_bytes(MODEL).expect("the fixture model reads");
    let b = ForwardModel::init(a.meta.clone(), 1).expect("a second member");
    let bytes = Ensemble::new(vec![a, b])
        .and_then(|e| e.to_bytes())
        .expect("a two-member ensemble file");
    std::fs::write(&out, bytes).unwrap_or_else(|e| panic!("writing {out}: {e}"));
    println!("wrote {out}: an ensemble of 2 members (the fixture model and seed 1)");
}
