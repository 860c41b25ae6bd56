//! A simulated hand and data glove that stand in for hardware: hands of any size with
//! individual variation ([`hand`]), a 5-sensor bend glove and a reference glove
//! ([`glove`]), the motions and their timing ([`motion`]), and the thesis's chapter 4
//! experiment run on simulated people or recordings ([`eval`]).
//!
//! Its only job is to be a believable stand-in for a real glove; the estimator is never
//! tuned to it. Everything is seeded and deterministic.
pub mod eval;
pub mod glove;
pub mod hand;
pub mod motion;
mod rng;

use crate::estimation::{Frame, JointAngles, Normalization, Recording, Sensors, Trial};
use glove::{BendGlove, ReferenceGlove};
use hand::Hand;
use motion::MotionSpec;
use std::collections::BTreeMap;
use std::fmt;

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

/// MCP angles of the glove calibration (eq 2.6).
pub const NORMALIZATION_ANGLES: [f64; 4] = [0.0, 30.0, 60.0, 90.0];

/// Fist frames in a base person's recording.
pub const RECORDING_FIST_FRAMES: usize = 30;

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

/// A motion name the simulator does not know.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownMotion(pub String);

impl fmt::Display for UnknownMotion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let known: Vec<&str> = motion::MOTIONS.iter().map(|m| m.name).collect();
        write!(
            f,
            "unknown motion {:?} (known: {})",
            self.0,
            known.join(", ")
        )
    }
}

impl std::error::Error for UnknownMotion {}

/// A simulated person wearing a simulated glove.
#[derive(Debug, Clone)]
pub struct SimPerson {
    pub hand_size_cm: f64,
    seed: u64,
    hand: Hand,
    glove: BendGlove,
    reference: ReferenceGlove,
    normalization: Normalization,
}

const TAG_HAND: &str = "hand";
const TAG_GLOVE: &str = "glove";
const TAG_REFERENCE: &str = "reference";
const TAG_NORMALIZATION: &str = "normalization";
const TAG_STYLE: &str = "style";
const TAG_TRIAL: &str = "trial";
const TAG_FIST: &str = "fist";
const TAG_RECORDING: &str = "recording";

impl SimPerson {
    /// A person of that hand size; `seed` draws the individual variation and the glove.
    /// The person's own glove calibration (eq 2.6) is fitted from
    /// [`SimPerson::normalization_samples`] with the same seed.
    pub fn new(hand_size_cm: f64, seed: u64) -> SimPerson {
        let hand = Hand::new(hand_size_cm, &mut rng::rng(seed, rng::tag(TAG_HAND), 0));
        let glove = BendGlove::new(&hand, &mut rng::rng(seed, rng::tag(TAG_GLOVE), 0));
        let reference = ReferenceGlove::new(&mut rng::rng(seed, rng::tag(TAG_REFERENCE), 0));
        let mut person = SimPerson {
            hand_size_cm,
            seed,
            hand,
            glove,
            reference,
            normalization: Normalization {
                coefficients: [[1.0, 0.0]; 5],
            },
        };
        let samples = person.normalization_samples(seed);
        let pairs: Vec<(f64, Sensors)> = NORMALIZATION_ANGLES.into_iter().zip(samples).collect();
        // The four angles are distinct and the simulated strips respond to every one of
        // them, so the least-squares line always exists.
        person.normalization = Normalization::fit(&pairs)
            .expect("simulated calibration samples span 0..90 degrees on every sensor");
        person
    }

    /// This person's glove calibration (eq 2.6), as fitted in [`SimPerson::new`].
    pub fn normalization(&self) -> &Normalization {
        &self.normalization
    }

    /// Bone lengths (cm) of this hand, per finger from the wrist outwards.
    pub fn bones_cm(&self) -> [[f64; 3]; 5] {
        self.hand.bones_cm
    }

    /// Fraction of each joint's angle that bends this person's sensor, `[finger][j]`.
    pub fn sensor_coverage(&self) -> [[f64; 3]; 5] {
        self.glove.coverage
    }

    /// Raw values with the MCP joints at 0, 30, 60, 90 degrees (for eq 2.6): the person
    /// holds each pose (other joints straight, within a degree or two) for 20 frames and
    /// the frames are averaged.
    pub fn normalization_samples(&self, seed: u64) -> [Sensors; 4] {
        let mut r = rng::rng(self.seed, rng::tag(TAG_NORMALIZATION), seed);
        NORMALIZATION_ANGLES.map(|angle| {
            let pose = JointAngles::from_fn(|_, j| {
                if j == 2 {
                    (angle + 2.0 * rng::normal(&mut r)).max(0.0)
                } else {
                    (1.5 * rng::normal(&mut r)).abs()
                }
            });
            let n = 20;
            let mut sum = Sensors::zeros();
            for _ in 0..n {
                // The calibration poses are taken as the method defines them, without
                // the motion limits (the thumb's CMC is posed to 90 degrees as well).
                let held = pose.map(|a| (a + motion::TREMOR_SD * rng::normal(&mut r)).max(0.0));
                sum += self.glove.read(&held, &mut r);
            }
            sum / n as f64
        })
    }

