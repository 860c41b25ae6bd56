//! The hand-size model `h = a S_total + b` (eq 3.1).
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HandSizePoint {
    pub fist_total: f64,
    pub hand_size_cm: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HandSizeModel {
    pub a: f64,
    pub b: f64,
    pub r2: f64,
    pub points: Vec<HandSizePoint>,
}

impl HandSizeModel {
    pub fn fit(points: Vec<HandSizePoint>) -> Result<HandSizeModel, super::EstimationError> {
        unimplemented!()
    }
    pub fn predict(&self, fist_total: f64) -> f64 {
        unimplemented!()
    }
}
