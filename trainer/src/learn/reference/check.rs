//! The one comparison of a hand-written result with its reference: relative to the largest
//! reference value, so a gradient is judged at the scale of its own variable (a layer
//! whose gradients are all tiny is not passed by an absolute tolerance alone).

use candle_core::backprop::GradStore;
use candle_core::Var;

/// |a_i − b_i| ≤ tol · max(floor, max_j |b_j|) for every i.
pub fn assert_close(a: &[f32], b: &[f32], tol: f32, floor: f32, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let scale = b.iter().fold(floor, |m, v| m.max(v.abs()));
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= tol * scale, "{what}[{i}]: {x} vs {y} (scale {scale})");
    }
}

/// Each of `got` equals candle's gradient of the matching variable in `store`
/// ([`assert_grads_floor`] with a floor of 1e-6).
pub fn assert_grads(got: &[Vec<f32>], store: &GradStore, vars: &[Var], tol: f32, what: &str) {
    assert_grads_floor(got, store, vars, tol, 1e-6, what)
}

/// Each of `got` equals candle's gradient of the matching variable in `store`, to
/// `tol` × max(`floor`, the largest |reference gradient| of that variable). `got` may
/// cover only the first variables (the supervised learners leave the log σ head out).
pub fn assert_grads_floor(got: &[Vec<f32>], store: &GradStore, vars: &[Var], tol: f32, floor: f32, what: &str) {
    assert!(
        got.len() <= vars.len(),
        "{what}: {} gradients for {} variables",
        got.len(),
        vars.len()
    );
    for (k, (g, v)) in got.iter().zip(vars).enumerate() {
        let want = store
            .get(v.as_tensor())
            .unwrap_or_else(|| panic!("{what}: no candle gradient for variable {k}"))
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        assert_close(g, &want, tol, floor, &format!("{what} {k}"));
    }
}
