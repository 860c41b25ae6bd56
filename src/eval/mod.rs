//! The thesis's chapter 4 experiment (METHOD.md section 8), on simulated people or on
//! recordings: base persons are fitted, each test user is calibrated from one fist only,
//! and every method of [`Method`] is scored against the true angles of held-out trials.
//!
//! Layout: [`population`] says who takes part, [`method`] names the methods and
//! calibrates each for a user, [`scoring`] measures errors, [`report`] holds the
//! results, [`mod@replicate`] repeats the experiment over independent populations.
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
//! - The curl baseline calibrates from the user's own open hand and fist (see
//!   [`population`] for where each comes from).
//! - `own` is fitted like a base person on the user's own recording of the
//!   representative motions: simulated users record it apart from their test trials;
//!   a user recording is split in two folds (even and odd trials), each fitted model
//!   scoring the other fold, when each fold keeps enough trials.
//! - The correlation and object-shape methods run on the personalized model: its grip
//!   motion's cubics give the lines of eqs 2.1-2.2, its interpolated basic grasps those
//!   of eq 2.4. Object shape is scored only on motions that grasp a known object
//!   ([`crate::sim::motion::object_of`]).
pub mod family;
pub mod method;
pub mod population;
pub mod replicate;
pub mod report;
pub mod scoring;

pub use family::{FamilyCell, FamilyRow, FamilyTable, VariantRun, run_family};
pub use method::{Method, TrialEstimator};
pub use replicate::{MethodFigures, PopulationFigures, Replication, replicate};
pub use report::{
    BaseSummary, BaseUsed, Curves, EvalReport, MethodResult, MethodTotals, MotionResult,
    RefusedUser, Summary, UserResult,
};
pub use scoring::ErrorSummary;

use crate::estimation::enrollment::{EnrollOptions, enroll_with};
use crate::estimation::{
    AdaptiveInput, BasePerson, BlendBase, BlendInput, EstimationError, EstimatorKind,
    EstimatorState, HUMAN_HAND_RANGE_CM, HandSizeCurve, HandSizeModel, HandSizePoint, JointAngles,
    Model, ObjectDims, Recording, Rescale, ResolvedHandSize, UserModel, adaptive_model,
    blend_model, fit_base_person, fixed_model, interpolate_model, resolve_hand_size,
};
use crate::sim::{
    BOTTLE, BUNDLED_HAND_SIZES, BUNDLED_SEED, BUNDLED_SIM, BUNDLED_TRIALS, CANDIDATE_2, Physics,
    THESIS_BASE_HAND_SIZES,
};
use method::{Curl, LineMethod, MotionKnown, MotionModel, Online, OwnModel, Stream};
use population::{TestTrial, TestUser, mean_sensors};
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
    /// The simulator's physics for simulated people (the base persons, and the users
    /// unless `user_physics` says otherwise).
    pub physics: Physics,
    /// The simulated users' physics when it differs from the base persons' (simulator
    /// version 5: users wearing another glove); `None`: `physics`.
    pub user_physics: Option<Physics>,
    pub capture: Option<CaptureRequest>,
}

impl Default for EvalConfig {
    /// The thesis's setting: base persons of 17.0, 18.1 and 20.5 cm recorded with
    /// candidate 2, ten trials each; users inside and outside that range. The bundled
    /// base persons of `profiles/` are [`EvalConfig::bundled`].
    fn default() -> EvalConfig {
        let mut test_motions: Vec<String> = CANDIDATE_2.iter().map(|m| m.to_string()).collect();
        test_motions.push(BOTTLE.to_string());
        EvalConfig {
            population: Population::Simulated {
                base_hand_sizes: THESIS_BASE_HAND_SIZES.to_vec(),
                user_hand_sizes: vec![16.0, 17.6, 19.1, 20.0, 21.5],
                base_trials: BUNDLED_TRIALS,
                test_trials: 10,
                fist_frames: 10,
                test_motions,
            },
            estimator: EstimatorKind::Likelihood,
            time_points: 50,
            seed: BUNDLED_SEED,
            physics: BUNDLED_SIM.physics(),
            user_physics: BUNDLED_SIM.user_physics(),
            capture: None,
        }
    }
}

