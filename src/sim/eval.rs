//! The thesis's chapter 4 experiment (METHOD.md section 8), on simulated people or on
//! recordings: base persons are fitted, each test user is calibrated from one fist only,
//! and the personalized model (eqs 3.1, 3.5-3.9, 3.17), the fixed base person (system 2)
//! and a per-finger linear "curl" baseline are scored against the true angles of
//! held-out trials.
//!
//! Decisions made here:
//! - The hand-size model (eq 3.1) is fitted on one point per base person: its mean fist
//!   total and hand size.
//! - The fixed model is the base person nearest the Japanese male average, 18.3 cm.
//! - The thesis's error: every trial's estimated and true angles are resampled to
//!   `time_points` points on normalized time (linear interpolation), averaged over trials
//!   point by point, and the absolute difference of the two means is averaged over time.
//!   The plain error is the mean absolute difference over all frames.
//! - Errors are measured against the simulator's true angles (the thesis used the reference
//!   glove; with recordings given as files their reference angles are the truth).
//! - The curl baseline calibrates from the user's own open hand and fist: simulated users
//!   give the 0-degree calibration pose; recordings have none, so their open hand is the
//!   mean first frame of their trials. The fist posture it scales is the base persons' mean
//!   fist (simulated: reference-glove angles of their fist frames); recordings hold no
//!   fist angles, so there it is, per joint, the mean over base recordings of the largest
//!   reference angle seen.
use super::{BOTTLE, CANDIDATE_2, SimPerson};
use crate::estimation::{
    BasePerson, EstimationError, EstimatorKind, FINGERS, HandSizeModel, HandSizePoint, JOINTS,
    JointAngles, Model, Recording, Sensors, UserModel, fit_base_person, fixed_model,
    personalized_model,
};
use serde::Serialize;
use std::collections::BTreeMap;

/// Japanese male average hand length (METHOD.md, "Setting"): the fixed model is the base
/// person nearest it.
pub const MALE_AVERAGE_HAND_CM: f64 = 18.3;

/// Who takes part.
#[derive(Debug, Clone)]
pub enum Population {
    /// Simulated base persons and users.
    Simulated {
        base_hand_sizes: Vec<f64>,
        user_hand_sizes: Vec<f64>,
        /// Trials per representative motion of each base person.
        base_trials: usize,
        /// Held-out trials per test motion of each user.
        test_trials: usize,
        /// Frames of the one fist each user makes.
        fist_frames: usize,
        /// Motions the users perform (representative and others).
        test_motions: Vec<String>,
    },
    /// Recordings: base persons are fitted from `bases`; each user is calibrated from its
    /// recording's fist and tested on every trial of its recording.
    Recordings {
        bases: Vec<Recording>,
        users: Vec<Recording>,
    },
}

/// Which trial's curves to keep for a plot.
#[derive(Debug, Clone)]
pub struct CaptureRequest {
    /// Index into the users.
    pub user: usize,
    pub motion: String,
    /// Index into that motion's test trials.
    pub trial: usize,
}

#[derive(Debug, Clone)]
pub struct EvalConfig {
    pub population: Population,
    pub estimator: EstimatorKind,
    /// Points on normalized time for the thesis's error.
    pub time_points: usize,
    /// Seeds every simulated person and trial.
    pub seed: u64,
    pub capture: Option<CaptureRequest>,
}

impl Default for EvalConfig {
    /// The thesis's setting: base persons 17.0, 18.1, 20.5 cm recorded with candidate 2,
    /// ten trials each; users inside and outside that range.
    fn default() -> EvalConfig {
        let mut test_motions: Vec<String> = CANDIDATE_2.iter().map(|m| m.to_string()).collect();
        test_motions.push(BOTTLE.to_string());
        EvalConfig {
            population: Population::Simulated {
                base_hand_sizes: vec![17.0, 18.1, 20.5],
                user_hand_sizes: vec![16.0, 17.6, 19.1, 20.0, 21.5],
                base_trials: 10,
                test_trials: 10,
                fist_frames: 10,
                test_motions,
            },
            estimator: EstimatorKind::Likelihood,
            time_points: 50,
            seed: 1,
            capture: None,
        }
    }
}

