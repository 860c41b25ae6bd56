//! Per-session estimation state: which estimator a stream uses, the object it holds
//! (object shape), and the optional smoothing of the angles over time (METHOD.md
//! section 10, eq 10.10). Plain data, no I/O: one per WebSocket session or per REST
//! batch.
//!
//! Smoothing is the client's choice, off unless asked for: it steadies the angles of a
//! hand at rest, but on the simulated grasps (a fist closed in about a second) its lag
//! costs more than its steadiness gives (METHOD.md section 10, measured there).
//!
//! Time (METHOD.md section 10, decisions): frames may carry a client time `t` in
//! milliseconds or seconds with any origin. The unit is told from the first step
//! between two timed frames: a stream runs at 75 to 100 Hz, so a step of at least
//! [`MS_THRESHOLD`] is milliseconds and a smaller one seconds. A frame without `t`, a
//! first frame, or a time that does not move forward counts as one nominal frame period
//! ([`NOMINAL_PERIOD_S`]). A step longer than [`GAP_S`] is a gap (a pause, a lost
//! connection): the filter starts afresh on that frame. A reconnect is a new session,
//! so a new state. A REST batch is one state carried through its frames in order,
//! which are taken as one nominal period apart.
use super::estimator::{EstimatorKind, Model, ObjectLines};
use super::{EstimationError, FINGERS, JOINTS, JointAngles, ObjectDims, Sensors};
use serde::{Deserialize, Serialize};

/// Frame period assumed without a usable client time (an 87.5 Hz stream, between the
/// glove's 75 Hz and 100 Hz).
pub const NOMINAL_PERIOD_S: f64 = 1.0 / 87.5;
/// A first time step at least this large is in milliseconds.
pub const MS_THRESHOLD: f64 = 1.0;
/// A time step longer than this (seconds) restarts the smoothing.
pub const GAP_S: f64 = 0.25;

/// What a client chooses for a stream: JSON `{"estimator": "...", "object": {...},
/// "smoothing": {...}}`; the object only (and always) with `"object_shape"`, smoothing
/// optional with any estimator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorConfig {
    pub estimator: EstimatorKind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object: Option<ObjectDims>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub smoothing: Option<Smoothing>,
}

/// The One Euro filter's parameters (Casiez, Roussel and Vogel, "1€ filter: a simple
/// speed-based low-pass filter for noisy input in interactive systems", CHI 2012), for
/// joint angles in degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Smoothing {
    /// Cutoff at rest, Hz.
    pub min_cutoff_hz: f64,
    /// Cutoff increase per degree per second of speed, Hz s/deg.
    pub beta: f64,
    /// Cutoff of the speed estimate, Hz.
    pub speed_cutoff_hz: f64,
}

impl Smoothing {
    /// Checks parameters received from outside.
    pub fn validate(&self) -> Result<(), EstimationError> {
        use super::numeric::in_band;
        in_band(
            || "smoothing min_cutoff_hz".into(),
            self.min_cutoff_hz,
            (1e-3, 1e3),
        )?;
        in_band(|| "smoothing beta".into(), self.beta, (0.0, 1e3))?;
        in_band(
            || "smoothing speed_cutoff_hz".into(),
            self.speed_cutoff_hz,
            (1e-3, 1e3),
        )
    }
}

/// eq 10.10: `α(f_c) = 1 / (1 + 1 / (2π f_c Δt))`.
#[inline]
fn alpha(cutoff_hz: f64, dt: f64) -> f64 {
    let tau = 1.0 / (2.0 * std::f64::consts::PI * cutoff_hz);
    1.0 / (1.0 + tau / dt)
}

/// The One Euro filter on the 15 joint angles (eq 10.10).
#[derive(Debug, Clone, PartialEq)]
pub struct OneEuro {
    params: Smoothing,
    /// Last filtered angles and speed, once a frame has been seen.
    last: Option<(JointAngles, JointAngles)>,
}

impl OneEuro {
    pub fn new(params: Smoothing) -> OneEuro {
        OneEuro { params, last: None }
    }

