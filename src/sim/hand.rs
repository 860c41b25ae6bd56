//! The simulated hand: bone lengths scaled from the hand length, with individual variation.
use super::rng::normal;
use crate::estimation::{FINGERS, JOINTS};
use rand::rngs::StdRng;

/// Hand length (wrist crease to middle fingertip, cm) the glove was designed around:
/// the Japanese male average of METHOD.md.
pub const GLOVE_DESIGN_HAND_CM: f64 = 18.3;

/// Bone lengths as fractions of hand length, thumb first, each ordered from the joint
/// nearest the wrist outwards: thumb `[metacarpal, proximal, distal]`, fingers
/// `[proximal, middle, distal]` phalanx. Approximate population ratios after the
/// anthropometric literature on segment lengths (Buchholz et al., 1992).
const BONE_RATIOS: [[f64; 3]; FINGERS] = [
    [0.251, 0.196, 0.158],
    [0.245, 0.143, 0.097],
    [0.266, 0.170, 0.108],
    [0.244, 0.165, 0.107],
    [0.204, 0.117, 0.093],
];

/// Individual variation of a whole finger's length relative to the hand (s.d., fraction).
const FINGER_SD: f64 = 0.035;
/// Individual variation of one bone relative to its finger (s.d., fraction).
const BONE_SD: f64 = 0.03;

/// One person's hand geometry.
#[derive(Debug, Clone)]
pub struct Hand {
    pub hand_size_cm: f64,
    /// Bone lengths in cm, per finger, ordered as in `BONE_RATIOS`.
    pub bones_cm: [[f64; 3]; FINGERS],
}

impl Hand {
    pub fn new(hand_size_cm: f64, rng: &mut StdRng) -> Hand {
        let mut bones_cm = [[0.0; 3]; FINGERS];
        for (i, finger) in bones_cm.iter_mut().enumerate() {
            let finger_scale = 1.0 + FINGER_SD * normal(rng);
            for (k, bone) in finger.iter_mut().enumerate() {
                let bone_scale = 1.0 + BONE_SD * normal(rng);
                *bone = hand_size_cm * BONE_RATIOS[i][k] * finger_scale * bone_scale;
            }
        }
        Hand {
            hand_size_cm,
            bones_cm,
        }
    }

    /// The average hand of a given size (no individual variation).
    pub fn average(hand_size_cm: f64) -> Hand {
        let bones_cm =
            std::array::from_fn(|i| std::array::from_fn(|k| hand_size_cm * BONE_RATIOS[i][k]));
        Hand {
            hand_size_cm,
            bones_cm,
        }
    }

    /// Distance of each joint from the finger's most proximal joint (cm), in the crate's
    /// joint order `[j1 DIP, j2 PIP, j3 MCP]` (thumb: IP, MCP, CMC).
    pub fn joint_positions(&self, finger: usize) -> [f64; JOINTS] {
        let b = self.bones_cm[finger];
        [b[0] + b[1], b[0], 0.0]
    }
}
