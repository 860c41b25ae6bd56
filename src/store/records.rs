//! The records the store reads and writes (plain data; JSON columns hold the
//! estimation types whole).
use crate::estimation::{BasePerson, FitDiagnostics, Normalization, UserModel};
use serde::{Deserialize, Serialize};

/// A stored base person.
#[derive(Debug, Clone)]
pub struct BasePersonRow {
    pub id: String,
    pub name: String,
    pub hand_size_cm: f64,
    pub motions: Vec<String>,
    pub profile: BasePerson,
    /// Present when the profile was fitted by this server from a recording.
    pub diagnostics: Option<FitDiagnostics>,
    pub created_at: String,
    pub updated_at: String,
}

/// A base person as listed.
#[derive(Debug, Clone, Serialize)]
pub struct BasePersonSummary {
    pub id: String,
    pub name: String,
    pub hand_size_cm: f64,
    pub motions: Vec<String>,
    pub created_at: String,
}

/// How a calibration's model was made: JSON `"blend"`, `"personalized"`,
/// `"adaptive"`, `{"fixed": "<id>"}` or `"enrolled"` (stored as this JSON; rows of
/// every earlier mode read as they were written).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum CalibrationMode {
    /// Interpolated between the two base persons nearest in hand size (eqs 3.5-3.9).
    Personalized,
    /// One base person unchanged (the thesis's system 2), by id.
    Fixed(String),
    /// Every base person weighted by hand size, with the user's own fist and open hand
    /// (METHOD.md section 10).
    Adaptive,
    /// The base persons blended for the user's fist, hand size and open hand (the
    /// estimation layer's `blend_model`); the default.
    Blend,
    /// A model the user's own trials were enrolled into (the estimation layer's
    /// `enroll`): made so (a blend model enrolled at once) or a calibration of any mode
    /// enrolled since.
    Enrolled,
}

/// A base person a calibration was made from, as it was then.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UsedBasePerson {
    pub id: String,
    pub hand_size_cm: f64,
    pub weight: f64,
}

/// What the server has computed for a new calibration.
#[derive(Debug, Clone)]
pub struct NewCalibration {
    pub user: String,
    pub mode: CalibrationMode,
    pub base_persons: Vec<UsedBasePerson>,
    pub model: UserModel,
    pub normalization: Option<Normalization>,
    /// The principal creating it; `None` in the open mode.
    pub owner: Option<String>,
}

/// A stored calibration.
#[derive(Debug, Clone)]
pub struct CalibrationRow {
    pub id: String,
    pub user: String,
    pub mode: CalibrationMode,
    pub hand_size_cm: f64,
    pub extrapolated: bool,
    pub base_persons: Vec<UsedBasePerson>,
    pub model: UserModel,
    pub normalization: Option<Normalization>,
    pub created_at: String,
    /// 0 when made, bumped by every change of the model in place (an enrollment).
    pub revision: i64,
    /// The principal that created it; `None` when made in the open mode or before
    /// principals were stored.
    pub owner: Option<String>,
}

/// A new model for a stored calibration, made from the revision it was read at.
#[derive(Debug, Clone)]
pub struct CalibrationUpdate {
    pub mode: CalibrationMode,
    pub base_persons: Vec<UsedBasePerson>,
    pub model: UserModel,
    /// The revision the model was made from: the update is refused when the stored
    /// calibration has moved on since (another enrollment came first).
    pub from_revision: i64,
}

/// A calibration as listed (without its model).
#[derive(Debug, Clone, Serialize)]
pub struct CalibrationSummary {
    pub id: String,
    pub user: String,
    pub mode: CalibrationMode,
    pub hand_size_cm: f64,
    pub extrapolated: bool,
    /// True when the calibration normalizes raw frames (it has a normalization).
    pub raw_frames: bool,
    pub created_at: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub owner: Option<String>,
}

/// What erasing a user's data removed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Erased {
    pub user: String,
    /// The ids of the calibrations deleted.
    pub calibrations: Vec<String>,
    /// The number of session records deleted.
    pub sessions: u64,
}