/// What went wrong in an experiment.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("{what}")]
    Estimation {
        what: String,
        #[source]
        source: EstimationError,
    },
    #[error("{0}")]
    Invalid(String),
    #[error(transparent)]
    UnknownMotion(#[from] super::UnknownMotion),
}

fn ctx(what: impl FnOnce() -> String) -> impl FnOnce(EstimationError) -> EvalError {
    move |source| EvalError::Estimation {
        what: what(),
        source,
    }
}

/// Errors of one method on one motion.
#[derive(Debug, Clone, Serialize)]
pub struct ErrorSummary {
    /// Per finger (mean of its three joints), degrees.
    pub per_finger: [f64; FINGERS],
    /// Mean of the 15 joints.
    pub mean: f64,
}

/// One method's result on one motion of one user.
#[derive(Debug, Clone, Serialize)]
pub struct MethodResult {
    /// Mean ratio of each representative motion over all frames (tables 4.2-4.5), in
    /// [`EvalReport::representative_motions`] order; empty for the curl baseline.
    pub ratios: Vec<f64>,
    /// The thesis's error (tables 4.6-4.9).
    pub thesis_error: ErrorSummary,
    /// Plain per-frame mean absolute error.
    pub frame_error: ErrorSummary,
}

#[derive(Debug, Clone, Serialize)]
pub struct MotionResult {
    pub motion: String,
    pub n_trials: usize,
    pub n_frames: usize,
    pub personalized: MethodResult,
    pub fixed: MethodResult,
    pub curl: MethodResult,
}

