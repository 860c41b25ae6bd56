//! Enrollment (METHOD.md section 13): the user performs the model's representative
//! motions with the data glove alone, and the model's sample means, covariances and
//! sensor-to-angle maps are adapted to those sensor-only trials. No reference angles
//! are needed: the angles still come from the base persons' cubics.
//!
//! Equations (numbers of METHOD.md section 13):
//! - (13.1) each trial, start to completion, resampled at [`N_POINTS`] points on
//!   normalized time as a base person's are (section 6);
//! - (13.2) the sample means replaced by the trials' mean, point by point, in the
//!   user's sensor space (`μ^u_pn = (1/K) Σ_k R_kpn`);
//! - (13.3) with [`REFIT_MAP`] (off: measured, it loses), each motion's map `M_p` refitted per finger by least
//!   squares of the model's own means on the user's, `μ_pni ≈ a_pi μ^u_pni + b_pi`:
//!   at the same point of the same motion the two make the same posture, so the
//!   model's sensor value there is what the user's reading means to the cubics;
//! - (13.4) from [`MIN_COVARIANCE_TRIALS`] trials, the covariances shrunk towards the
//!   prior's: `Σ_pn = (ν D⁻¹ Σ⁰_pn D⁻¹ + (K - 1) C_pn) / (ν + K - 1)`, `C_pn` the
//!   trials' unbiased covariance, `ν` = [`PRIOR_TRIALS`], `D = diag(a_p)` taking the
//!   prior from the model's sensor space into the user's;
//! - (13.5) with [`FINGER_GAIN`], one gain per finger refitted over every enrolled
//!   point (`finger_gains`);
//! - (13.6) with [`SHRINK_MEANS`], the trials' means shrunk toward the prior's by what
//!   they differ from it beyond their own spread (`shrink`).
//!
//! Decisions: the trials are kept (resampled) with what the model was before them, so
//! a later enrollment adds to the earlier ones and every adaptation is recomputed from
//! the prior and all trials; a trial must have [`MIN_ENROLL_FRAMES`] frames and travel
//! from its first frame at least [`MIN_TRAVEL_FRACTION`] of the prior's own travel over
//! the motion (a hand that never closes is refused, not learned); a motion keeps at
//! most [`MAX_TRIALS_PER_MOTION`] trials; a refitted map is kept only where the user's
//! means span [`MIN_MAP_SPAN_DEG`] and its gain lies in the bounds of eq 10.5, else
//! the prior's map stays. Motions without trials keep their prior.
use super::adaptive::GAIN_BOUNDS;
use super::blend::{BLEND_POWER, BlendMotion, BlendParams, Rescale, pull_back};
use super::correlation::Linear;
use super::numeric::{LIVE_SENSOR_LIMIT, fit_line, in_band};
use super::{Covariance, EstimationError, FINGERS, N_POINTS, PointStats, Sensors, UserModel};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Fewest frames of one enrollment trial.
pub const MIN_ENROLL_FRAMES: usize = 10;
/// Most trials a motion keeps.
pub const MAX_TRIALS_PER_MOTION: usize = 32;
/// Least travel of a trial, as a fraction of the prior's travel over the motion.
pub const MIN_TRAVEL_FRACTION: f64 = 0.25;
/// Trials the prior covariance counts as (`ν` of eq 13.4).
pub const PRIOR_TRIALS: f64 = 5.0;
/// Fewest trials of a motion before its covariances are adapted (eq 13.4).
pub const MIN_COVARIANCE_TRIALS: usize = 3;
/// Least span of the user's means over a motion for its map to be refitted, degrees.
pub const MIN_MAP_SPAN_DEG: f64 = 10.0;
/// Whether enrollment refits each motion's map (eq 13.3): chosen by the comparison
/// over the simulator family (docs/accuracy.md), where it lost to the means alone.
pub const REFIT_MAP: bool = false;
/// Whether enrollment refits one gain per finger over every enrolled point (eq 13.5):
/// chosen by the comparison over the simulator family (docs/accuracy.md).
pub const FINGER_GAIN: bool = false;
/// Whether the trials' means are shrunk toward the prior's (eq 13.6): chosen by the
/// comparison over the simulator family (docs/accuracy.md).
pub const SHRINK_MEANS: bool = false;

