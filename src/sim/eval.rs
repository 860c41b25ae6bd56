//! The thesis's chapter 4 experiment.
