//! Cubic joint-angle curves of one sensor (eqs 2.10-2.12), clamped to the fitted range.
use serde::{Deserialize, Serialize};

/// `θ = E S³ + F S² + G S + H` (eq 2.11/2.12), valid on `[range[0], range[1]]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cubic {
    /// `[E, F, G, H]`.
    pub coeffs: [f64; 4],
    /// Sensor range the cubic was fitted on; inputs are clamped to it (METHOD.md section 9).
    pub range: [f64; 2],
}

impl Cubic {
    /// Least-squares fit of `ys` on `xs`.
    pub fn fit(
        xs: &[f64],
        ys: &[f64],
    ) -> Result<(Cubic, super::profile::CubicDiagnostics), super::EstimationError> {
        unimplemented!()
    }
    /// Evaluates with the input clamped to the fitted range.
    pub fn eval(&self, s: f64) -> f64 {
        unimplemented!()
    }
}