/// One sensor-only trial of a motion, normalized, start to completion.
#[derive(Debug, Clone, PartialEq)]
pub struct EnrollmentTrial {
    pub motion: String,
    pub frames: Vec<Sensors>,
}

/// Trials per motion a model now holds.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct EnrollmentSummary {
    pub trials: BTreeMap<String, usize>,
}

/// One trial resampled (eq 13.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct ResampledTrial(#[serde(with = "super::wire::sensors_vec")] pub Vec<Sensors>);

/// What an enrolled model keeps: its trials and what it was before them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Enrollment {
    pub trials: BTreeMap<String, Vec<ResampledTrial>>,
    /// The model's sample points before enrollment, per motion.
    pub prior_points: BTreeMap<String, Vec<PointStats>>,
    /// The blend motions before enrollment.
    pub prior_blend: BTreeMap<String, BlendMotion>,
}

impl Enrollment {
    /// Checks an enrollment received from outside against its model.
    pub fn validate(&self, model: &UserModel) -> Result<(), EstimationError> {
        let invalid = |detail: String| Err(EstimationError::Invalid { detail });
        for (name, trials) in &self.trials {
            if !model.motions.contains_key(name) {
                return invalid(format!(
                    "enrollment holds trials of unknown motion {name:?}"
                ));
            }
            if trials.is_empty() || trials.len() > MAX_TRIALS_PER_MOTION {
                return invalid(format!(
                    "enrollment holds {} trials of {name:?}; 1 to {MAX_TRIALS_PER_MOTION}",
                    trials.len()
                ));
            }
            if trials.iter().any(|t| t.0.len() != N_POINTS) {
                return invalid(format!(
                    "an enrollment trial of {name:?} does not hold {N_POINTS} points"
                ));
            }
        }
        let same_keys = |keys: Vec<&String>| {
            keys.len() == model.motions.len() && keys.iter().all(|k| model.motions.contains_key(*k))
        };
        if !same_keys(self.prior_points.keys().collect())
            || !same_keys(self.prior_blend.keys().collect())
        {
            return invalid("the enrollment's prior must name exactly the model's motions".into());
        }
        if self.prior_points.values().any(|p| p.len() != N_POINTS) {
            return invalid(format!("every prior motion needs {N_POINTS} points"));
        }
        BlendParams {
            rescale: Rescale::None,
            power: BLEND_POWER,
            motions: self.prior_blend.clone(),
        }
        .validate(model.motions.keys())
    }
}

/// How enrollment adapts (the comparison switches what METHOD.md section 13 leaves to
/// measurement).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EnrollOptions {
    /// Eq 13.3, each enrolled motion's map of its own.
    pub refit_map: bool,
    /// Eq 13.5, one gain per finger from every enrolled point.
    pub finger_gain: bool,
    /// Eq 13.6, the trials' means shrunk toward the prior's.
    pub shrink_means: bool,
}

impl Default for EnrollOptions {
    fn default() -> EnrollOptions {
        EnrollOptions {
            refit_map: REFIT_MAP,
            finger_gain: FINGER_GAIN,
            shrink_means: SHRINK_MEANS,
        }
    }
}

/// Adds `trials` to what `model` holds and adapts it (eqs 13.1-13.4).
pub fn enroll(
    model: &UserModel,
    trials: &[EnrollmentTrial],
) -> Result<(UserModel, EnrollmentSummary), EstimationError> {
    enroll_with(model, trials, EnrollOptions::default())
}