    pub fn reset(&mut self) {
        self.last = None;
    }

    /// Filters `x` taken `dt` seconds after the previous frame (eq 10.10): speed
    /// `dx = (x - x̂_prev) / Δt` low-passed at the fixed speed cutoff, then `x`
    /// low-passed at `f_c = min_cutoff + β |dx̂|`, joint by joint.
    pub fn filter(&mut self, x: &JointAngles, dt: f64) -> JointAngles {
        let Some((prev, prev_speed)) = self.last else {
            self.last = Some((*x, JointAngles::zeros()));
            return *x;
        };
        let a_d = alpha(self.params.speed_cutoff_hz, dt);
        let mut out = JointAngles::zeros();
        let mut speed = JointAngles::zeros();
        for i in 0..FINGERS {
            for j in 0..JOINTS {
                let dx = (x[(i, j)] - prev[(i, j)]) / dt;
                let ds = a_d * dx + (1.0 - a_d) * prev_speed[(i, j)];
                let a = alpha(self.params.min_cutoff_hz + self.params.beta * ds.abs(), dt);
                out[(i, j)] = a * x[(i, j)] + (1.0 - a) * prev[(i, j)];
                speed[(i, j)] = ds;
            }
        }
        self.last = Some((out, speed));
        out
    }
}

/// Turns client times into frame steps (module header).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Clock {
    last: Option<f64>,
    /// Seconds per client unit, once known.
    scale: Option<f64>,
}

impl Clock {
    /// Seconds since the previous frame, and whether the stream had a gap before it.
    fn step(&mut self, t: Option<f64>) -> (f64, bool) {
        let Some(t) = t.filter(|t| t.is_finite()) else {
            return (NOMINAL_PERIOD_S, false);
        };
        let Some(last) = self.last.replace(t) else {
            return (NOMINAL_PERIOD_S, false);
        };
        let raw = t - last;
        if raw <= 0.0 {
            return (NOMINAL_PERIOD_S, false);
        }
        let scale = *self
            .scale
            .get_or_insert(if raw >= MS_THRESHOLD { 1e-3 } else { 1.0 });
        let dt = raw * scale;
        if dt > GAP_S {
            (NOMINAL_PERIOD_S, true)
        } else {
            (dt, false)
        }
    }
}

/// One stream's estimator and its memory.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorState {
    kind: EstimatorKind,
    object: Option<ObjectLines>,
    smoothing: Option<OneEuro>,
    clock: Clock,
}

impl EstimatorState {
    /// A stream of `model` with `config`: refused when the model cannot run the
    /// estimator, when `object_shape` comes without an object or another estimator with
    /// one, or when the object's dimensions are out of range.
    pub fn new(model: &Model, config: &EstimatorConfig) -> Result<EstimatorState, EstimationError> {
        model.supports(config.estimator)?;
        let object = match (config.estimator, &config.object) {
            (EstimatorKind::ObjectShape, Some(o)) => Some(model.object_lines(o)?),
            (EstimatorKind::ObjectShape, None) => {
                return Err(EstimationError::Invalid {
                    detail: "the object_shape estimator needs the object's dimensions \
                             (grip_width, non_grip_width, grip_depth, cm)"
                        .into(),
                });
            }
            (kind, Some(_)) => {
                return Err(EstimationError::Invalid {
                    detail: format!(
                        "an object is only for the object_shape estimator, not {}",
                        kind.name()
                    ),
                });
            }
            (_, None) => None,
        };
        if let Some(s) = &config.smoothing {
            s.validate()?;
        }
        let smoothing = config.smoothing.map(OneEuro::new);
        Ok(EstimatorState {
            kind: config.estimator,
            object,
            smoothing,
            clock: Clock::default(),
        })
    }

    /// The estimator a calibration is meant for ([`Model::default_estimator`]), with
    /// no object and no smoothing.
    pub fn for_model(model: &Model) -> EstimatorState {
        EstimatorState {
            kind: model.default_estimator(),
            object: None,
            smoothing: None,
            clock: Clock::default(),
        }
    }

