//! The simulated gloves: a 5-sensor bend glove (12-bit raw values) and a many-sensor
//! reference glove that reports joint angles.
//!
//! Physics of the bend glove, per finger:
//! 1. Coverage. Each sensor is a strip of fixed length sewn into a one-size glove. It
//!    starts over the back of the hand (fingers: 2 cm before the MCP; thumb: 1 cm before
//!    the CMC, whose wide bend it only partly spans) and ends where the DIP (thumb: IP) of an
//!    average 18.3 cm hand lies. A joint under the strip bends it by the joint's angle; a
//!    joint near an end bends it partly (a logistic of its distance to the end, since a
//!    joint bends the skin over about a centimetre). A long finger therefore leaves more of
//!    its DIP outside the sensor and a short one less, so one posture reads differently on
//!    different hands.
//! 2. Fabric slack. Loose fabric takes up small bends before the strip bends: a soft
//!    dead band of `d` degrees. A hand smaller than the glove leaves more slack.
//! 3. Cross-talk. Neighbouring strips pull on each other through the fabric: a few percent
//!    of each neighbour's bend is added.
//! 4. Electronics. Resistance rises slightly faster than linearly with bend; each sensor
//!    has its own gain and offset; Gaussian noise; rounded and saturated to 0..4095.
//!
//! The reference glove reports each joint angle with a fixed per-joint bias and gain error
//! (its own calibration, about a degree) plus per-frame noise.
use super::hand::{GLOVE_DESIGN_HAND_CM, Hand};
use super::rng::normal;
use crate::estimation::{FINGERS, JOINTS, JointAngles, Sensors};
use rand::Rng;
use rand::rngs::StdRng;

/// Largest 12-bit raw value.
pub const RAW_MAX: f64 = 4095.0;

/// Where each strip starts, relative to the finger's most proximal joint (cm).
const SENSOR_START_CM: [f64; FINGERS] = [-1.0, -2.0, -2.0, -2.0, -2.0];
/// How far past the design hand's DIP (thumb: IP) each strip ends (cm).
const SENSOR_END_PAST_DISTAL_CM: [f64; FINGERS] = [0.3, 0.0, 0.0, 0.0, 0.0];
/// Length over which a joint bends the skin (logistic scale, cm), `[j1, j2, j3]`.
const JOINT_SPREAD_CM: [[f64; JOINTS]; FINGERS] = [
    [0.6, 0.7, 1.2],
    [0.7, 0.7, 0.7],
    [0.7, 0.7, 0.7],
    [0.7, 0.7, 0.7],
    [0.7, 0.7, 0.7],
];
/// Softness of the slack's knee (degrees).
const SLACK_SOFTNESS_DEG: f64 = 3.0;
/// Cross-talk between neighbours `(i, i+1)`: thumb-index, index-middle, ...
const CROSS_TALK: [f64; FINGERS - 1] = [0.02, 0.05, 0.05, 0.05];
/// Raw noise (s.d., counts).
const RAW_NOISE: f64 = 3.0;
/// Reference glove per-frame noise (s.d., degrees).
const REFERENCE_NOISE_DEG: f64 = 0.6;
/// Reference glove per-joint bias (s.d., degrees).
const REFERENCE_BIAS_DEG: f64 = 1.0;
/// Reference glove per-joint gain error (s.d., fraction).
const REFERENCE_GAIN_SD: f64 = 0.02;

