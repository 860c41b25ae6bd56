//! Fitted base-person profiles: what is stored and what models are made of.
use super::{Covariance, Sensors};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Per finger, the cubics for j2 and j3 (eqs 2.10-2.12); j1 = (2/3) j2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FingerCubics {
    /// `[finger][0]` = θ_i2 (PIP), `[finger][1]` = θ_i3 (MCP).
    pub fingers: [[super::Cubic; 2]; 5],
}

/// Mean and covariance of the sensor values at one time point (eq 2.14).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointStats {
    #[serde(with = "super::wire::sensors")]
    pub mean: Sensors,
    #[serde(with = "super::wire::covariance")]
    pub cov: Covariance,
}

/// One representative motion as fitted: cubics and N_POINTS sample points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionProfile {
    pub cubics: FingerCubics,
    /// Exactly N_POINTS, normalized time 0 to 1.
    pub points: Vec<PointStats>,
    /// Trials the covariances were taken over (Box's M needs it).
    pub n_trials: usize,
}

/// A fitted base person (the JSON the server stores and returns).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BasePerson {
    pub name: String,
    pub hand_size_cm: f64,
    /// Mean of the fist frames, normalized.
    #[serde(with = "super::wire::sensors")]
    pub fist: Sensors,
    /// `Σ_i S_i` of the mean fist (eq 3.1).
    pub fist_total: f64,
    pub motions: BTreeMap<String, MotionProfile>,
}

/// Residuals of one cubic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CubicDiagnostics {
    pub rms_deg: f64,
    pub r2: f64,
}

/// Fit diagnostics of one motion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotionDiagnostics {
    pub n_trials: usize,
    pub n_frames: usize,
    /// `[finger][0]` = j2 cubic, `[finger][1]` = j3 cubic.
    pub cubics: [[CubicDiagnostics; 2]; 5],
}

/// Fit diagnostics of a base person.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitDiagnostics {
    pub n_fist_frames: usize,
    pub motions: BTreeMap<String, MotionDiagnostics>,
}

impl BasePerson {
    /// Checks a profile received from outside (finite, shapes, covariances symmetric
    /// and positive definite, N_POINTS points per motion).
    pub fn validate(&self) -> Result<(), super::EstimationError> {
        unimplemented!()
    }
}
