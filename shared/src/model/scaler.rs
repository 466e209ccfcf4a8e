//! Min-max scalers, one per variable, fitted on the training data (docs/method.md §2.3).

use serde::{Deserialize, Serialize};

use crate::error::{CoreError, Result};

/// The interval scaled values land in. The project's default is [−1, 1], which matches the
/// tanh-squashed policy output and keeps the input zero-centred.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ScaleRange {
    #[default]
    MinusOneOne,
    ZeroOne,
}

/// Per-variable min-max scaler: x' = lo + (x − min)/(max − min) · (hi − lo).
/// A variable that is constant in the training data (max = min) is mapped by its offset only
/// (span taken as 1), so it never divides by zero.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MinMaxScaler {
    pub min: Vec<f32>,
    pub max: Vec<f32>,
    pub range: ScaleRange,
}

impl MinMaxScaler {
    /// Fits min and max per column over `rows` (row-major, `dim` columns).
    pub fn fit(rows: &[f32], dim: usize, range: ScaleRange) -> Result<Self> {
        if dim == 0 || rows.is_empty() || !rows.len().is_multiple_of(dim) {
            return Err(CoreError::Invalid(format!(
                "cannot fit a scaler on {} values in rows of {dim}",
                rows.len()
            )));
        }
        let mut min = vec![f32::INFINITY; dim];
        let mut max = vec![f32::NEG_INFINITY; dim];
        for row in rows.chunks_exact(dim) {
            for (j, &x) in row.iter().enumerate() {
                if !x.is_finite() {
                    return Err(CoreError::NonFinite(format!("scaler input column {j}")));
                }
                min[j] = min[j].min(x);
                max[j] = max[j].max(x);
            }
        }
        Ok(MinMaxScaler { min, max, range })
    }

    /// Gives every variable whose span is zero (constant in the data) or too small for a
    /// finite gain the span 1: `max = min + 1`. A constant variable is common (a joint that
    /// never moves in a dataset), and a model file must hold min < max to be read back
    /// ([`validate`](Self::validate)); span 1 is the span [`gain`](Self::gain) already
    /// assumes for such a variable, so its scaled values do not change. Where min + 1
    /// rounds back to min (|min| ≥ 2^24) the next float above min is taken instead.
    pub fn widen_constant(&mut self) {
        let (lo, hi) = self.bounds();
        for (a, b) in self.min.iter_mut().zip(self.max.iter_mut()) {
            let span = *b - *a;
            if span > 0.0 && ((hi - lo) / span).is_finite() {
                continue;
            }
            let up = *a + 1.0;
            if up.is_finite() && up > *a {
                *b = up;
            } else if a.next_up().is_finite() {
                *b = a.next_up();
            } else {
                *b = *a;
                *a = a.next_down();
            }
        }
    }

    /// Checks what a model file's scaler must hold: as many maxima as minima, all finite,
    /// and every min below its max with a span whose gain is finite (a zero span would
    /// divide by zero, an inverted one mirrors the variable). `field` names the scaler in
    /// the message ("scalers.qpos").
    pub fn validate(&self, field: &str) -> std::result::Result<(), String> {
        if self.min.len() != self.max.len() {
            return Err(format!(
                "{field} has {} minima but {} maxima",
                self.min.len(),
                self.max.len()
            ));
        }
        let (lo, hi) = self.bounds();
        for (j, (&a, &b)) in self.min.iter().zip(&self.max).enumerate() {
            if !a.is_finite() || !b.is_finite() {
                return Err(format!("{field}.min[{j}] = {a} and max[{j}] = {b} must be finite"));
            }
            if a >= b {
                return Err(format!("{field}.min[{j}] = {a} is not below {field}.max[{j}] = {b}"));
            }
            let gain = (hi - lo) / (b - a);
            if !(gain.is_finite() && gain > 0.0) {
                return Err(format!(
                    "{field}: the span {a} .. {b} of variable {j} gives no finite gain"
                ));
            }
        }
        Ok(())
    }

    /// Number of variables.
    pub fn dim(&self) -> usize {
        self.min.len()
    }

    fn bounds(&self) -> (f32, f32) {
        match self.range {
            ScaleRange::MinusOneOne => (-1.0, 1.0),
            ScaleRange::ZeroOne => (0.0, 1.0),
        }
    }

    /// The multiplier of variable `j`: (hi − lo)/(max − min).
    pub fn gain(&self, j: usize) -> f32 {
        let (lo, hi) = self.bounds();
        let span = self.max[j] - self.min[j];
        let span = if span > 0.0 { span } else { 1.0 };
        (hi - lo) / span
    }

    /// Scales one value of variable `j`.
    #[inline]
    pub fn scale(&self, j: usize, x: f32) -> f32 {
        let (lo, _) = self.bounds();
        lo + (x - self.min[j]) * self.gain(j)
    }

    /// Inverse of [`scale`](Self::scale).
    #[inline]
    pub fn unscale(&self, j: usize, y: f32) -> f32 {
        let (lo, _) = self.bounds();
        self.min[j] + (y - lo) / self.gain(j)
    }

    /// Scales a row of all variables in place.
    pub fn scale_row(&self, row: &mut [f32]) {
        for (j, x) in row.iter_mut().enumerate() {
            *x = self.scale(j, *x);
        }
    }

    /// Widens this scaler to also cover `other`'s ranges (for combining datasets).
    pub fn union(&self, other: &MinMaxScaler) -> Result<MinMaxScaler> {
        if self.dim() != other.dim() {
            return Err(CoreError::Mismatch(format!(
                "scalers of {} and {} variables",
                self.dim(),
                other.dim()
            )));
        }
        Ok(MinMaxScaler {
            min: self.min.iter().zip(&other.min).map(|(a, b)| a.min(*b)).collect(),
            max: self.max.iter().zip(&other.max).map(|(a, b)| a.max(*b)).collect(),
            range: self.range,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wasm_bindgen_test::wasm_bindgen_test;

    #[wasm_bindgen_test(unsupported = test)]
    fn fit_scale_unscale() {
        let rows = [0.0, 10.0, 2.0, 10.0, 4.0, 10.0];
        let s = MinMaxScaler::fit(&rows, 2, ScaleRange::MinusOneOne).unwrap();
        assert_eq!(s.min, vec![0.0, 10.0]);
        assert_eq!(s.max, vec![4.0, 10.0]);
        assert_eq!(s.scale(0, 0.0), -1.0);
        assert_eq!(s.scale(0, 2.0), 0.0);
        assert_eq!(s.scale(0, 4.0), 1.0);
        // constant column: offset only
        assert_eq!(s.scale(1, 10.0), -1.0);
        assert_eq!(s.scale(1, 11.5), 2.0); // gain (1 − (−1))/1
        assert!((s.unscale(0, s.scale(0, 3.3)) - 3.3).abs() < 1e-6);
        let z = MinMaxScaler {
            range: ScaleRange::ZeroOne,
            ..s.clone()
        };
        assert_eq!(z.scale(0, 2.0), 0.5);
        assert!(MinMaxScaler::fit(&[1.0, f32::NAN], 2, ScaleRange::ZeroOne).is_err());
    }
}
