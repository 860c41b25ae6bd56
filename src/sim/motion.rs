//! Motions: final postures after Kamakura's grasp classification, and how one trial moves
//! from an open hand to them.
//!
//! A trial starts from a relaxed open hand and reaches its final posture along a
//! minimum-jerk profile `10u³ - 15u⁴ + 6u⁵` on a warped time `u = τ^γ`, each joint
//! delayed by its own lag (the MCP leads, the PIP and DIP follow) but all complete at
//! the trial's last frame. Each trial draws its length (40-90 frames at 75 Hz), its
//! warp, its lags and a variation of the final posture; each person has a fixed style
//! per motion. Object grasps depend on hand size: the same object is larger relative to a
//! smaller hand, which closes further round it (`size_sensitivity`).
use super::hand::GLOVE_DESIGN_HAND_CM;
use super::rng::normal;
use crate::estimation::{FINGERS, JOINTS, JointAngles};
use rand::Rng;
use rand::rngs::StdRng;

/// Frames per trial (inclusive range), at 75 Hz.
pub const TRIAL_FRAMES: (usize, usize) = (40, 90);

/// One motion's definition.
#[derive(Debug, Clone, Copy)]
pub struct MotionSpec {
    pub name: &'static str,
    /// Final posture of an 18.3 cm hand, rows thumb first, `[j1, j2, j3]` in degrees.
    pub posture: [[f64; JOINTS]; FINGERS],
    /// Relative change of the final angles per relative hand-size difference.
    pub size_sensitivity: f64,
}

/// Anatomical upper limits used to clamp postures, `[j1, j2, j3]` (thumb: IP, MCP, CMC).
const JOINT_MAX: [[f64; JOINTS]; FINGERS] = [
    [85.0, 65.0, 70.0],
    [90.0, 110.0, 95.0],
    [90.0, 110.0, 95.0],
    [90.0, 110.0, 95.0],
    [90.0, 110.0, 95.0],
];

/// The clenched fist (not a motion of any set: only for hand size, eq 3.1).
pub const FIST: MotionSpec = MotionSpec {
    name: "fist",
    posture: [
        [50.0, 50.0, 55.0],
        [70.0, 100.0, 85.0],
        [70.0, 105.0, 90.0],
        [70.0, 105.0, 90.0],
        [65.0, 100.0, 90.0],
    ],
    size_sensitivity: 0.0,
};

/// Every motion the simulator can perform.
pub const MOTIONS: [MotionSpec; 8] = [
    // Power grip of a medium cylinder (about 3 cm).
    MotionSpec {
        name: "standard",
        posture: [
            [30.0, 35.0, 45.0],
            [40.0, 65.0, 55.0],
            [45.0, 70.0, 60.0],
            [45.0, 70.0, 65.0],
            [40.0, 65.0, 70.0],
        ],
        size_sensitivity: 0.8,
    },
    // Carrying by a handle: PIP and DIP flexed, MCP nearly straight, thumb relaxed.
    MotionSpec {
        name: "hook_like",
        posture: [
            [10.0, 10.0, 15.0],
            [55.0, 85.0, 20.0],
            [55.0, 90.0, 20.0],
            [55.0, 90.0, 20.0],
            [50.0, 85.0, 20.0],
        ],
        size_sensitivity: 0.3,
    },
    // Key pinch: thumb pad against the side of the flexed index.
    MotionSpec {
        name: "lateral_contact",
        posture: [
            [20.0, 15.0, 30.0],
            [50.0, 70.0, 45.0],
            [55.0, 85.0, 65.0],
            [55.0, 85.0, 70.0],
            [50.0, 85.0, 75.0],
        ],
        size_sensitivity: 0.4,
    },
    // Knife grip: index extended along the handle, the others in a power grip.
    MotionSpec {
        name: "index_extension",
        posture: [
            [25.0, 30.0, 45.0],
            [10.0, 15.0, 35.0],
            [45.0, 75.0, 65.0],
            [45.0, 75.0, 70.0],
            [40.0, 70.0, 75.0],
        ],
        size_sensitivity: 0.6,
    },
    // Pen held by thumb, index and middle; ring and little tucked in.
    MotionSpec {
        name: "tripod",
        posture: [
            [25.0, 25.0, 50.0],
            [25.0, 45.0, 40.0],
            [30.0, 50.0, 45.0],
            [50.0, 80.0, 70.0],
            [50.0, 80.0, 75.0],
        ],
        size_sensitivity: 0.6,
    },
    // Picking up a small object between thumb tip and index tip.
    MotionSpec {
        name: "tip_contact",
        posture: [
            [30.0, 25.0, 50.0],
            [45.0, 55.0, 45.0],
            [20.0, 35.0, 30.0],
            [15.0, 30.0, 25.0],
            [15.0, 25.0, 20.0],
        ],
        size_sensitivity: 0.5,
    },
    // A plate held between the thumb and the straight fingers, flexed at the MCP.
    MotionSpec {
        name: "parallel_extension",
        posture: [
            [10.0, 15.0, 40.0],
            [5.0, 10.0, 60.0],
            [5.0, 10.0, 60.0],
            [5.0, 10.0, 60.0],
            [5.0, 10.0, 55.0],
        ],
        size_sensitivity: 0.3,
    },
    // A 500 ml bottle (about 6.5 cm across): a wide power grip.
    MotionSpec {
        name: "bottle_500ml",
        posture: [
            [20.0, 25.0, 40.0],
            [25.0, 45.0, 40.0],
            [25.0, 50.0, 45.0],
            [25.0, 50.0, 45.0],
            [25.0, 45.0, 45.0],
        ],
        size_sensitivity: 1.0,
    },
];

