//! The one error type of the estimation layer.
use std::fmt;

/// Everything the estimation layer refuses, each with what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub enum EstimationError {
    /// A number is NaN or infinite; `what` names the field.
    NotFinite { what: String },
    /// A number lies outside its allowed range.
    OutOfRange {
        what: String,
        value: f64,
        min: f64,
        max: f64,
    },
    /// A recording has too few trials or frames to fit.
    TooFewSamples {
        what: String,
        got: usize,
        need: usize,
    },
    /// Two base persons share a hand size (METHOD.md section 9: division by zero in eq 3.5).
    EqualHandSizes {
        a: String,
        b: String,
        hand_size_cm: f64,
    },
    /// A personalized model needs at least two base persons.
    InsufficientBasePersons { got: usize, need: usize },
    /// A covariance cannot be factorized even after regularization.
    SingularCovariance { motion: String, point: usize },
    /// The motion sets of two profiles differ.
    MotionMismatch { detail: String },
    /// Anything else structurally invalid in a profile or recording.
    Invalid { detail: String },
}

impl fmt::Display for EstimationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        unimplemented!("filled in by the estimation work")
    }
}

impl std::error::Error for EstimationError {}