    /// The hand open and straight as in the 0-degree calibration pose, normalized:
    /// what a curl-style driver calls "open".
    pub fn open_hand(&self, seed: u64) -> Sensors {
        self.normalization
            .apply(&self.normalization_samples(seed)[0])
    }

    /// What both gloves read for a given true posture (one frame, noise drawn from `seed`).
    pub fn read_posture(&self, truth: &JointAngles, seed: u64) -> SimFrame {
        let mut r = rng::rng(self.seed, rng::tag("read"), seed);
        self.frame(*truth, &mut r)
    }

    fn frame(&self, truth: JointAngles, r: &mut rand::rngs::StdRng) -> SimFrame {
        let raw = self.glove.read(&truth, r);
        SimFrame {
            raw,
            s: self.normalization.apply(&raw),
            reference: self.reference.read(&truth, r),
            truth,
        }
    }

    fn style(&self, spec: &MotionSpec) -> JointAngles {
        let mut r = rng::rng(self.seed, rng::tag(TAG_STYLE), rng::tag(spec.name));
        motion::person_posture(spec, self.hand_size_cm, &mut r)
    }

    /// `n` frames of a clenched fist: one fist made and held, with tremor.
    pub fn fist(&self, n: usize, seed: u64) -> Vec<SimFrame> {
        let mut r = rng::rng(self.seed, rng::tag(TAG_FIST), seed);
        let posture = motion::fist_posture(&self.style(&motion::FIST), &mut r);
        (0..n)
            .map(|_| {
                let truth = motion::held(&posture, &mut r);
                self.frame(truth, &mut r)
            })
            .collect()
    }

    /// One trial of a motion by name, start to completion.
    pub fn try_trial(&self, motion: &str, seed: u64) -> Result<Vec<SimFrame>, UnknownMotion> {
        let spec = motion::spec(motion).ok_or_else(|| UnknownMotion(motion.to_string()))?;
        let mut r = rng::rng(self.seed, rng::tag(TAG_TRIAL) ^ rng::tag(motion), seed);
        let end = motion::trial_posture(&self.style(spec), &mut r);
        let start = motion::open_posture(&mut r);
        let path = motion::trajectory(&start, &end, &mut r);
        Ok(path.into_iter().map(|t| self.frame(t, &mut r)).collect())
    }

    /// One trial of a motion by name, start to completion.
    ///
    /// # Panics
    /// On a motion name the simulator does not know (see [`SimPerson::try_trial`]).
    pub fn trial(&self, motion: &str, seed: u64) -> Vec<SimFrame> {
        self.try_trial(motion, seed)
            .unwrap_or_else(|e| panic!("{e}"))
    }

    /// A base person's recording (normalized sensors, reference-glove angles).
    pub fn try_recording(
        &self,
        name: &str,
        motions: &[&str],
        trials: usize,
        seed: u64,
    ) -> Result<Recording, UnknownMotion> {
        let fist_seed = rng::tag(TAG_RECORDING) ^ seed;
        let fist = self
            .fist(RECORDING_FIST_FRAMES, fist_seed)
            .into_iter()
            .map(|f| f.s)
            .collect();
        let mut out = BTreeMap::new();
        for &m in motions {
            let mut list = Vec::with_capacity(trials);
            for k in 0..trials {
                let trial_seed = seed.wrapping_mul(1_000_003).wrapping_add(k as u64);
                let frames = self.try_trial(m, trial_seed)?;
                list.push(Trial(
                    frames
                        .into_iter()
                        .map(|f| Frame {
                            s: f.s,
                            angles: f.reference,
                        })
                        .collect(),
                ));
            }
            out.insert(m.to_string(), list);
        }
        Ok(Recording {
            name: name.to_string(),
            hand_size_cm: self.hand_size_cm,
            fist,
            motions: out,
        })
    }

    /// A base person's recording (normalized sensors, reference-glove angles).
    ///
    /// # Panics
    /// On a motion name the simulator does not know (see [`SimPerson::try_recording`]).
    pub fn recording(&self, name: &str, motions: &[&str], trials: usize, seed: u64) -> Recording {
        self.try_recording(name, motions, trials, seed)
            .unwrap_or_else(|e| panic!("{e}"))
    }
}
