//! The method of `METHOD.md` as pure functions and plain data.
//!
//! This module tree owns every formula of the thesis: sensor normalization, the
//! correlation and object-shape methods, the Euclidean and likelihood estimators,
//! fitting base persons from recordings, the hand-size model, the user model and
//! Box's M test. It does no I/O, no async and no logging, and depends on `nalgebra`
//! and `serde` only (plus `statrs` for the chi-square distribution). Everything that
//! can go wrong is an [`EstimationError`].

pub mod box_m;
pub mod correlation;
pub mod cubic;
pub mod error;
pub mod estimator;
pub mod fit;
pub mod hand_size;
pub mod normalization;
pub mod numeric;
pub mod object_shape;
pub mod profile;
pub mod recording;
pub mod user_model;
pub mod wire;

pub use box_m::{BoxMResult, CovarianceTest, MotionCovarianceTest, box_m, covariance_test};
pub use cubic::Cubic;
pub use error::EstimationError;
pub use estimator::{Estimate, EstimatorKind, Model};
pub use fit::fit_base_person;
pub use hand_size::{HandSizeModel, HandSizePoint};
pub use normalization::Normalization;
pub use profile::{
    BasePerson, FingerCubics, FitDiagnostics, MotionDiagnostics, MotionProfile, PointStats,
};
pub use recording::{Frame, Recording, Trial};
pub use user_model::{BaseWeight, UserModel, fixed_model, personalized_model};

use nalgebra::{Matrix5, Matrix5x3, Vector5};

/// Fingers, thumb first.
pub const FINGERS: usize = 5;
/// Joints per finger, counted from the fingertip: DIP, PIP, MCP (thumb: IP, MCP, CMC).
pub const JOINTS: usize = 3;
/// Sample points per representative motion on normalized time (METHOD.md section 4).
pub const N_POINTS: usize = 25;

/// One frame of five sensor values, thumb first (raw or normalized).
pub type Sensors = Vector5<f64>;
/// Joint angles in degrees: row = finger (thumb first), column = joint `[j1, j2, j3]`.
pub type JointAngles = Matrix5x3<f64>;
/// A 5x5 covariance of sensor values.
pub type Covariance = Matrix5<f64>;
