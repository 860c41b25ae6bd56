//! Box's M test of equal covariances (eqs 3.13-3.16).
use super::{BasePerson, Covariance, EstimationError};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoxMResult {
    /// `-2 ln V` (eq 3.14).
    pub m: f64,
    /// Correction `b` (eq 3.15).
    pub b: f64,
    pub chi2: f64,
    pub df: u32,
    pub p_value: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotionCovarianceTest {
    pub points: Vec<BoxMResult>,
    /// Points whose equality is rejected at `alpha`.
    pub rejected: usize,
    /// True when no point is rejected.
    pub equal: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CovarianceTest {
    pub alpha: f64,
    pub critical_value: f64,
    pub motions: BTreeMap<String, MotionCovarianceTest>,
}

pub fn box_m(
    s_a: &Covariance,
    n_a: usize,
    s_b: &Covariance,
    n_b: usize,
) -> Result<BoxMResult, EstimationError> {
    unimplemented!()
}

pub fn covariance_test(
    a: &BasePerson,
    b: &BasePerson,
    alpha: f64,
) -> Result<CovarianceTest, EstimationError> {
    unimplemented!()
}
