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
//!   This is the estimation layer's recording band too (`Recording::validate`,
//!   `BasePerson::validate`), checked again there.
//! - Joint angles (reference glove) lie in `-90..=180` degrees.
//! - Hand sizes (wrist crease to middle fingertip) lie in `10..=30` cm.
use super::error::ApiError;
use crate::estimation::{BasePerson, JointAngles, Recording, Sensors};
use crate::store::LoadedCalibration;
use std::fmt::Display;

pub const RAW_MIN: f64 = 0.0;
pub const RAW_MAX: f64 = 4095.0;
pub const NORMALIZED_MIN: f64 = crate::estimation::numeric::SENSOR_BAND.0;
pub const NORMALIZED_MAX: f64 = crate::estimation::numeric::SENSOR_BAND.1;
pub const ANGLE_MIN: f64 = -90.0;
pub const ANGLE_MAX: f64 = 180.0;
pub const HAND_SIZE_MIN: f64 = 10.0;
pub const HAND_SIZE_MAX: f64 = 30.0;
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

pub fn check_angles(what: impl Display, a: &JointAngles) -> Result<(), ApiError> {
    for f in 0..5 {
        for j in 0..3 {
            in_range(
                || format!("{what}, finger {} joint {}", f + 1, j + 1),
                a[(f, j)],
                ANGLE_MIN,
                ANGLE_MAX,
            )?;
        }
    }
    Ok(())
}

pub fn check_hand_size(what: &str, h: f64) -> Result<(), ApiError> {
    in_range(|| what.to_string(), h, HAND_SIZE_MIN, HAND_SIZE_MAX)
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

/// Boundary checks of a fitted profile received from outside (names, hand size, fist
/// within bounds), then the estimation layer's own structural checks.
pub fn validate_profile(p: &BasePerson) -> Result<(), ApiError> {
    check_name("profile name", &p.name)?;
    check_hand_size("profile hand_size_cm", p.hand_size_cm)?;
    check_normalized("profile fist", &p.fist)?;
    if p.motions.is_empty() {
        return Err(ApiError::invalid_input("the profile has no motions"));
    }
    p.validate()?;
    Ok(())
}

/// Boundary checks of a recording before it is fitted.
pub fn validate_recording(r: &Recording) -> Result<(), ApiError> {
    check_name("recording name", &r.name)?;
    check_hand_size("recording hand_size_cm", r.hand_size_cm)?;
    if r.fist.is_empty() {
        return Err(ApiError::invalid_input("the recording has no fist frames"));
    }
    for (i, s) in r.fist.iter().enumerate() {
        check_normalized(format_args!("fist frame {i}"), s)?;
    }
    if r.motions.is_empty() {
        return Err(ApiError::invalid_input("the recording has no motions"));
    }
    for (motion, trials) in &r.motions {
        check_name("motion name", motion)?;
        for (t, trial) in trials.iter().enumerate() {
            for (i, f) in trial.0.iter().enumerate() {
                let what = format_args!("motion {motion}, trial {t}, frame {i}");
                check_normalized(what, &f.s)?;
                check_angles(what, &f.angles)?;
            }
        }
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
