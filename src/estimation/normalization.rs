//! Glove normalization `S_i = N1_i s_i + N2_i` (eq 2.6) to MCP-equivalent degrees.
use super::Sensors;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Normalization {
    /// `[N1_i, N2_i]` per finger, thumb first.
    pub coefficients: [[f64; 2]; 5],
}

impl Normalization {
    /// Fits from raw values recorded with the MCP joint at the given angles (0, 30, 60, 90).
    pub fn fit(samples: &[(f64, Sensors)]) -> Result<Normalization, super::EstimationError> {
        unimplemented!()
    }
    pub fn apply(&self, raw: &Sensors) -> Sensors {
        unimplemented!()
    }
}
