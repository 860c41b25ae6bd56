//! The user model (eqs 3.5-3.9, 3.17, erratum corrected) and the fixed baseline.
use super::{BasePerson, EstimationError, HandSizeModel, MotionProfile, Sensors};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A base person used by a user model, by its index in the slice given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BaseWeight {
    pub index: usize,
    pub hand_size_cm: f64,
    pub weight: f64,
}

/// A generated model: stored with a calibration, so it outlives its base persons.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UserModel {
    pub hand_size_cm: f64,
    pub base_persons: Vec<BaseWeight>,
    pub extrapolated: bool,
    pub motions: BTreeMap<String, MotionProfile>,
}

/// Hand size from the fist, the two nearest base persons, interpolation in hand size.
pub fn personalized_model(
    bases: &[BasePerson],
    hand_size: &HandSizeModel,
    fist: &[Sensors],
) -> Result<UserModel, EstimationError> {
    unimplemented!()
}

/// One base person unchanged (the thesis's system 2).
pub fn fixed_model(
    bases: &[BasePerson],
    index: usize,
    hand_size: Option<&HandSizeModel>,
    fist: &[Sensors],
) -> Result<UserModel, EstimationError> {
    unimplemented!()
}
