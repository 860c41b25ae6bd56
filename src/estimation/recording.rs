//! Recordings of a base person: the input of fitting (METHOD.md section 6).
use super::{JointAngles, Sensors};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One time-aligned frame: normalized sensor values and reference-glove angles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Frame {
    #[serde(with = "super::wire::sensors")]
    pub s: Sensors,
    #[serde(with = "super::wire::angles")]
    pub angles: JointAngles,
}

/// One trial of a motion, from its start to its completion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Trial(pub Vec<Frame>);

/// A base person's recording: JSON `{"name", "hand_size_cm", "fist", "motions"}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Recording {
    pub name: String,
    pub hand_size_cm: f64,
    #[serde(with = "super::wire::sensors_vec")]
    pub fist: Vec<Sensors>,
    pub motions: BTreeMap<String, Vec<Trial>>,
}

impl Recording {
    /// Checks every number is finite and in range, and the shape is fit to use.
    pub fn validate(&self) -> Result<(), super::EstimationError> {
        unimplemented!()
    }
}