/// [`enroll`] with the options given.
pub fn enroll_with(
    model: &UserModel,
    trials: &[EnrollmentTrial],
    options: EnrollOptions,
) -> Result<(UserModel, EnrollmentSummary), EstimationError> {
    let mut enrollment = match &model.enrollment {
        Some(e) => e.clone(),
        None => Enrollment {
            trials: BTreeMap::new(),
            prior_points: model
                .motions
                .iter()
                .map(|(n, m)| (n.clone(), m.points.clone()))
                .collect(),
            prior_blend: prior_blend(model),
        },
    };
    for (k, trial) in trials.iter().enumerate() {
        let refuse = |reason: String| EstimationError::Enrollment {
            trial: k,
            motion: trial.motion.clone(),
            reason,
        };
        let Some(prior) = enrollment.prior_blend.get(&trial.motion) else {
            let known: Vec<&str> = model.motions.keys().map(String::as_str).collect();
            return Err(refuse(format!(
                "the model has no motion {:?} (its motions: {})",
                trial.motion,
                known.join(", ")
            )));
        };
        if trial.frames.len() < MIN_ENROLL_FRAMES {
            return Err(refuse(format!(
                "{} frames; a trial needs at least {MIN_ENROLL_FRAMES}, from the open hand to \
                 the motion's completion",
                trial.frames.len()
            )));
        }
        for (f, s) in trial.frames.iter().enumerate() {
            for i in 0..FINGERS {
                in_band(
                    || format!("frame {f} sensor {}", i + 1),
                    s[i],
                    (-LIVE_SENSOR_LIMIT, LIVE_SENSOR_LIMIT),
                )
                .map_err(|e| refuse(e.to_string()))?;
            }
        }
        let need = MIN_TRAVEL_FRACTION * (prior.means[N_POINTS - 1] - prior.means[0]).norm();
        let travel = trial
            .frames
            .iter()
            .map(|s| (s - trial.frames[0]).norm())
            .fold(0.0, f64::max);
        if travel < need {
            return Err(refuse(format!(
                "the hand never closes: the sensors move at most {travel:.1} degrees from \
                 the first frame, and this motion moves them {:.1}; perform the whole motion",
                need / MIN_TRAVEL_FRACTION
            )));
        }
        let list = enrollment.trials.entry(trial.motion.clone()).or_default();
        if list.len() >= MAX_TRIALS_PER_MOTION {
            return Err(refuse(format!(
                "the motion already holds {MAX_TRIALS_PER_MOTION} trials, the most kept"
            )));
        }
        list.push(ResampledTrial(resample_frames(&trial.frames).to_vec()));
    }
    let mut out = model.clone();
    let mut blend = model.blend.clone().unwrap_or_else(|| BlendParams {
        rescale: Rescale::None,
        power: BLEND_POWER,
        motions: BTreeMap::new(),
    });
    blend.motions = enrollment.prior_blend.clone();
    if options.finger_gain {
        finger_gains(&enrollment, &mut blend.motions);
    }
    for (name, m) in out.motions.iter_mut() {
        m.points = enrollment.prior_points[name].clone();
        let Some(list) = enrollment.trials.get(name) else {
            continue;
        };
        let prior = &blend.motions[name];
        let adapted = adapt_motion(prior, &m.points, list, options)?;
        m.points = adapted.1;
        blend.motions.insert(name.clone(), adapted.0);
    }
    let summary = EnrollmentSummary {
        trials: enrollment
            .trials
            .iter()
            .map(|(n, t)| (n.clone(), t.len()))
            .collect(),
    };
    out.blend = Some(blend);
    out.enrollment = Some(enrollment);
    out.validate()?;
    Ok((out, summary))
}

/// The blend motions a model reads before enrollment: its own, or for a model made
/// without them, the model's means as they are (no rescale).
fn prior_blend(model: &UserModel) -> BTreeMap<String, BlendMotion> {
    if let Some(b) = &model.blend {
        return b.motions.clone();
    }
    let map = [Linear::IDENTITY; FINGERS];
    model
        .motions
        .iter()
        .map(|(n, m)| {
            let means = m.points.iter().map(|p| pull_back(&map, &p.mean)).collect();
            (n.clone(), BlendMotion { map, means })
        })
        .collect()
}