#[derive(Debug, Clone, Serialize)]
pub struct BaseUsed {
    pub name: String,
    pub hand_size_cm: f64,
    pub weight: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct UserResult {
    pub name: String,
    pub true_hand_size_cm: f64,
    /// From the fist (eq 3.1).
    pub estimated_hand_size_cm: f64,
    pub hand_size_error_cm: f64,
    /// True hand size within the base persons' range.
    pub inside_base_range: bool,
    /// The personalized model extrapolated beyond the base persons.
    pub extrapolated: bool,
    pub base_persons: Vec<BaseUsed>,
    pub motions: Vec<MotionResult>,
}

/// A user whose calibration was refused.
#[derive(Debug, Clone, Serialize)]
pub struct RefusedUser {
    pub name: String,
    pub true_hand_size_cm: f64,
    pub reason: String,
}

/// Means over all users and motions.
#[derive(Debug, Clone, Serialize)]
pub struct MethodTotals {
    pub thesis_error: f64,
    pub frame_error: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub personalized: MethodTotals,
    pub fixed: MethodTotals,
    pub curl: MethodTotals,
    /// Personalized minus fixed (table 4.10, negative = personalized better).
    pub personalized_minus_fixed: MethodTotals,
    /// Largest hand-size error of a user inside the base range (cm), if any.
    pub max_hand_size_error_inside_cm: Option<f64>,
}

/// The true and estimated angles of one trial, frame by frame, for a plot.
#[derive(Debug, Clone)]
pub struct Curves {
    pub user: String,
    pub motion: String,
    pub truth: Vec<JointAngles>,
    pub personalized: Vec<JointAngles>,
    pub fixed: Vec<JointAngles>,
    pub curl: Vec<JointAngles>,
}

#[derive(Debug, Clone, Serialize)]
pub struct BaseSummary {
    pub name: String,
    pub hand_size_cm: f64,
    pub fist_total: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    pub estimator: EstimatorKind,
    pub representative_motions: Vec<String>,
    pub test_motions: Vec<String>,
    pub bases: Vec<BaseSummary>,
    pub fixed_base: String,
    pub hand_size_model: HandSizeModel,
    pub users: Vec<UserResult>,
    /// Users the estimation layer would not calibrate, with its reason.
    pub refused: Vec<RefusedUser>,
    pub summary: Summary,
    #[serde(skip)]
    pub curves: Option<Curves>,
}

/// A test user: a fist, an open hand, and held-out trials of `(s, true angles)` frames.
struct TestUser {
    name: String,
    hand_size_cm: f64,
    fist: Vec<Sensors>,
    open: Sensors,
    trials: BTreeMap<String, Vec<Vec<(Sensors, JointAngles)>>>,
}

/// The synthetic base persons of `profiles/` and of the default experiment: person `k`
/// of `hand_sizes` is `SimPerson::new(h, seed * 1000 + k)`, named `synthetic-<h>`,
/// recorded with candidate 2, `trials` trials per motion.
pub fn synthetic_base_persons(
    hand_sizes: &[f64],
    trials: usize,
    seed: u64,
) -> Vec<(SimPerson, Recording)> {
    hand_sizes
        .iter()
        .enumerate()
        .map(|(k, &h)| {
            let person = SimPerson::new(h, seed.wrapping_mul(1000).wrapping_add(k as u64));
            let rec = person.recording(&format!("synthetic-{h:.1}"), &CANDIDATE_2, trials, seed);
            (person, rec)
        })
        .collect()
}

/// Number of steps [`run_experiment_with`] reports (for a progress bar).
pub fn steps(config: &EvalConfig) -> u64 {
    match &config.population {
        Population::Simulated {
            base_hand_sizes,
            user_hand_sizes,
            ..
        } => (base_hand_sizes.len() + user_hand_sizes.len()) as u64,
        Population::Recordings { bases, users } => (bases.len() + users.len()) as u64,
    }
}

/// Runs the experiment.
pub fn run_experiment(config: &EvalConfig) -> Result<EvalReport, EvalError> {
    run_experiment_with(config, &mut |_| {})
}

/// Runs the experiment, calling `step` after each base person and each user.
pub fn run_experiment_with(
    config: &EvalConfig,
    step: &mut dyn FnMut(&str),
) -> Result<EvalReport, EvalError> {
    if config.time_points < 2 {
        return Err(EvalError::Invalid(format!(
            "time points must be at least 2, got {}",
            config.time_points
        )));
    }
    // Base persons and the fist posture of the curl baseline.
    let (base_recs, fist_posture) = match &config.population {
        Population::Simulated {
            base_hand_sizes,
            base_trials,
            ..
        } => {
            let persons = synthetic_base_persons(base_hand_sizes, *base_trials, config.seed);
            let mut fist = JointAngles::zeros();
            for (p, _) in &persons {
                let frames = p.fist(super::RECORDING_FIST_FRAMES, config.seed);
                let mut sum = JointAngles::zeros();
                for f in &frames {
                    sum += f.reference;
                }
                fist += sum / frames.len().max(1) as f64;
            }
            let fist = fist / persons.len().max(1) as f64;
            (
                persons.into_iter().map(|(_, r)| r).collect::<Vec<_>>(),
                fist,
            )
        }
        Population::Recordings { bases, .. } => {
            let mut fist = JointAngles::zeros();
            for rec in bases {
                let mut max = JointAngles::from_element(f64::MIN);
                for f in rec.motions.values().flatten().flat_map(|t| &t.0) {
                    max = max.sup(&f.angles);
                }
                fist += max.map(|v| if v == f64::MIN { 0.0 } else { v });
            }
            (bases.clone(), fist / bases.len().max(1) as f64)
        }
    };
    if base_recs.len() < 2 {
        return Err(EvalError::Invalid(format!(
            "the experiment needs at least two base persons, got {}",
            base_recs.len()
        )));
    }
    let mut bases: Vec<BasePerson> = Vec::with_capacity(base_recs.len());
    for rec in &base_recs {
        let (bp, _) =
            fit_base_person(rec).map_err(ctx(|| format!("fitting base person {}", rec.name)))?;
        bases.push(bp);
        step(&rec.name);
    }
    let points = bases
        .iter()
        .map(|b| HandSizePoint {
            fist_total: b.fist_total,
            hand_size_cm: b.hand_size_cm,
        })
        .collect();
    let hand_size =
        HandSizeModel::fit(points).map_err(ctx(|| "fitting the hand-size model".to_string()))?;
    let fixed_index = bases
        .iter()
        .enumerate()
        .min_by(|a, b| {
            (a.1.hand_size_cm - MALE_AVERAGE_HAND_CM)
                .abs()
                .total_cmp(&(b.1.hand_size_cm - MALE_AVERAGE_HAND_CM).abs())
        })
        .map(|(i, _)| i)
        .unwrap_or(0);
    let lo = bases
        .iter()
        .map(|b| b.hand_size_cm)
        .fold(f64::MAX, f64::min);
    let hi = bases
        .iter()
        .map(|b| b.hand_size_cm)
        .fold(f64::MIN, f64::max);

    let users = test_users(config)?;
    let mut representative: Option<Vec<String>> = None;
    let mut test_motions: Vec<String> = Vec::new();
    let mut results = Vec::with_capacity(users.len());
    let mut curves = None;
    let mut refused = Vec::new();
    for (u, user) in users.iter().enumerate() {
        // A user whose fist the estimation layer refuses is reported, not dropped.
        let calibrated = personalized_model(&bases, &hand_size, &user.fist).and_then(|p| {
            fixed_model(&bases, fixed_index, Some(&hand_size), &user.fist).map(|f| (p, f))
        });
        let (personal, fixed) = match calibrated {
            Ok(models) => models,
            Err(e) => {
                refused.push(RefusedUser {
                    name: user.name.clone(),
                    true_hand_size_cm: user.hand_size_cm,
                    reason: e.to_string(),
                });
                step(&user.name);
                continue;
            }
        };
        let pm = Model::new(&personal.motions)
            .map_err(ctx(|| format!("preparing the model of {}", user.name)))?;
        let fm = Model::new(&fixed.motions).map_err(ctx(|| {
            format!("preparing the fixed model of {}", user.name)
        }))?;
        if representative.is_none() {
            representative = Some(pm.motion_names().to_vec());
        }
        let fist_mean = mean_sensors(&user.fist);
        let curl = Curl::new(user.open, fist_mean, fist_posture);
        let mut motions = Vec::new();
        for (motion, trials) in &user.trials {
            if !test_motions.contains(motion) {
                test_motions.push(motion.clone());
            }
            let scored = score_motion(config, &pm, &fm, &curl, trials)
                .map_err(ctx(|| format!("estimating {} of {}", motion, user.name)))?;
            if let Some(c) = &config.capture
                && c.user == u
                && &c.motion == motion
            {
                let k = c.trial.min(trials.len().saturating_sub(1));
                curves = Some(Curves {
                    user: user.name.clone(),
                    motion: motion.clone(),
                    truth: trials[k].iter().map(|f| f.1).collect(),
                    personalized: scored.series[0][k].clone(),
                    fixed: scored.series[1][k].clone(),
                    curl: scored.series[2][k].clone(),
                });
            }
            motions.push(MotionResult {
                motion: motion.clone(),
                n_trials: trials.len(),
                n_frames: trials.iter().map(Vec::len).sum(),
                personalized: scored.results[0].clone(),
                fixed: scored.results[1].clone(),
                curl: scored.results[2].clone(),
            });
        }
        results.push(user_result(user, &personal, &bases, lo, hi, motions));
        step(&user.name);
    }
    if let Some(c) = &config.capture
        && curves.is_none()
    {
        return Err(EvalError::Invalid(format!(
            "nothing to plot: user {} has no motion {:?}",
            c.user, c.motion
        )));
    }
    let summary = summarize(&results);
    Ok(EvalReport {
        estimator: config.estimator,
        representative_motions: representative.unwrap_or_default(),
        test_motions,
        bases: bases
            .iter()
            .map(|b| BaseSummary {
                name: b.name.clone(),
                hand_size_cm: b.hand_size_cm,
                fist_total: b.fist_total,
            })
            .collect(),
        fixed_base: bases[fixed_index].name.clone(),
        hand_size_model: hand_size,
        users: results,
        refused,
        summary,
        curves,
    })
}

fn test_users(config: &EvalConfig) -> Result<Vec<TestUser>, EvalError> {
    match &config.population {
        Population::Simulated {
            user_hand_sizes,
            test_trials,
            fist_frames,
            test_motions,
            ..
        } => {
            if *test_trials == 0 || *fist_frames == 0 {
                return Err(EvalError::Invalid(
                    "test trials and fist frames must be at least 1".into(),
                ));
            }
            let mut users = Vec::new();
            for (k, &h) in user_hand_sizes.iter().enumerate() {
                // Held-out people: seeds apart from every base person's.
                let seed = config.seed.wrapping_mul(1000).wrapping_add(500 + k as u64);
                let person = SimPerson::new(h, seed);
                let fist = person
                    .fist(*fist_frames, seed)
                    .into_iter()
                    .map(|f| f.s)
                    .collect();
                let mut trials = BTreeMap::new();
                for m in test_motions {
                    let mut list = Vec::with_capacity(*test_trials);
                    for t in 0..*test_trials {
                        let frames = person.try_trial(m, 1_000_000 + t as u64)?;
                        list.push(frames.into_iter().map(|f| (f.s, f.truth)).collect());
                    }
                    trials.insert(m.clone(), list);
                }
                users.push(TestUser {
                    name: format!("user-{h:.1}"),
                    hand_size_cm: h,
                    fist,
                    open: person.open_hand(seed),
                    trials,
                });
            }
            Ok(users)
        }
        Population::Recordings { users, .. } => users
            .iter()
            .map(|rec| {
                rec.validate()
                    .map_err(ctx(|| format!("user recording {}", rec.name)))?;
                let firsts: Vec<Sensors> = rec
                    .motions
                    .values()
                    .flatten()
                    .filter_map(|t| t.0.first().map(|f| f.s))
                    .collect();
                if firsts.is_empty() || rec.fist.is_empty() {
                    return Err(EvalError::Invalid(format!(
                        "user recording {} needs a fist and at least one trial",
                        rec.name
                    )));
                }
                Ok(TestUser {
                    name: rec.name.clone(),
                    hand_size_cm: rec.hand_size_cm,
                    fist: rec.fist.clone(),
                    open: mean_sensors(&firsts),
                    trials: rec
                        .motions
                        .iter()
                        .map(|(m, ts)| {
                            let list = ts
                                .iter()
                                .filter(|t| !t.0.is_empty())
                                .map(|t| t.0.iter().map(|f| (f.s, f.angles)).collect())
                                .collect();
                            (m.clone(), list)
                        })
                        .collect(),
                })
            })
            .collect(),
    }
}

fn mean_sensors(v: &[Sensors]) -> Sensors {
    let mut sum = Sensors::zeros();
    for s in v {
        sum += s;
    }
    sum / v.len().max(1) as f64
}

/// The per-finger linear "curl" of open-source glove drivers: each finger's sensor value
/// between its open-hand and fist values gives a curl fraction in [0, 1], and each joint
/// angle is that fraction of the joint's fist angle.
struct Curl {
    open: Sensors,
    fist: Sensors,
    fist_angles: JointAngles,
}

impl Curl {
    fn new(open: Sensors, fist: Sensors, fist_angles: JointAngles) -> Curl {
        Curl {
            open,
            fist,
            fist_angles,
        }
    }