impl EvalConfig {
    /// The default experiment on the base persons bundled in `profiles/`: the accuracy
    /// a server started on them gives.
    pub fn bundled() -> EvalConfig {
        let mut config = EvalConfig::default();
        if let Population::Simulated {
            base_hand_sizes, ..
        } = &mut config.population
        {
            *base_hand_sizes = BUNDLED_HAND_SIZES.to_vec();
        }
        config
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
    UnknownMotion(#[from] crate::sim::UnknownMotion),
}

pub(crate) fn ctx(what: impl FnOnce() -> String) -> impl FnOnce(EstimationError) -> EvalError {
    move |source| EvalError::Estimation {
        what: what(),
        source,
    }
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

/// The fitted base persons and what every user's calibration shares.
struct Setting {
    bases: Vec<BasePerson>,
    hand_size: HandSizeModel,
    /// The hand-size model of least leave-one-out error (eq 10.11).
    best_hand_size: HandSizeCurve,
    fixed_index: usize,
    /// Smallest and largest base hand size.
    range: (f64, f64),
    fist_posture: JointAngles,
}

/// One user's calibrated methods.
struct Calibrated {
    personal: UserModel,
    methods: Vec<(Method, Box<dyn TrialEstimator>)>,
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
    let setting = fit_setting(config, step)?;
    let users = population::test_users(config)?;
    let mut representative: Option<Vec<String>> = None;
    let mut test_motions: Vec<String> = Vec::new();
    let mut results = Vec::with_capacity(users.len());
    let mut curves = None;
    let mut refused = Vec::new();
    for (u, user) in users.iter().enumerate() {
        // A user whose fist the estimation layer refuses is reported, not dropped.
        let mut cal = match calibrate(config, &setting, user) {
            Ok(c) => c,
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
        if representative.is_none() {
            representative = Some(cal.personal.motions.keys().cloned().collect());
        }
        for m in user.trials.keys() {
            if !test_motions.contains(m) {
                test_motions.push(m.clone());
            }
        }
        let capture = config.capture.as_ref().filter(|c| c.user == u);
        let (motions, c) = score_user(config, &mut cal, user, capture)?;
        curves = curves.or(c);
        results.push(user_result(user, &cal, &setting, motions));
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
    let summary = report::summarize(&results);
    Ok(EvalReport {
        estimator: config.estimator,
        simulator: match config.population {
            Population::Simulated { .. } => {
                crate::sim::describe(config.physics, config.user_physics)
            }
            Population::Recordings { .. } => "recordings".into(),
        },
        representative_motions: representative.unwrap_or_default(),
        test_motions,
        bases: setting
            .bases
            .iter()
            .map(|b| BaseSummary {
                name: b.name.clone(),
                hand_size_cm: b.hand_size_cm,
                fist_total: b.fist_total,
            })
            .collect(),
        fixed_base: setting.bases[setting.fixed_index].name.clone(),
        hand_size_model: setting.hand_size,
        best_hand_size_model: setting.best_hand_size,
        users: results,
        refused,
        summary,
        curves,
    })
}

/// Fits the base persons, the hand-size model (eq 3.1) and picks the fixed base person.
fn fit_setting(config: &EvalConfig, step: &mut dyn FnMut(&str)) -> Result<Setting, EvalError> {
    let population::Bases {
        recordings,
        fist_posture,
    } = population::bases(config);
    if recordings.len() < 2 {
        return Err(EvalError::Invalid(format!(
            "the experiment needs at least two base persons, got {}",
            recordings.len()
        )));
    }
    let mut bases = Vec::with_capacity(recordings.len());
    for rec in &recordings {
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
    let fists: Vec<(crate::estimation::Sensors, f64)> =
        bases.iter().map(|b| (b.fist, b.hand_size_cm)).collect();
    let best_hand_size = HandSizeCurve::best(&fists).ok_or_else(|| {
        EvalError::Invalid("the base persons' fists determine no hand-size model".into())
    })?;
    let fixed_index = nearest_to(&bases, MALE_AVERAGE_HAND_CM);
    let sizes = bases.iter().map(|b| b.hand_size_cm);
    let range = (
        sizes.clone().fold(f64::MAX, f64::min),
        sizes.fold(f64::MIN, f64::max),
    );
    Ok(Setting {
        bases,
        hand_size,
        best_hand_size,
        fixed_index,
        range,
        fist_posture,
    })
}

/// Index of the base person whose hand size is nearest `h`.
fn nearest_to(bases: &[BasePerson], h: f64) -> usize {
    bases
        .iter()
        .enumerate()
        .min_by(|a, b| {
            (a.1.hand_size_cm - h)
                .abs()
                .total_cmp(&(b.1.hand_size_cm - h).abs())
        })
        .map(|(i, _)| i)
        .unwrap_or(0)
}

/// Every method calibrated for one user, from its fist (and open hand for curl).
fn calibrate(
    config: &EvalConfig,
    setting: &Setting,
    user: &TestUser,
) -> Result<Calibrated, EstimationError> {
    // As the server does for every mode: eq 3.1's estimate held to the human range
    // (METHOD.md section 12), so a fist read through another glove is calibrated, not
    // refused; inside the range this is the thesis's model exactly.
    let hand_size = resolve_hand_size(
        None,
        setting.hand_size.predict(mean_sensors(&user.fist).sum()),
    )?;
    let personal = interpolate_model(&setting.bases, hand_size.cm)?;
    let mut fixed = fixed_model(&setting.bases, setting.fixed_index, None, &user.fist)?;
    fixed.hand_size_cm = hand_size.cm;
    let motion_model = |u: &UserModel| -> Result<Box<dyn TrialEstimator>, EstimationError> {
        Ok(Box::new(MotionModel {
            model: Model::new(&u.motions)?,
            kind: config.estimator,
        }))
    };
    let curl = Curl::new(user.open, mean_sensors(&user.fist), setting.fist_posture);
    let mut methods: Vec<(Method, Box<dyn TrialEstimator>)> = vec![
        (Method::Personalized, motion_model(&personal)?),
        (Method::Fixed, motion_model(&fixed)?),
        (Method::Curl, Box::new(curl)),
    ];
    if let Some(own) = own_model(config, user)? {
        methods.push((Method::Own, Box::new(own)));
    }
    let lines = Model::from_user_model(&personal)?;
    for (method, kind) in [
        (Method::Correlation, EstimatorKind::Correlation),
        (Method::ObjectShape, EstimatorKind::ObjectShape),
    ] {
        if let Some(m) = LineMethod::new(lines.clone(), kind) {
            methods.push((method, Box::new(m)));
        }
    }
    let input = AdaptiveInput {
        bases: &setting.bases,
        fist: &user.fist,
        samples: user
            .calibration
            .as_ref()
            .map(|(n, samples)| (n, samples.as_slice())),
        hand_size_cm: Some(hand_size.cm),
    };
    let adaptive = Model::from_user_model(&adaptive_model(&input)?)?;
    let state = EstimatorState::for_model(&adaptive);
    methods.push((
        Method::Adaptive,
        Box::new(Stream {
            model: adaptive,
            state,
        }),
    ));
    push_blends(setting, user, &hand_size, &mut methods)?;
    Ok(Calibrated { personal, methods })
}

/// The blend calibrations (METHOD.md section 12), each as the server makes it: the
/// hand size from eq 3.1 held to the human range (or the measured length), then
/// enrolled (section 13) with the user's sensor-only trials when it has them.
fn push_blends(
    setting: &Setting,
    user: &TestUser,
    hand_size: &ResolvedHandSize,
    methods: &mut Vec<(Method, Box<dyn TrialEstimator>)>,
) -> Result<(), EstimationError> {
    // resolve_hand_size always records the fist's estimate; the size itself otherwise.
    let estimate = hand_size.fist_estimate_cm.unwrap_or(hand_size.cm);
    let from_fist = hand_size.cm;
    // A ruler's half centimetre, within the human range.
    let measured = resolve_hand_size(
        Some(
            ((user.hand_size_cm * 2.0).round() / 2.0)
                .clamp(HUMAN_HAND_RANGE_CM.0, HUMAN_HAND_RANGE_CM.1),
        ),
        estimate,
    )?
    .cm;
    let samples = user
        .calibration
        .as_ref()
        .map(|(n, samples)| (n, samples.as_slice()));
    let make = |base: BlendBase, rescale: Rescale, hand_size_cm: f64| {
        blend_model(&BlendInput {
            bases: &setting.bases,
            fist: &user.fist,
            samples,
            hand_size_cm,
            rescale,
            base,
        })
    };
    let default = |hand_size_cm: f64| make(BlendBase::DEFAULT, Rescale::DEFAULT, hand_size_cm);
    let motion = |u: &UserModel| -> Result<Box<dyn TrialEstimator>, EstimationError> {
        Ok(Box::new(MotionModel {
            model: Model::from_user_model(u)?,
            kind: EstimatorKind::Blend,
        }))
    };
    use BlendBase::{Interpolated, Mixed};
    for (m, base, rescale) in [
        (Method::Blend, Interpolated, Rescale::None),
        (Method::BlendFistRatio, Interpolated, Rescale::FistRatio),
        (Method::BlendOpenFist, Interpolated, Rescale::OpenFist),
        (Method::BlendMixed, Mixed, Rescale::None),
        (Method::BlendMixedFistRatio, Mixed, Rescale::FistRatio),
        (Method::BlendMixedOpenFist, Mixed, Rescale::OpenFist),
    ] {
        methods.push((m, motion(&make(base, rescale, from_fist)?)?));
    }
    methods.push((Method::BlendMeasured, motion(&default(measured)?)?));
    let default = default(from_fist)?;
    let model = Model::from_user_model(&default)?;
    methods.push((
        Method::MotionKnown,
        Box::new(MotionKnown::new(model.clone())),
    ));
    if let Some(state) = model.online_means() {
        methods.push((Method::Online, Box::new(Online { model, state })));
    }
    if !user.enrollment.is_empty() {
        for (m, options) in [
            (Method::Enrolled, EnrollOptions::default()),
            (
                Method::EnrolledRefit,
                EnrollOptions {
                    refit_map: true,
                    ..EnrollOptions::default()
                },
            ),
            (
                Method::EnrolledGain,
                EnrollOptions {
                    finger_gain: true,
                    ..EnrollOptions::default()
                },
            ),
            (
                Method::EnrolledShrunk,
                EnrollOptions {
                    shrink_means: true,
                    ..EnrollOptions::default()
                },
            ),
            (
                Method::EnrolledGainShrunk,
                EnrollOptions {
                    finger_gain: true,
                    shrink_means: true,
                    ..EnrollOptions::default()
                },
            ),
        ] {
            let (enrolled, _) = enroll_with(&default, &user.enrollment, options)?;
            methods.push((m, motion(&enrolled)?));
        }
    }
    Ok(())
}

/// The user's own models, one per fold of its own recording; `None` without one.
fn own_model(config: &EvalConfig, user: &TestUser) -> Result<Option<OwnModel>, EstimationError> {
    if user.own.is_empty() {
        return Ok(None);
    }
    let mut folds = Vec::with_capacity(user.own.len());
    for rec in &user.own {
        let (own, _) = fit_base_person(rec)?;
        folds.push(Model::new(&own.motions)?);
    }
    Ok(Some(OwnModel::new(folds, config.estimator)))
}

/// One method's estimates of one motion's trials.
struct Scored {
    result: MethodResult,
    /// `[trial][frame]`.
    series: Vec<Vec<JointAngles>>,
}

/// Scores every motion of one user; keeps the curves of the captured trial.
fn score_user(
    config: &EvalConfig,
    cal: &mut Calibrated,
    user: &TestUser,
    capture: Option<&CaptureRequest>,
) -> Result<(Vec<MotionResult>, Option<Curves>), EvalError> {
    let mut motions = Vec::new();
    let mut curves = None;
    for (motion, trials) in &user.trials {
        let object = object_of(motion);
        let mut methods = BTreeMap::new();
        let mut series = BTreeMap::new();
        for (m, est) in cal.methods.iter_mut() {
            est.begin_motion(motion);
            let scored = score_method(config, est.as_mut(), object.as_ref(), trials, user)
                .map_err(ctx(|| {
                    format!("estimating {motion} of {} with {}", user.name, m.label())
                }))?;
            if let Some(s) = scored {
                methods.insert(*m, s.result);
                series.insert(*m, s.series);
            }
        }
        if let Some(c) = capture.filter(|c| &c.motion == motion) {
            let k = c.trial.min(trials.len().saturating_sub(1));
            curves = Some(Curves {
                user: user.name.clone(),
                motion: motion.clone(),
                truth: trials[k].iter().map(|f| f.1).collect(),
                methods: series.into_iter().map(|(m, s)| (m, s[k].clone())).collect(),
            });
        }
        motions.push(MotionResult {
            motion: motion.clone(),
            n_trials: trials.len(),
            n_frames: trials.iter().map(Vec::len).sum(),
            methods,
        });
    }
    Ok((motions, curves))
}

/// The object a motion grasps, when it grasps a known one (the simulator's objects,
/// by motion name; recordings use the same names).
fn object_of(motion: &str) -> Option<ObjectDims> {
    crate::sim::motion::object_of(motion)
}

/// One method on every trial of a motion; `None` when it does not apply.
fn score_method(
    config: &EvalConfig,
    est: &mut dyn TrialEstimator,
    object: Option<&ObjectDims>,
    trials: &[TestTrial],
    user: &TestUser,
) -> Result<Option<Scored>, EstimationError> {
    let n_ratios = est.n_ratios();
    let mut ratios = vec![0.0; n_ratios];
    let mut ratio_sums = vec![0.0; n_ratios];
    let mut frames = 0usize;
    let mut series = Vec::with_capacity(trials.len());
    for (k, trial) in trials.iter().enumerate() {
        if !est.begin_trial(k, object)? {
            return Ok(None);
        }
        let mut out = Vec::with_capacity(trial.len());
        for (k, (s, _)) in trial.iter().enumerate() {
            let t = user.frame_period_s.map(|p| k as f64 * p);
            out.push(est.estimate(s, t, &mut ratios)?);
            for (acc, r) in ratio_sums.iter_mut().zip(&ratios) {
                *acc += r;
            }
            frames += 1;
        }
        series.push(out);
    }
    let truth: Vec<Vec<JointAngles>> = trials
        .iter()
        .map(|t| t.iter().map(|f| f.1).collect())
        .collect();
    let denom = frames.max(1) as f64;
    Ok(Some(Scored {
        result: MethodResult {
            ratios: ratio_sums.iter().map(|r| r / denom).collect(),
            thesis_error: scoring::thesis_error(&series, &truth, config.time_points),
            frame_error: scoring::frame_error(&series, &truth),
        },
        series,
    }))
}

fn user_result(
    user: &TestUser,
    cal: &Calibrated,
    setting: &Setting,
    motions: Vec<MotionResult>,
) -> UserResult {
    let personal = &cal.personal;
    let (lo, hi) = setting.range;
    let best = setting.best_hand_size.predict(&mean_sensors(&user.fist));
    UserResult {
        name: user.name.clone(),
        true_hand_size_cm: user.hand_size_cm,
        estimated_hand_size_cm: personal.hand_size_cm,
        hand_size_error_cm: (personal.hand_size_cm - user.hand_size_cm).abs(),
        inside_base_range: (lo..=hi).contains(&user.hand_size_cm),
        extrapolated: personal.extrapolated,
        best_form_hand_size_cm: best,
        best_form_hand_size_error_cm: (best - user.hand_size_cm).abs(),
        base_persons: personal
            .base_persons
            .iter()
            .map(|w| BaseUsed {
                name: setting
                    .bases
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