fn logistic(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

fn softplus(x: f64, k: f64) -> f64 {
    // k ln(1 + e^(x/k)), written so that large x does not overflow.
    let z = x / k;
    if z > 30.0 { x } else { k * z.exp().ln_1p() }
}

/// The bend glove as worn by one hand.
#[derive(Debug, Clone)]
pub struct BendGlove {
    /// Fraction of each joint's angle that bends the strip, `[finger][j]`.
    pub coverage: [[f64; JOINTS]; FINGERS],
    /// Dead band of the fabric slack (degrees).
    pub slack_deg: f64,
    /// Counts per degree of bend.
    pub gain: [f64; FINGERS],
    /// Counts at zero bend.
    pub offset: [f64; FINGERS],
    /// Relative non-linearity of the strip at 180 degrees of bend.
    pub nonlinearity: [f64; FINGERS],
}

impl BendGlove {
    /// A glove unit (gain, offset, non-linearity drawn from `rng`) worn by `hand`.
    pub fn new(hand: &Hand, rng: &mut StdRng) -> BendGlove {
        let design = Hand::average(GLOVE_DESIGN_HAND_CM);
        let mut coverage = [[0.0; JOINTS]; FINGERS];
        for (i, cov) in coverage.iter_mut().enumerate() {
            let start = SENSOR_START_CM[i];
            let end = design.joint_positions(i)[0] + SENSOR_END_PAST_DISTAL_CM[i];
            let pos = hand.joint_positions(i);
            for j in 0..JOINTS {
                let spread = JOINT_SPREAD_CM[i][j];
                cov[j] = logistic((pos[j] - start) / spread) * logistic((end - pos[j]) / spread);
            }
        }
        // More slack in a glove too big for the hand, less in a tight one.
        let slack_deg = (4.0 + 1.5 * (GLOVE_DESIGN_HAND_CM - hand.hand_size_cm)).clamp(1.0, 10.0)
            + 0.5 * normal(rng);
        let slack_deg = slack_deg.max(0.5);
        BendGlove {
            coverage,
            slack_deg,
            gain: std::array::from_fn(|_| rng.random_range(8.0..10.5)),
            offset: std::array::from_fn(|_| rng.random_range(400.0..900.0)),
            nonlinearity: std::array::from_fn(|_| rng.random_range(0.0..0.1)),
        }
    }

    /// Noise-free strip bend (degrees) after coverage, slack and cross-talk.
    pub fn bend(&self, angles: &JointAngles) -> [f64; FINGERS] {
        let d = self.slack_deg;
        let k = SLACK_SOFTNESS_DEG;
        let under_slack: [f64; FINGERS] = std::array::from_fn(|i| {
            let b: f64 = (0..JOINTS)
                .map(|j| self.coverage[i][j] * angles[(i, j)])
                .sum();
            // Soft dead band: ~0 for b << d, ~b - d for b >> d, 0 at b = 0.
            softplus(b - d, k) - softplus(-d, k)
        });
        std::array::from_fn(|i| {
            let mut b = under_slack[i];
            if i > 0 {
                b += CROSS_TALK[i - 1] * under_slack[i - 1];
            }
            if i + 1 < FINGERS {
                b += CROSS_TALK[i] * under_slack[i + 1];
            }
            b
        })
    }

    /// One 12-bit reading of a posture.
    pub fn read(&self, angles: &JointAngles, rng: &mut StdRng) -> Sensors {
        let bend = self.bend(angles);
        Sensors::from_fn(|i, _| {
            let b = bend[i];
            let v = b * (1.0 + self.nonlinearity[i] * b / 180.0);
            let raw = self.offset[i] + self.gain[i] * v + RAW_NOISE * normal(rng);
            raw.round().clamp(0.0, RAW_MAX)
        })
    }
}

/// The reference glove's calibration error for one wearer.
#[derive(Debug, Clone)]
pub struct ReferenceGlove {
    bias: JointAngles,
    gain: JointAngles,
}

impl ReferenceGlove {
    pub fn new(rng: &mut StdRng) -> ReferenceGlove {
        ReferenceGlove {
            bias: JointAngles::from_fn(|_, _| REFERENCE_BIAS_DEG * normal(rng)),
            gain: JointAngles::from_fn(|_, _| 1.0 + REFERENCE_GAIN_SD * normal(rng)),
        }
    }

    /// What the reference glove reports for the true posture.
    pub fn read(&self, truth: &JointAngles, rng: &mut StdRng) -> JointAngles {
        JointAngles::from_fn(|i, j| {
            truth[(i, j)] * self.gain[(i, j)]
                + self.bias[(i, j)]
                + REFERENCE_NOISE_DEG * normal(rng)
        })
    }
}
