//! The Euclidean (eqs 2.7-2.13) and likelihood (eqs 2.14-2.16) estimators over a
//! prepared model whose covariances are factorized once.
use super::{JointAngles, MotionProfile, Sensors};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EstimatorKind {
    #[default]
    Likelihood,
    Euclidean,
}

/// One frame's result: angles and the ratio of each motion, in `Model::motion_names` order.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    pub angles: JointAngles,
    pub ratios: Vec<f64>,
}

/// A set of motions ready to estimate with: each covariance's Cholesky factor kept.
#[derive(Debug, Clone)]
pub struct Model {}

impl Model {
    pub fn new(motions: &BTreeMap<String, MotionProfile>) -> Result<Model, super::EstimationError> {
        unimplemented!()
    }
    pub fn motion_names(&self) -> &[String] {
        unimplemented!()
    }
    /// `s` must be normalized and finite.
    pub fn estimate(
        &self,
        s: &Sensors,
        kind: EstimatorKind,
    ) -> Result<Estimate, super::EstimationError> {
        unimplemented!()
    }
}