    pub fn kind(&self) -> EstimatorKind {
        self.kind
    }

    /// The object of an `object_shape` stream.
    pub fn object(&self) -> Option<&ObjectDims> {
        self.object.as_ref().map(|o| &o.object)
    }

    /// Forgets the past (the next frame starts afresh).
    pub fn reset(&mut self) {
        if let Some(f) = &mut self.smoothing {
            f.reset();
        }
        self.clock = Clock::default();
    }

    /// One frame of normalized sensors, with its client time when the client sent one;
    /// the ratios go to `ratios` (one per motion of `model`, zero for estimators without
    /// ratios). Does not allocate.
    pub fn estimate_into(
        &mut self,
        model: &Model,
        s: &Sensors,
        t: Option<f64>,
        ratios: &mut [f64],
    ) -> Result<JointAngles, EstimationError> {
        let angles = match &self.object {
            Some(lines) => model.estimate_object_into(s, lines, ratios)?,
            None => model.estimate_into(s, self.kind, ratios)?,
        };
        let (dt, gap) = self.clock.step(t);
        Ok(match &mut self.smoothing {
            Some(f) => {
                if gap {
                    f.reset();
                }
                f.filter(&angles, dt)
            }
            None => angles,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::{Covariance, Cubic, FingerCubics, MotionProfile, N_POINTS, PointStats};
    use std::collections::BTreeMap;

    fn model() -> Model {
        let cubic = Cubic {
            coeffs: [0.0, 0.0, 1.0, 0.0],
            range: [0.0, 200.0],
        };
        let mut m = BTreeMap::new();
        m.insert(
            "standard".to_string(),
            MotionProfile {
                cubics: FingerCubics {
                    fingers: [[cubic; 2]; 5],
                },
                points: (0..N_POINTS)
                    .map(|n| PointStats {
                        mean: Sensors::repeat(4.0 * n as f64),
                        cov: Covariance::identity(),
                    })
                    .collect(),
                n_trials: 5,
            },
        );
        Model::new(&m).unwrap()
    }

    #[test]
    fn clock_tells_milliseconds_from_seconds_and_gaps() {
        let mut c = Clock::default();
        assert_eq!(c.step(Some(1000.0)), (NOMINAL_PERIOD_S, false));
        let (dt, gap) = c.step(Some(1012.0));
        assert!((dt - 0.012).abs() < 1e-12 && !gap, "{dt}");
        let (dt, _) = c.step(Some(1025.0));
        assert!((dt - 0.013).abs() < 1e-12);
        // 300 ms later: a gap.
        assert_eq!(c.step(Some(1325.0)), (NOMINAL_PERIOD_S, true));
        let mut c = Clock::default();
        c.step(Some(3.0));
        let (dt, _) = c.step(Some(3.0125));
        assert!((dt - 0.0125).abs() < 1e-12, "seconds: {dt}");
        // No time, time going backwards or standing still: one nominal period.
        assert_eq!(c.step(None), (NOMINAL_PERIOD_S, false));
        assert_eq!(c.step(Some(2.0)), (NOMINAL_PERIOD_S, false));
        assert_eq!(c.step(Some(f64::NAN)), (NOMINAL_PERIOD_S, false));
    }

    #[test]
    fn one_euro_by_hand() {
        let params = Smoothing {
            min_cutoff_hz: 1.0,
            beta: 0.0,
            speed_cutoff_hz: 1.0,
        };
        let mut f = OneEuro::new(params);
        // The first frame passes; a constant input stays constant.
        let x = JointAngles::from_element(10.0);
        assert_eq!(f.filter(&x, 0.01), x);
        assert_eq!(f.filter(&x, 0.01), x);
        // A step of 10 with β = 0: α = 1 / (1 + 1 / (2π · 1 Hz · 0.01 s)) (eq 10.10).
        let a = 1.0 / (1.0 + 1.0 / (2.0 * std::f64::consts::PI * 0.01));
        let y = f.filter(&JointAngles::from_element(20.0), 0.01);
        assert!((y[(2, 1)] - (10.0 + 10.0 * a)).abs() < 1e-12);
        // A fast move raises the cutoff: with β > 0 the output follows more closely.
        let mut fast = OneEuro::new(Smoothing {
            beta: 1.0,
            ..params
        });
        fast.filter(&x, 0.01);
        let z = fast.filter(&JointAngles::from_element(20.0), 0.01);
        assert!(z[(0, 0)] > y[(0, 0)]);
        fast.reset();
        assert_eq!(
            fast.filter(&JointAngles::from_element(3.0), 0.01)[(4, 2)],
            3.0
        );
        assert!(
            Smoothing {
                min_cutoff_hz: 0.0,
                ..params
            }
            .validate()
            .is_err()
        );
    }

    #[test]
    fn state_checks_the_config() {
        let m = model();
        let cfg = |estimator, object| EstimatorConfig {
            estimator,
            object,
            smoothing: None,
        };
        let obj = ObjectDims {
            grip_width: 6.5,
            non_grip_width: 8.0,
            grip_depth: 6.5,
        };
        EstimatorState::new(&m, &cfg(EstimatorKind::Likelihood, None)).unwrap();
        EstimatorState::new(&m, &cfg(EstimatorKind::Correlation, None)).unwrap();
        for bad in [
            cfg(EstimatorKind::Adaptive, None),
            cfg(EstimatorKind::ObjectShape, Some(obj)),
            cfg(EstimatorKind::Likelihood, Some(obj)),
        ] {
            assert!(EstimatorState::new(&m, &bad).is_err(), "{bad:?}");
        }
        let json = r#"{"estimator": "object_shape", "object": {"grip_width": 6.5, "non_grip_width": 8, "grip_depth": 6.5}}"#;
        let c: EstimatorConfig = serde_json::from_str(json).unwrap();
        assert_eq!(c.object, Some(obj));
        assert!(
            serde_json::from_str::<EstimatorConfig>(r#"{"estimator": "likelihood", "x": 1}"#)
                .is_err()
        );
        assert_eq!(
            EstimatorState::for_model(&m).kind(),
            EstimatorKind::Likelihood
        );
    }

    #[test]
    fn smoothing_follows_time_and_restarts_after_a_gap() {
        let m = model();
        let mut s = EstimatorState::new(
            &m,
            &EstimatorConfig {
                estimator: EstimatorKind::Likelihood,
                object: None,
                smoothing: Some(Smoothing {
                    min_cutoff_hz: 1.0,
                    beta: 0.0,
                    speed_cutoff_hz: 1.0,
                }),
            },
        )
        .unwrap();
        let mut r = [0.0];
        let a = s
            .estimate_into(&m, &Sensors::repeat(10.0), Some(0.0), &mut r)
            .unwrap();
        assert_eq!(a[(1, 2)], 10.0);
        // 12 ms later the frame reads 50: smoothed to well below 50.
        let b = s
            .estimate_into(&m, &Sensors::repeat(50.0), Some(12.0), &mut r)
            .unwrap();
        assert!(b[(1, 2)] > 10.0 && b[(1, 2)] < 20.0, "{}", b[(1, 2)]);
        assert_eq!(r, [1.0]);
        // After a 2 s gap the filter starts afresh: the frame passes as it is.
        let c = s
            .estimate_into(&m, &Sensors::repeat(50.0), Some(2012.0), &mut r)
            .unwrap();
        assert_eq!(c[(1, 2)], 50.0);
        // Without smoothing the state gives the model's own estimate.
        let mut plain = EstimatorState::for_model(&m);
        let d = plain
            .estimate_into(&m, &Sensors::repeat(50.0), None, &mut r)
            .unwrap();
        assert_eq!(
            d,
            m.estimate(&Sensors::repeat(50.0), EstimatorKind::Likelihood)
                .unwrap()
                .angles
        );
    }
}
