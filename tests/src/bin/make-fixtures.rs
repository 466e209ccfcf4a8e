//! Writes `tests/fixtures/{fixture-model.safetensors, fixture-episodes.safetensors,
//! fixture-expected.json}`: the model and episodes the wasm and Node tests roll out, and
//! the native predictions they must match.

fn main() -> std::io::Result<()> {
    let dir = rlsysid_tests::fixtures_dir();
    std::fs::create_dir_all(&dir)?;
    let set = rlsysid_tests::fixture_episodes();
    let model = rlsysid_tests::fixture_model(&set);
    let expected = rlsysid_tests::expected_rollouts(&model, &set);
    std::fs::write(
        dir.join("fixture-model.safetensors"),
        model.to_bytes().expect("model bytes"),
    )?;
    std::fs::write(
        dir.join("fixture-episodes.safetensors"),
        set.to_bytes().expect("episode bytes"),
    )?;
    std::fs::write(dir.join("fixture-expected.json"), serde_json::to_string(&expected)?)?;
    println!("wrote {}", dir.display());
    Ok(())
}