/// A motion by its snake_case name.
pub fn spec(name: &str) -> Option<&'static MotionSpec> {
    MOTIONS.iter().find(|m| m.name == name)
}

/// Per-joint variation of a person's style (s.d., degrees).
const STYLE_SD: f64 = 3.0;
/// Per-joint variation between trials (s.d., degrees).
const TRIAL_SD: f64 = 2.5;
/// Variation of overall closure between trials (s.d., fraction).
const CLOSURE_SD: f64 = 0.05;

fn clamp_posture(a: JointAngles) -> JointAngles {
    JointAngles::from_fn(|i, j| a[(i, j)].clamp(0.0, JOINT_MAX[i][j]))
}

/// A person's own final posture of a motion: size effect plus a style offset.
pub fn person_posture(spec: &MotionSpec, hand_size_cm: f64, rng: &mut StdRng) -> JointAngles {
    let size =
        1.0 + spec.size_sensitivity * (GLOVE_DESIGN_HAND_CM - hand_size_cm) / GLOVE_DESIGN_HAND_CM;
    clamp_posture(JointAngles::from_fn(|i, j| {
        spec.posture[i][j] * size + STYLE_SD * normal(rng)
    }))
}

/// One trial's final posture around the person's own.
pub fn trial_posture(person: &JointAngles, rng: &mut StdRng) -> JointAngles {
    let closure = 1.0 + CLOSURE_SD * normal(rng);
    clamp_posture(JointAngles::from_fn(|i, j| {
        person[(i, j)] * closure + TRIAL_SD * normal(rng)
    }))
}

/// Variation between fists (s.d., fraction of closure and degrees per joint): a clenched
/// fist presses every joint to its limit, so it repeats far better than a grasp.
const FIST_CLOSURE_SD: f64 = 0.015;
const FIST_JOINT_SD: f64 = 1.0;

/// One fist's posture around the person's own.
pub fn fist_posture(person: &JointAngles, rng: &mut StdRng) -> JointAngles {
    let closure = 1.0 + FIST_CLOSURE_SD * normal(rng);
    clamp_posture(JointAngles::from_fn(|i, j| {
        person[(i, j)] * closure + FIST_JOINT_SD * normal(rng)
    }))
}

/// A relaxed open hand.
pub fn open_posture(rng: &mut StdRng) -> JointAngles {
    clamp_posture(JointAngles::from_fn(|i, j| {
        let mean = if i == 0 && j == 2 { 10.0 } else { 4.0 };
        mean + 2.0 * normal(rng)
    }))
}

fn minimum_jerk(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
}

/// The true joint angles of one trial, frame by frame, from `start` to `end`.
pub fn trajectory(start: &JointAngles, end: &JointAngles, rng: &mut StdRng) -> Vec<JointAngles> {
    let n = rng.random_range(TRIAL_FRAMES.0..=TRIAL_FRAMES.1);
    let gamma: f64 = rng.random_range(0.8..1.25);
    let finger_lag: [f64; FINGERS] = std::array::from_fn(|_| rng.random_range(0.0..0.05));
    // Joint order j1 DIP, j2 PIP, j3 MCP: the distal joints follow the MCP.
    let lag = JointAngles::from_fn(|i, j| {
        let base = [0.08, 0.04, 0.0][j];
        let spread = [0.06, 0.06, 0.04][j];
        finger_lag[i] + base + rng.random_range(0.0..spread)
    });
    (0..n)
        .map(|k| {
            let tau = k as f64 / (n - 1) as f64;
            let u = tau.powf(gamma);
            JointAngles::from_fn(|i, j| {
                let l = lag[(i, j)];
                let p = minimum_jerk((u - l) / (1.0 - l));
                start[(i, j)] + (end[(i, j)] - start[(i, j)]) * p
            })
        })
        .collect()
}

/// Small involuntary movement around a held posture (s.d., degrees).
pub const TREMOR_SD: f64 = 1.0;

/// A held posture with tremor.
pub fn held(posture: &JointAngles, rng: &mut StdRng) -> JointAngles {
    clamp_posture(JointAngles::from_fn(|i, j| {
        posture[(i, j)] + TREMOR_SD * normal(rng)
    }))
}