/// Eq 13.5: one gain per finger, by least squares of the model's means on the
/// user's trials' means over every point of every enrolled motion,
/// `a_i = Σ u_pni (μ_pni - b_pi) / Σ u²_pni`, each motion's intercept `b_pi` kept. Every
/// motion then reads through it, and a motion without trials has its means pulled back
/// through it (eq 12.3). A finger keeps its prior gains where the user's means span
/// less than [`MIN_MAP_SPAN_DEG`] or the gain leaves the bounds of eq 10.5.
///
/// Decision: a glove's gain belongs to the finger's strip, not to a motion, so it is
/// fitted once from all of them (eq 13.3 fits every motion's apart, from 25 points
/// each, and loses), and like the fist ratio (eq 12.2) it is a gain alone.
fn finger_gains(enrollment: &Enrollment, motions: &mut BTreeMap<String, BlendMotion>) {
    for i in 0..FINGERS {
        let (mut uy, mut uu) = (0.0, 0.0);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (name, trials) in &enrollment.trials {
            let (Some(prior), Some(points)) =
                (motions.get(name), enrollment.prior_points.get(name))
            else {
                continue;
            };
            let k = trials.len() as f64;
            for (n, p) in points.iter().enumerate() {
                let u = trials.iter().map(|t| t.0[n][i]).sum::<f64>() / k;
                uy += u * (p.mean[i] - prior.map[i].intercept);
                uu += u * u;
                lo = lo.min(u);
                hi = hi.max(u);
            }
        }
        if uu <= 0.0 || hi - lo < MIN_MAP_SPAN_DEG {
            continue;
        }
        let gain = uy / uu;
        if !(GAIN_BOUNDS.0..=GAIN_BOUNDS.1).contains(&gain) {
            continue;
        }
        for (name, m) in motions.iter_mut() {
            m.map[i].slope = gain;
            if let Some(points) = enrollment.prior_points.get(name) {
                for (mean, p) in m.means.iter_mut().zip(points) {
                    mean[i] = (p.mean[i] - m.map[i].intercept) / gain;
                }
            }
        }
    }
}

/// eqs 13.2-13.4 and 13.6 for one motion: its blend motion and sample points. `prior`
/// holds the map in effect.
fn adapt_motion(
    prior: &BlendMotion,
    prior_points: &[PointStats],
    trials: &[ResampledTrial],
    options: EnrollOptions,
) -> Result<(BlendMotion, Vec<PointStats>), EstimationError> {
    let k = trials.len() as f64;
    // eq 13.2.
    let mut means: Vec<Sensors> = (0..N_POINTS)
        .map(|n| trials.iter().map(|t| t.0[n]).sum::<Sensors>() / k)
        .collect();
    // eq 13.3.
    let mut map = prior.map;
    if options.refit_map {
        for (i, l) in map.iter_mut().enumerate() {
            let xs = means.iter().map(|s| s[i]);
            let span =
                xs.clone().fold(f64::NEG_INFINITY, f64::max) - xs.fold(f64::INFINITY, f64::min);
            if span < MIN_MAP_SPAN_DEG {
                continue;
            }
            let pairs = means
                .iter()
                .zip(prior_points)
                .map(move |(u, p)| (u[i], p.mean[i]));
            if let Ok(line) = fit_line("enrollment map", pairs)
                && (GAIN_BOUNDS.0..=GAIN_BOUNDS.1).contains(&line.slope)
                && (super::numeric::SENSOR_BAND.0..=super::numeric::SENSOR_BAND.1)
                    .contains(&line.intercept)
            {
                *l = Linear {
                    slope: line.slope,
                    intercept: line.intercept,
                };
            }
        }
    }
    // eq 13.4.
    let d_inv = Covariance::from_diagonal(&Sensors::from_fn(|i, _| 1.0 / map[i].slope));
    let covs: Vec<Covariance> = (0..N_POINTS)
        .map(|n| {
            let prior_cov = d_inv * prior_points[n].cov * d_inv;
            if trials.len() >= MIN_COVARIANCE_TRIALS {
                let mut c = Covariance::zeros();
                for t in trials {
                    let v = t.0[n] - means[n];
                    c += v * v.transpose();
                }
                let c = c / (k - 1.0);
                (prior_cov * PRIOR_TRIALS + c * (k - 1.0)) / (PRIOR_TRIALS + k - 1.0)
            } else {
                prior_cov
            }
        })
        .collect();
    // eq 13.6.
    if options.shrink_means {
        // The prior's means through the map in effect (eq 12.3), refitted or not.
        let prior_means: Vec<Sensors> = prior_points
            .iter()
            .map(|p| pull_back(&map, &p.mean))
            .collect();
        shrink(&mut means, &prior_means, &covs, k);
    }
    let points = means
        .iter()
        .zip(covs)
        .map(|(mean, cov)| PointStats { mean: *mean, cov })
        .collect();
    Ok((BlendMotion { map, means }, points))
}

