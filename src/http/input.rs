//! Bounds of what the API accepts, checked at the boundary so the estimation layer only
//! sees values a real glove and hand can produce.
//!
//! Decisions (METHOD.md section 9 leaves "non-finite or out-of-range input" open):
//! - Raw sensor values are the glove's 12-bit readings: `0..=4095`.
//! - Normalized values are MCP-equivalent degrees (eq 2.6: 0 straight, 90 for the MCP
//!   joint at a right angle). A user's frames (fist, streamed, estimated) may go past
//!   what any base person recorded (the cubics clamp to their fitted range), so they
//!   are allowed `-180..=360`: room for any glove, while raw values sent by mistake as
//!   normalized ones (they run to 4095) and plainly wrong numbers are refused.
//!   This is the estimation layer's recording band too.
//! - Recordings and profiles are held to the estimation layer's own checks
//!   (`Recording::validate`, `BasePerson::validate`: sensor and angle bands, hand size,
//!   shapes, covariances), which already say what is wrong; this layer adds only the
//!   limits on names.
use super::error::ApiError;
use crate::estimation::{BasePerson, Recording, Sensors};
use crate::store::LoadedCalibration;
use std::fmt::Display;

pub const RAW_MIN: f64 = 0.0;
pub const RAW_MAX: f64 = 4095.0;
pub const NORMALIZED_MIN: f64 = crate::estimation::numeric::SENSOR_BAND.0;
pub const NORMALIZED_MAX: f64 = crate::estimation::numeric::SENSOR_BAND.1;
/// Longest base person or user name, in characters.
pub const NAME_MAX: usize = 200;

/// `what` is only formatted when the check fails: these checks run on every streamed
/// and estimated frame.
fn in_range(what: impl FnOnce() -> String, v: f64, min: f64, max: f64) -> Result<(), ApiError> {
    if !v.is_finite() {
        return Err(ApiError::invalid_input(format!(
            "{} is not a finite number",
            what()
        )));
    }
    if v < min || v > max {
        return Err(ApiError::invalid_input(format!(
            "{} is {v}, outside the allowed range {min} to {max}",
            what()
        )));
    }
    Ok(())
}

/// Checks a sensor vector against `min..=max`, naming the sensor that is out, numbered
/// from 1 (thumb) to 5 (little finger). REST and the WebSocket share it.
pub fn check_sensors(what: impl Display, s: &Sensors, min: f64, max: f64) -> Result<(), ApiError> {
    for (i, v) in s.iter().enumerate() {
        in_range(|| format!("{what}, sensor {}", i + 1), *v, min, max)?;
    }
    Ok(())
}

pub fn check_raw(what: impl Display, s: &Sensors) -> Result<(), ApiError> {
    check_sensors(format_args!("{what} (raw)"), s, RAW_MIN, RAW_MAX)
}

pub fn check_normalized(what: impl Display, s: &Sensors) -> Result<(), ApiError> {
    check_sensors(
        format_args!("{what} (normalized)"),
        s,
        NORMALIZED_MIN,
        NORMALIZED_MAX,
    )
}

pub fn check_name(what: &str, name: &str) -> Result<(), ApiError> {
    if name.trim().is_empty() {
        return Err(ApiError::invalid_input(format!("{what} is empty")));
    }
    if name.chars().count() > NAME_MAX {
        return Err(ApiError::invalid_input(format!(
            "{what} is longer than {NAME_MAX} characters"
        )));
    }
    if name.chars().any(char::is_control) {
        return Err(ApiError::invalid_input(format!(
            "{what} contains control characters"
        )));
    }
    Ok(())
}

/// A fitted profile received from outside: its name's limits, then the estimation
/// layer's own checks (bands, shapes, covariances).
pub fn validate_profile(p: &BasePerson) -> Result<(), ApiError> {
    check_name("profile name", &p.name)?;
    p.validate()?;
    Ok(())
}

/// A recording before it is fitted: the limits on its names, then the estimation
/// layer's own checks (bands, trial and frame counts).
pub fn validate_recording(r: &Recording) -> Result<(), ApiError> {
    check_name("recording name", &r.name)?;
    for motion in r.motions.keys() {
        check_name("motion name", motion)?;
    }
    r.validate()?;
    Ok(())
}

impl LoadedCalibration {
    /// One client frame made ready to estimate: raw frames (calibrations with a
    /// normalization) are checked against the 12-bit range and normalized (eq 2.6);
    /// frames of other calibrations are taken as normalized already. Either way the
    /// result is finite and within the normalized bounds. Used by `POST .../estimate`
    /// and by streaming sessions alike, so both refuse a frame in the same words.
    pub fn prepare(&self, s: &Sensors) -> Result<Sensors, ApiError> {
        match &self.normalization {
            Some(n) => {
                check_raw("frame", s)?;
                let normalized = n.apply(s);
                check_sensors(
                    "frame after normalization",
                    &normalized,
                    NORMALIZED_MIN,
                    NORMALIZED_MAX,
                )?;
                Ok(normalized)
            }
            None => {
                check_normalized("frame", s)?;
                Ok(*s)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensors_out_of_range_name_the_finger() {
        let s = Sensors::new(1.0, 2.0, 5000.0, 3.0, 4.0);
        let e = check_raw("frame 2", &s).unwrap_err();
        assert_eq!(e.code(), "invalid_input");
        assert!(e.detail().contains("sensor 3"), "{}", e.detail());
        assert!(check_raw("f", &Sensors::repeat(4095.0)).is_ok());
        assert!(check_normalized("f", &Sensors::repeat(f64::NAN)).is_err());
        assert!(check_normalized("f", &Sensors::repeat(-181.0)).is_err());
    }

    #[test]
    fn names() {
        assert!(check_name("name", "Subject A").is_ok());
        assert!(check_name("name", "  ").is_err());
        assert!(check_name("name", "a\nb").is_err());
        assert!(check_name("name", &"x".repeat(NAME_MAX + 1)).is_err());
    }
}
