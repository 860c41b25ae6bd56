//! A simulated hand and data glove that stand in for hardware (never used to tune the
//! estimator). (Skeleton: the simulator work fills this in; the names are the contract.)
use crate::estimation::{JointAngles, Recording, Sensors};

/// The four representative motions of candidate 2 (METHOD.md section 4).
pub const CANDIDATE_2: [&str; 4] = [
    "standard",
    "lateral_contact",
    "tripod",
    "parallel_extension",
];
/// The seven of candidate 1.
pub const CANDIDATE_1: [&str; 7] = [
    "standard",
    "hook_like",
    "lateral_contact",
    "index_extension",
    "tripod",
    "tip_contact",
    "parallel_extension",
];
/// A motion that is not representative: grasping a 500 ml bottle.
pub const BOTTLE: &str = "bottle_500ml";

/// One simulated frame.
#[derive(Debug, Clone)]
pub struct SimFrame {
    /// 12-bit raw glove values.
    pub raw: Sensors,
    /// `raw` normalized with this person's own glove calibration (eq 2.6).
    pub s: Sensors,
    /// The hand's true joint angles.
    pub truth: JointAngles,
    /// What the reference glove reports (truth plus small error).
    pub reference: JointAngles,
}

/// A simulated person wearing a simulated glove.
#[derive(Debug, Clone)]
pub struct SimPerson {
    pub hand_size_cm: f64,
}

impl SimPerson {
    /// A person of that hand size; `seed` draws the individual variation and the glove.
    pub fn new(hand_size_cm: f64, seed: u64) -> SimPerson {
        SimPerson {
            hand_size_cm: hand_size_cm + seed as f64 * 0.0,
        }
    }
    /// Raw values with the MCP joints at 0, 30, 60, 90 degrees (for eq 2.6).
    pub fn normalization_samples(&self, _seed: u64) -> [Sensors; 4] {
        unimplemented!()
    }
    /// `n` frames of a clenched fist.
    pub fn fist(&self, _n: usize, _seed: u64) -> Vec<SimFrame> {
        unimplemented!()
    }
    /// One trial of a motion by name, start to completion.
    pub fn trial(&self, _motion: &str, _seed: u64) -> Vec<SimFrame> {
        unimplemented!()
    }
    /// A base person's recording (normalized sensors, reference-glove angles).
    pub fn recording(
        &self,
        _name: &str,
        _motions: &[&str],
        _trials: usize,
        _seed: u64,
    ) -> Recording {
        unimplemented!()
    }
}