/// Eq 13.6, per finger over the motion's points: the trials' mean `R̄` shrunk toward
/// the prior's `μ⁰` by `w_i = max(0, 1 - s²_i / d²_i)`. `s²_i = (1/NK) Σ_n Σ_pn,ii` is
/// the variance of a mean of `K` trials about the user's own mean (the within-person
/// spread of eq 13.4's covariances) and `d²_i = (1/N) Σ_n (R̄_ni - μ⁰_ni)²` what the
/// trials differ from the prior by, so `d² - s²` estimates how far the user's own means
/// lie from the prior's (positive-part James-Stein).
///
/// Decision: the base persons' within-person spread stands in for the user's until
/// three trials let eq 13.4 adapt it; nothing in it is fitted to a score.
fn shrink(means: &mut [Sensors], prior: &[Sensors], covs: &[Covariance], k: f64) {
    let n = means.len() as f64;
    for i in 0..FINGERS {
        let s2 = covs.iter().map(|c| c[(i, i)]).sum::<f64>() / (n * k);
        let d2 = means
            .iter()
            .zip(prior)
            .map(|(r, m)| (r[i] - m[i]).powi(2))
            .sum::<f64>()
            / n;
        let w = if d2 > 0.0 {
            (1.0 - s2 / d2).max(0.0)
        } else {
            0.0
        };
        for (r, m) in means.iter_mut().zip(prior) {
            r[i] = m[i] + w * (r[i] - m[i]);
        }
    }
}