    fn estimate(&self, s: &Sensors) -> JointAngles {
        JointAngles::from_fn(|i, j| {
            let span = self.fist[i] - self.open[i];
            // A finger whose fist reads no higher than its open hand cannot be scaled:
            // it is reported straight.
            let c = if span > 1e-9 {
                ((s[i] - self.open[i]) / span).clamp(0.0, 1.0)
            } else {
                0.0
            };
            c * self.fist_angles[(i, j)]
        })
    }
}

struct Scored {
    /// personalized, fixed, curl.
    results: [MethodResult; 3],
    /// `[method][trial][frame]`.
    series: [Vec<Vec<JointAngles>>; 3],
}

fn score_motion(
    config: &EvalConfig,
    pm: &Model,
    fm: &Model,
    curl: &Curl,
    trials: &[Vec<(Sensors, JointAngles)>],
) -> Result<Scored, EstimationError> {
    let n_motions = pm.motion_names().len();
    let mut series: [Vec<Vec<JointAngles>>; 3] = Default::default();
    let mut ratio_sums = [vec![0.0; n_motions], vec![0.0; fm.motion_names().len()]];
    let mut frames = 0usize;
    for trial in trials {
        let mut est: [Vec<JointAngles>; 3] = Default::default();
        for (s, _) in trial {
            let p = pm.estimate(s, config.estimator)?;
            let f = fm.estimate(s, config.estimator)?;
            for (acc, r) in ratio_sums[0].iter_mut().zip(&p.ratios) {
                *acc += r;
            }
            for (acc, r) in ratio_sums[1].iter_mut().zip(&f.ratios) {
                *acc += r;
            }
            est[0].push(p.angles);
            est[1].push(f.angles);
            est[2].push(curl.estimate(s));
            frames += 1;
        }
        for (m, e) in est.into_iter().enumerate() {
            series[m].push(e);
        }
    }
    let truth: Vec<Vec<JointAngles>> = trials
        .iter()
        .map(|t| t.iter().map(|f| f.1).collect())
        .collect();
    let denom = frames.max(1) as f64;
    let results = std::array::from_fn(|m| MethodResult {
        ratios: if m < 2 {
            ratio_sums[m].iter().map(|r| r / denom).collect()
        } else {
            Vec::new()
        },
        thesis_error: thesis_error(&series[m], &truth, config.time_points),
        frame_error: frame_error(&series[m], &truth),
    });
    Ok(Scored { results, series })
}

fn summarize_joints(per_joint: &JointAngles) -> ErrorSummary {
    ErrorSummary {
        per_finger: std::array::from_fn(|i| {
            (0..JOINTS).map(|j| per_joint[(i, j)]).sum::<f64>() / JOINTS as f64
        }),
        mean: per_joint.mean(),
    }
}

fn frame_error(est: &[Vec<JointAngles>], truth: &[Vec<JointAngles>]) -> ErrorSummary {
    let mut sum = JointAngles::zeros();
    let mut n = 0usize;
    for (e, t) in est.iter().zip(truth) {
        for (a, b) in e.iter().zip(t) {
            sum += (a - b).abs();
            n += 1;
        }
    }
    summarize_joints(&(sum / n.max(1) as f64))
}

/// A trial resampled to `k` points on normalized time [0, 1] by linear interpolation.
fn resample(series: &[JointAngles], k: usize) -> Vec<JointAngles> {
    let n = series.len();
    (0..k)
        .map(|p| {
            if n < 2 {
                return series.first().copied().unwrap_or_else(JointAngles::zeros);
            }
            let x = p as f64 / (k - 1) as f64 * (n - 1) as f64;
            let i = (x.floor() as usize).min(n - 2);
            let w = x - i as f64;
            series[i] * (1.0 - w) + series[i + 1] * w
        })
        .collect()
}

/// The thesis's error: means over trials at each normalized time, their absolute
/// difference, averaged over time (section 4.2.2).
fn thesis_error(est: &[Vec<JointAngles>], truth: &[Vec<JointAngles>], k: usize) -> ErrorSummary {
    let n = est.len().max(1) as f64;
    let mut mean_est = vec![JointAngles::zeros(); k];
    let mut mean_true = vec![JointAngles::zeros(); k];
    for (e, t) in est.iter().zip(truth) {
        for (acc, v) in mean_est.iter_mut().zip(resample(e, k)) {
            *acc += v / n;
        }
        for (acc, v) in mean_true.iter_mut().zip(resample(t, k)) {
            *acc += v / n;
        }
    }
    let mut sum = JointAngles::zeros();
    for (a, b) in mean_est.iter().zip(&mean_true) {
        sum += (a - b).abs();
    }
    summarize_joints(&(sum / k as f64))
}

fn user_result(
    user: &TestUser,
    personal: &UserModel,
    bases: &[BasePerson],
    lo: f64,
    hi: f64,
    motions: Vec<MotionResult>,
) -> UserResult {
    UserResult {
        name: user.name.clone(),
        true_hand_size_cm: user.hand_size_cm,
        estimated_hand_size_cm: personal.hand_size_cm,
        hand_size_error_cm: (personal.hand_size_cm - user.hand_size_cm).abs(),
        inside_base_range: (lo..=hi).contains(&user.hand_size_cm),
        extrapolated: personal.extrapolated,
        base_persons: personal
            .base_persons
            .iter()
            .map(|w| BaseUsed {
                name: bases
                    .get(w.index)
                    .map(|b| b.name.clone())
                    .unwrap_or_default(),
                hand_size_cm: w.hand_size_cm,
                weight: w.weight,
            })
            .collect(),
        motions,
    }
}

fn summarize(users: &[UserResult]) -> Summary {
    let all: Vec<&MotionResult> = users.iter().flat_map(|u| &u.motions).collect();
    let n = all.len().max(1) as f64;
    let totals = |pick: &dyn Fn(&MotionResult) -> &MethodResult| MethodTotals {
        thesis_error: all.iter().map(|m| pick(m).thesis_error.mean).sum::<f64>() / n,
        frame_error: all.iter().map(|m| pick(m).frame_error.mean).sum::<f64>() / n,
    };
    let personalized = totals(&|m| &m.personalized);
    let fixed = totals(&|m| &m.fixed);
    let curl = totals(&|m| &m.curl);
    Summary {
        personalized_minus_fixed: MethodTotals {
            thesis_error: personalized.thesis_error - fixed.thesis_error,
            frame_error: personalized.frame_error - fixed.frame_error,
        },
        personalized,
        fixed,
        curl,
        max_hand_size_error_inside_cm: users
            .iter()
            .filter(|u| u.inside_base_range)
            .map(|u| u.hand_size_error_cm)
            .reduce(f64::max),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(n: usize, scale: f64) -> Vec<JointAngles> {
        (0..n)
            .map(|k| JointAngles::from_element(scale * k as f64 / (n - 1) as f64))
            .collect()
    }

    #[test]
    fn resampling_keeps_the_ends_and_interpolates_linearly() {
        let r = resample(&ramp(11, 10.0), 5);
        let got: Vec<f64> = r.iter().map(|a| a[(0, 0)]).collect();
        assert_eq!(got, vec![0.0, 2.5, 5.0, 7.5, 10.0]);
        assert_eq!(resample(&ramp(2, 4.0)[..1], 3).len(), 3);
    }

    #[test]
    fn thesis_error_compares_trial_means_over_normalized_time() {
        // Two trials of different lengths; estimates 3 degrees high in one, 1 low in the
        // other: the means differ by 1 degree at every time point.
        let truth = vec![ramp(20, 60.0), ramp(35, 60.0)];
        let est = vec![
            truth[0].iter().map(|a| a.add_scalar(3.0)).collect(),
            truth[1]
                .iter()
                .map(|a| a.add_scalar(-1.0))
                .collect::<Vec<_>>(),
        ];
        let e = thesis_error(&est, &truth, 25);
        assert!((e.mean - 1.0).abs() < 1e-9, "{}", e.mean);
        // The per-frame error does not let the two cancel.
        let f = frame_error(&est, &truth);
        let expected = (20.0 * 3.0 + 35.0 * 1.0) / 55.0;
        assert!((f.mean - expected).abs() < 1e-9, "{}", f.mean);
        assert!(f.per_finger.iter().all(|v| (v - expected).abs() < 1e-9));
    }

    #[test]
    fn curl_is_a_clamped_fraction_of_the_fist_posture() {
        let fist_angles = JointAngles::from_fn(|i, j| 10.0 * (i + 1) as f64 + j as f64);
        let open = Sensors::repeat(10.0);
        let mut fist = Sensors::repeat(110.0);
        fist[4] = 10.0; // no span: reported straight
        let curl = Curl::new(open, fist, fist_angles);
        let a = curl.estimate(&Sensors::new(60.0, 10.0, 200.0, -5.0, 80.0));
        assert_eq!(a.row(0), (fist_angles.row(0) * 0.5));
        assert_eq!(a.row(1), fist_angles.row(1) * 0.0);
        assert_eq!(a.row(2), fist_angles.row(2));
        assert_eq!(a.row(3), fist_angles.row(3) * 0.0);
        assert_eq!(a.row(4), fist_angles.row(4) * 0.0);
    }
}

/// Headline figures of one simulated population (one seed).
#[derive(Debug, Clone, Serialize)]
pub struct PopulationFigures {
    pub seed: u64,
    /// Hand-size errors (cm) of the users whose true size is inside the base range.
    pub inside_hand_size_errors_cm: Vec<f64>,
    /// Users whose calibration was refused.
    pub refused: usize,
    pub summary: Summary,
}

/// The experiment repeated on independent simulated populations.
///
/// One population of three base persons says little on its own: each base person's
/// own deviation from the average hand (finger proportions, glove fit) moves the
/// hand-size line of eq 3.1, and with it every user's estimate. Claims about the
/// method are made over many populations; one population's tables show its workings.
#[derive(Debug, Clone, Serialize)]
pub struct Replication {
    pub populations: Vec<PopulationFigures>,
    /// Users inside the base range, over all populations, and how many of them had a
    /// hand-size error below 1.0 cm.
    pub inside_users: usize,
    pub inside_below_1cm: usize,
    /// Populations in which every user inside the base range is below 1.0 cm.
    pub populations_all_inside_below_1cm: usize,
    pub median_inside_error_cm: f64,
    /// Nearest-rank 90th percentile.
    pub p90_inside_error_cm: f64,
    pub max_inside_error_cm: f64,
    /// Per-frame error of each method, mean over populations (degrees).
    pub personalized_frame_error: f64,
    pub fixed_frame_error: f64,
    pub curl_frame_error: f64,
    /// Populations in which personalized beats fixed in mean per-frame error.
    pub populations_personalized_better: usize,
}

/// Runs the simulated experiment of `config` on `populations` populations, seeds
/// `config.seed`, `config.seed + 1`, ...; calls `step` after each.
pub fn replicate(
    config: &EvalConfig,
    populations: usize,
    step: &mut dyn FnMut(u64),
) -> Result<Replication, EvalError> {
    if !matches!(config.population, Population::Simulated { .. }) {
        return Err(EvalError::Invalid(
            "replication needs a simulated population, not recordings".into(),
        ));
    }
    if populations == 0 {
        return Err(EvalError::Invalid(
            "replication needs at least one population".into(),
        ));
    }
    let mut figures = Vec::with_capacity(populations);
    for k in 0..populations {
        let seed = config.seed.wrapping_add(k as u64);
        let run = EvalConfig {
            seed,
            capture: None,
            ..config.clone()
        };
        let report = run_experiment(&run)?;
        figures.push(PopulationFigures {
            seed,
            inside_hand_size_errors_cm: report
                .users
                .iter()
                .filter(|u| u.inside_base_range)
                .map(|u| u.hand_size_error_cm)
                .collect(),
            refused: report.refused.len(),
            summary: report.summary,
        });
        step(seed);
    }
    let mut inside: Vec<f64> = figures
        .iter()
        .flat_map(|f| f.inside_hand_size_errors_cm.iter().copied())
        .collect();
    inside.sort_by(f64::total_cmp);
    let rank = |q: f64| -> f64 {
        if inside.is_empty() {
            return 0.0;
        }
        let i = ((q * inside.len() as f64).ceil() as usize).clamp(1, inside.len()) - 1;
        inside[i]
    };
    let median = if inside.is_empty() {
        0.0
    } else if inside.len() % 2 == 1 {
        inside[inside.len() / 2]
    } else {
        (inside[inside.len() / 2 - 1] + inside[inside.len() / 2]) / 2.0
    };
    let n = figures.len() as f64;
    let mean =
        |pick: &dyn Fn(&Summary) -> f64| figures.iter().map(|f| pick(&f.summary)).sum::<f64>() / n;
    Ok(Replication {
        inside_users: inside.len(),
        inside_below_1cm: inside.iter().filter(|e| **e < 1.0).count(),
        populations_all_inside_below_1cm: figures
            .iter()
            .filter(|f| f.inside_hand_size_errors_cm.iter().all(|e| *e < 1.0))
            .count(),
        median_inside_error_cm: median,
        p90_inside_error_cm: rank(0.9),
        max_inside_error_cm: inside.last().copied().unwrap_or(0.0),
        personalized_frame_error: mean(&|s| s.personalized.frame_error),
        fixed_frame_error: mean(&|s| s.fixed.frame_error),
        curl_frame_error: mean(&|s| s.curl.frame_error),
        populations_personalized_better: figures
            .iter()
            .filter(|f| f.summary.personalized.frame_error < f.summary.fixed.frame_error)
            .count(),
        populations: figures,
    })
}