/// eq 13.1: a trial's frames at [`N_POINTS`] evenly spaced normalized times, linearly
/// interpolated (as [`super::fit::resample`] does for a base person's trial).
pub fn resample_frames(frames: &[Sensors]) -> [Sensors; N_POINTS] {
    let last = frames.len().saturating_sub(1);
    std::array::from_fn(|k| {
        if last == 0 {
            return frames.first().copied().unwrap_or_else(Sensors::zeros);
        }
        let pos = k as f64 / (N_POINTS - 1) as f64 * last as f64;
        let i0 = (pos.floor() as usize).min(last - 1);
        let w = pos - i0 as f64;
        frames[i0] * (1.0 - w) + frames[i0 + 1] * w
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::blend::{BlendInput, blend_model};
    use crate::estimation::{BasePerson, EstimatorKind, Model, fit_base_person};
    use crate::sim::{BUNDLED_SEED, CANDIDATE_2, Physics, SimPerson, synthetic_base_persons};

    fn setting() -> (Vec<BasePerson>, SimPerson, UserModel) {
        let bases: Vec<BasePerson> =
            synthetic_base_persons(&[16.5, 18.5, 20.5], 4, BUNDLED_SEED, Physics::V2)
                .into_iter()
                .map(|(_, r)| fit_base_person(&r).unwrap().0)
                .collect();
        let user = SimPerson::with_physics(17.6, 901, Physics::V2);
        let fist: Vec<Sensors> = user.fist(5, 1).into_iter().map(|f| f.s).collect();
        let model = blend_model(&BlendInput {
            bases: &bases,
            fist: &fist,
            samples: None,
            hand_size_cm: 17.6,
            rescale: Rescale::FistRatio,
            base: crate::estimation::blend::BlendBase::Mixed,
        })
        .unwrap();
        (bases, user, model)
    }

    fn trial(user: &SimPerson, motion: &str, seed: u64) -> EnrollmentTrial {
        EnrollmentTrial {
            motion: motion.into(),
            frames: user.trial(motion, seed).into_iter().map(|f| f.s).collect(),
        }
    }

    #[test]
    fn one_trial_replaces_the_means_and_keeps_the_prior() {
        let (_, user, model) = setting();
        let t = trial(&user, "tripod", 5);
        let (enrolled, summary) = enroll(&model, std::slice::from_ref(&t)).unwrap();
        assert_eq!(summary.trials, BTreeMap::from([("tripod".to_string(), 1)]));
        let r = resample_frames(&t.frames);
        assert_eq!(
            enrolled.blend.as_ref().unwrap().motions["tripod"].means,
            r.to_vec()
        );
        assert_eq!(enrolled.motions["tripod"].points[7].mean, r[7]);
        // Too few trials for eq 13.4: the prior covariance, in the user's space.
        let map = enrolled.blend.as_ref().unwrap().motions["tripod"].map;
        let d = Covariance::from_diagonal(&Sensors::from_fn(|i, _| 1.0 / map[i].slope));
        let want = d * model.motions["tripod"].points[7].cov * d;
        assert!((enrolled.motions["tripod"].points[7].cov - want).norm() < 1e-9);
        // Other motions are untouched.
        assert_eq!(enrolled.motions["standard"], model.motions["standard"]);
        assert_eq!(
            enrolled.blend.as_ref().unwrap().motions["standard"],
            model.blend.as_ref().unwrap().motions["standard"]
        );
        let prepared = Model::from_user_model(&enrolled).unwrap();
        assert_eq!(prepared.default_estimator(), EstimatorKind::Blend);
        // Round trip through JSON keeps every bit.
        let json = serde_json::to_string(&enrolled).unwrap();
        let back: UserModel = serde_json::from_str(&json).unwrap();
        assert_eq!(back, enrolled);
        back.validate().unwrap();
    }

    #[test]
    fn a_later_enrollment_adds_to_the_earlier_one() {
        let (_, user, model) = setting();
        let (once, _) = enroll(&model, &[trial(&user, "standard", 1)]).unwrap();
        let (twice, summary) = enroll(
            &once,
            &[trial(&user, "standard", 2), trial(&user, "standard", 3)],
        )
        .unwrap();
        assert_eq!(summary.trials["standard"], 3);
        let all = [1, 2, 3].map(|s| trial(&user, "standard", s));
        let (direct, _) = enroll(&model, &all).unwrap();
        assert_eq!(
            twice, direct,
            "the same trials give the same model, however sent"
        );
        // Three trials adapt the covariances (eq 13.4).
        assert_ne!(
            twice.motions["standard"].points[10].cov,
            once.motions["standard"].points[10].cov
        );
        for m in CANDIDATE_2 {
            assert!(twice.motions.contains_key(m));
        }
    }

    /// A trial that is exactly the given points (25 frames resample to themselves).
    fn exact(motion: &str, points: impl Iterator<Item = Sensors>) -> EnrollmentTrial {
        EnrollmentTrial {
            motion: motion.into(),
            frames: points.collect(),
        }
    }

    #[test]
    fn finger_gains_are_refitted_from_every_enrolled_point() {
        let (_, _, model) = setting();
        let gains = Sensors::new(0.8, 1.1, 1.3, 0.9, 1.6);
        // A glove that reads the model's postures with these gains (eq 13.5's model).
        let trials: Vec<EnrollmentTrial> = ["standard", "tripod"]
            .iter()
            .map(|m| {
                exact(
                    m,
                    model.motions[*m]
                        .points
                        .iter()
                        .map(|p| p.mean.component_div(&gains)),
                )
            })
            .collect();
        let options = EnrollOptions {
            finger_gain: true,
            ..EnrollOptions::default()
        };
        let (enrolled, _) = enroll_with(&model, &trials, options).unwrap();
        let blend = enrolled.blend.as_ref().unwrap();
        for (name, m) in &blend.motions {
            for i in 0..FINGERS {
                assert!((m.map[i].slope - gains[i]).abs() < 1e-9, "{name} {i}");
            }
            // A motion without trials reads its prior's means through the new gains.
            let want = model.motions[name].points[9].mean.component_div(&gains);
            assert!((m.means[9] - want).norm() < 1e-9, "{name}");
        }
        // Without eq 13.5 the fist ratio's gains stay.
        let (plain, _) = enroll(&model, &trials).unwrap();
        assert_eq!(
            plain.blend.as_ref().unwrap().motions["parallel_extension"],
            model.blend.as_ref().unwrap().motions["parallel_extension"]
        );
    }

    #[test]
    fn means_are_shrunk_by_what_the_trials_tell_apart_from_their_spread() {
        let (_, _, model) = setting();
        let prior = model.blend.as_ref().unwrap().motions["standard"].clone();
        let options = EnrollOptions {
            shrink_means: true,
            ..EnrollOptions::default()
        };
        let enrolled_means = |offset: f64| {
            let t = exact("standard", prior.means.iter().map(|m| m.add_scalar(offset)));
            let (e, _) = enroll_with(&model, &[t], options).unwrap();
            e.blend.unwrap().motions["standard"].means.clone()
        };
        // Well inside the within-person spread: nothing told apart, the prior stays.
        let small = enrolled_means(1e-3);
        for (got, want) in small.iter().zip(&prior.means) {
            assert!((got - want).norm() < 1e-12);
        }
        // Far outside it: nearly the trial, never past it.
        let far = enrolled_means(40.0);
        for (got, want) in far.iter().zip(&prior.means) {
            let moved = got - want;
            for i in 0..FINGERS {
                assert!(moved[i] > 0.9 * 40.0 && moved[i] < 40.0, "{moved}");
            }
        }
    }

    #[test]
    fn bad_trials_are_named() {
        let (_, user, model) = setting();
        let good = trial(&user, "standard", 1);
        let unknown = EnrollmentTrial {
            motion: "juggling".into(),
            ..good.clone()
        };
        let short = EnrollmentTrial {
            frames: good.frames[..4].to_vec(),
            ..good.clone()
        };
        let still = EnrollmentTrial {
            frames: vec![good.frames[0]; 40],
            ..good.clone()
        };
        let mut nan = good.clone();
        nan.frames[3][2] = f64::NAN;
        for (bad, words) in [
            (unknown, "no motion \"juggling\""),
            (short, "4 frames"),
            (still, "never closes"),
            (nan, "frame 3 sensor 3"),
        ] {
            let e = enroll(&model, &[good.clone(), bad]).unwrap_err();
            let EstimationError::Enrollment { trial, .. } = &e else {
                panic!("{e:?}")
            };
            assert_eq!(*trial, 1);
            let text = e.to_string();
            assert!(text.contains(words), "{text}");
            assert!(text.contains("trial 1"), "{text}");
        }
    }

    #[test]
    fn a_model_without_blend_parameters_can_be_enrolled() {
        let (bases, user, _) = setting();
        let plain = crate::estimation::interpolate_model(&bases, 17.6).unwrap();
        let (enrolled, _) = enroll(&plain, &[trial(&user, "lateral_contact", 4)]).unwrap();
        let b = enrolled.blend.as_ref().unwrap();
        assert_eq!(b.rescale, Rescale::None);
        assert_eq!(b.motions["standard"].map, [Linear::IDENTITY; FINGERS]);
        assert_eq!(
            b.motions["standard"].means[3],
            plain.motions["standard"].points[3].mean
        );
    }
}
