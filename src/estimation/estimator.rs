//! The estimators over a prepared model: the Euclidean (eqs 2.7-2.13) and likelihood
//! (eqs 2.14-2.16) estimators of the representative motions, whose covariances are
//! factorized once, and the correlation (eqs 2.1-2.3) and object-shape (eqs 2.4-2.5)
//! methods where the model has what they need.
//!
//! [`Model::new`] regularizes every covariance ([`regularize_covariance`]), factorizes it
//! `Σ = L Lᵀ` (Cholesky) and keeps `L⁻¹`, so the squared Mahalanobis distance of a frame
//! is `d² = |L⁻¹ (S - μ)|²`: 15 multiply-adds per point, no allocation. The likelihood
//! ratios are computed in the log domain as `softmax(-½ d²_min)`, which never divides
//! zero by zero however far the frame is from every motion.
use super::AdaptiveParams;
use super::correlation::{GRIP_MOTION, Linear, angles_from_lines};
use super::numeric::LIVE_SENSOR_LIMIT;
use super::profile::regularize_covariance;
use super::{
    CorrelationModel, EstimationError, FINGERS, FingerCubics, JointAngles, MotionProfile, N_POINTS,
    ObjectDims, ObjectShapeModel, Sensors, UserModel,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Which method turns a frame into angles. JSON: `"likelihood"` (the default),
/// `"euclidean"`, `"correlation"`, `"object_shape"`, `"adaptive"`, `"blend"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorKind {
    /// Representative motions, likelihood ratios (eqs 2.14-2.16).
    #[default]
    Likelihood,
    /// Representative motions, the two nearest by Euclidean distance (eqs 2.7-2.13).
    Euclidean,
    /// Grip motion lines (eqs 2.1-2.3); no ratios.
    Correlation,
    /// Object-shape lines for a given object (eqs 2.4-2.5); no ratios.
    ObjectShape,
    /// The adaptive estimator of an adaptive calibration (METHOD.md section 10).
    Adaptive,
    /// Inverse-distance weights over every sample point (METHOD.md section 12), in blend
    /// and enrolled calibrations.
    Blend,
}

impl EstimatorKind {
    /// Every estimator.
    pub const ALL: [EstimatorKind; 6] = [
        EstimatorKind::Likelihood,
        EstimatorKind::Euclidean,
        EstimatorKind::Correlation,
        EstimatorKind::ObjectShape,
        EstimatorKind::Adaptive,
        EstimatorKind::Blend,
    ];

    /// The JSON name.
    pub fn name(self) -> &'static str {
        match self {
            EstimatorKind::Likelihood => "likelihood",
            EstimatorKind::Euclidean => "euclidean",
            EstimatorKind::Correlation => "correlation",
            EstimatorKind::ObjectShape => "object_shape",
            EstimatorKind::Adaptive => "adaptive",
            EstimatorKind::Blend => "blend",
        }
    }

    /// Whether its estimates carry a ratio per representative motion; the others leave
    /// the ratio buffer at zero.
    pub fn has_ratios(self) -> bool {
        matches!(
            self,
            EstimatorKind::Likelihood
                | EstimatorKind::Euclidean
                | EstimatorKind::Adaptive
                | EstimatorKind::Blend
        )
    }
}

/// The eq 2.4 lines for one object, computed once (eq 2.5) and reused for every frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectLines {
    pub object: ObjectDims,
    pub pip: [Linear; FINGERS],
}

/// One frame's result: angles and the ratio of each motion, in `Model::motion_names` order.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    pub angles: JointAngles,
    pub ratios: Vec<f64>,
}

/// One time point: mean and the packed rows of the lower-triangular `L⁻¹`.
#[derive(Debug, Clone)]
struct Point {
    mean: [f64; 5],
    /// Row r holds columns 0..=r, at offset r (r + 1) / 2.
    linv: [f64; 15],
}

#[derive(Debug, Clone)]
struct Prepared {
    cubics: FingerCubics,
    points: Vec<Point>,
}

/// The blend estimator's motions (eq 12.3), in [`Model::motion_names`] order.
#[derive(Debug, Clone)]
struct PreparedBlend {
    /// `k / 2` of eq 12.4.
    half_power: f64,
    maps: Vec<[Linear; FINGERS]>,
    means: Vec<[[f64; 5]; N_POINTS]>,
}

/// A set of motions ready to estimate with: each covariance's Cholesky factor kept, and
/// the line methods' lines where the model has them.
#[derive(Debug, Clone)]
pub struct Model {
    names: Vec<String>,
    motions: Vec<Prepared>,
    /// From the grip motion's cubics ([`CorrelationModel::from_motion`]).
    correlation: Option<CorrelationModel>,
    object_shape: Option<ObjectShapeModel>,
    adaptive: Option<AdaptiveParams>,
    blend: Option<PreparedBlend>,
}

impl Model {
    /// A user model prepared for every estimator it supports.
    pub fn from_user_model(u: &UserModel) -> Result<Model, EstimationError> {
        let mut m = Model::new(&u.motions)?;
        if let Some(o) = &u.object_shape {
            o.validate()?;
            m.object_shape = Some(*o);
        }
        if let Some(a) = &u.adaptive {
            a.validate()?;
            m.adaptive = Some(*a);
        }
        if let Some(b) = &u.blend {
            b.validate(u.motions.keys())?;
            // Both maps are keyed by motion name, so they iterate in `names` order.
            m.blend = Some(PreparedBlend {
                half_power: b.power / 2.0,
                maps: b.motions.values().map(|bm| bm.map).collect(),
                means: b
                    .motions
                    .values()
                    .map(|bm| std::array::from_fn(|n| bm.means[n].into()))
                    .collect(),
            });
        }
        Ok(m)
    }

    /// The estimator a calibration's model is meant for: blend for a blend or enrolled
    /// calibration, adaptive for an adaptive one, else likelihood (the thesis's).
    pub fn default_estimator(&self) -> EstimatorKind {
        if self.blend.is_some() {
            EstimatorKind::Blend
        } else if self.adaptive.is_some() {
            EstimatorKind::Adaptive
        } else {
            EstimatorKind::Likelihood
        }
    }

    /// The adaptive parameters, in an adaptive calibration's model.
    pub fn adaptive(&self) -> Option<&AdaptiveParams> {
        self.adaptive.as_ref()
    }

    /// Whether `kind` can estimate with this model, and if not, why.
    pub fn supports(&self, kind: EstimatorKind) -> Result<(), EstimationError> {
        let missing = |reason: &str| {
            Err(EstimationError::Unavailable {
                estimator: kind.name().into(),
                reason: reason.into(),
            })
        };
        let has = match kind {
            EstimatorKind::Likelihood | EstimatorKind::Euclidean => return Ok(()),
            EstimatorKind::Correlation => self.correlation.is_some(),
            EstimatorKind::ObjectShape => self.object_shape.is_some(),
            EstimatorKind::Adaptive => self.adaptive.is_some(),
            EstimatorKind::Blend => self.blend.is_some(),
        };
        if has {
            return Ok(());
        }
        missing(match kind {
            EstimatorKind::Correlation => {
                "the model has no grip motion (\"standard\") to take the eq 2.1-2.2 lines from"
            }
            EstimatorKind::ObjectShape => {
                "its base persons were not recorded with the six basic grasps (eq 2.4)"
            }
            EstimatorKind::Blend => {
                "it is not a blend or enrolled calibration (mode \"blend\" or \"enrolled\")"
            }
            _ => "it is not an adaptive calibration (mode \"adaptive\")",
        })
    }

    /// The correlation method's lines, when the model has a grip motion.
    pub fn correlation(&self) -> Option<&CorrelationModel> {
        self.correlation.as_ref()
    }

    /// The object-shape lines for one object (eq 2.5), for [`Model::estimate_object_into`].
    pub fn object_lines(&self, object: &ObjectDims) -> Result<ObjectLines, EstimationError> {
        self.supports(EstimatorKind::ObjectShape)?;
        let o = self.object_shape.as_ref().ok_or(EstimationError::Invalid {
            detail: "object-shape model missing".into(),
        })?;
        Ok(ObjectLines {
            object: *object,
            pip: o.lines_for(object)?,
        })
    }

    /// eqs 2.1, 2.3 with an object's eq 2.4 lines; the ratios are left at zero.
    pub fn estimate_object_into(
        &self,
        s: &Sensors,
        lines: &ObjectLines,
        ratios: &mut [f64],
    ) -> Result<JointAngles, EstimationError> {
        self.check_frame(s, ratios)?;
        let o = self
            .object_shape
            .as_ref()
            .ok_or(EstimationError::Unavailable {
                estimator: EstimatorKind::ObjectShape.name().into(),
                reason: "the model has no object-shape lines".into(),
            })?;
        ratios.fill(0.0);
        Ok(angles_from_lines(&o.mcp, &lines.pip, s))
    }

    /// Prepares the motions (in name order). Refuses an empty set, a motion without
    /// [`N_POINTS`] points, invalid cubics, means beyond ±[`LIVE_SENSOR_LIMIT`], and a
    /// covariance that is not positive definite even after regularization.
    pub fn new(motions: &BTreeMap<String, MotionProfile>) -> Result<Model, EstimationError> {
        if motions.is_empty() {
            return Err(EstimationError::TooFewSamples {
                what: "motions in the model".into(),
                got: 0,
                need: 1,
            });
        }
        let mut names = Vec::with_capacity(motions.len());
        let mut prepared = Vec::with_capacity(motions.len());
        for (name, m) in motions {
            if m.points.len() != N_POINTS {
                return Err(EstimationError::Invalid {
                    detail: format!(
                        "motion {name:?} has {} sample points, expected {N_POINTS}",
                        m.points.len()
                    ),
                });
            }
            for (i, f) in m.cubics.fingers.iter().enumerate() {
                for c in f {
                    c.validate(&format!("motion {name:?} finger {} cubic", i + 1))?;
                }
            }
            let mut points = Vec::with_capacity(N_POINTS);
            for (n, p) in m.points.iter().enumerate() {
                for i in 0..FINGERS {
                    super::numeric::in_band(
                        || format!("motion {name:?} point {n} mean of sensor {}", i + 1),
                        p.mean[i],
                        (-LIVE_SENSOR_LIMIT, LIVE_SENSOR_LIMIT),
                    )?;
                }
                let singular = || EstimationError::SingularCovariance {
                    motion: name.clone(),
                    point: n,
                };
                let cov = regularize_covariance(&p.cov).ok_or_else(singular)?;
                let l = cov.cholesky().ok_or_else(singular)?.l();
                let linv = l
                    .solve_lower_triangular(&super::Covariance::identity())
                    .ok_or_else(singular)?;
                let mut packed = [0.0; 15];
                for r in 0..5 {
                    for c in 0..=r {
                        packed[r * (r + 1) / 2 + c] = linv[(r, c)];
                    }
                }
                if packed.iter().any(|v| !v.is_finite()) {
                    return Err(singular());
                }
                points.push(Point {
                    mean: p.mean.into(),
                    linv: packed,
                });
            }
            names.push(name.clone());
            prepared.push(Prepared {
                cubics: m.cubics.clone(),
                points,
            });
        }
        let correlation = motions
            .get(GRIP_MOTION)
            .and_then(|m| CorrelationModel::from_motion(m).ok());
        Ok(Model {
            names,
            motions: prepared,
            correlation,
            object_shape: None,
            adaptive: None,
            blend: None,
        })
    }

    pub fn motion_names(&self) -> &[String] {
        &self.names
    }

    /// `s` must be normalized and finite.
    pub fn estimate(&self, s: &Sensors, kind: EstimatorKind) -> Result<Estimate, EstimationError> {
        let mut ratios = vec![0.0; self.motions.len()];
        let angles = self.estimate_into(s, kind, &mut ratios)?;
        Ok(Estimate { angles, ratios })
    }

    /// As [`Model::estimate`], writing the ratios into `ratios` (one per motion, in
    /// [`Model::motion_names`] order) so the hot path does not allocate. Estimators
    /// without ratios leave them at zero. `ObjectShape` needs an object: use
    /// [`Model::object_lines`] and [`Model::estimate_object_into`].
    ///
    /// Each sensor value must be finite and within ±[`LIVE_SENSOR_LIMIT`].
    pub fn estimate_into(
        &self,
        s: &Sensors,
        kind: EstimatorKind,
        ratios: &mut [f64],
    ) -> Result<JointAngles, EstimationError> {
        self.check_frame(s, ratios)?;
        let sv: [f64; 5] = (*s).into();
        match kind {
            EstimatorKind::Likelihood => self.likelihood_ratios(&sv, ratios),
            EstimatorKind::Euclidean => self.euclidean_ratios(&sv, ratios),
            EstimatorKind::Correlation => {
                self.supports(kind)?;
                ratios.fill(0.0);
                let c = self.correlation.as_ref().ok_or(EstimationError::Invalid {
                    detail: "correlation lines missing".into(),
                })?;
                return Ok(c.estimate(s));
            }
            EstimatorKind::ObjectShape => {
                self.supports(kind)?;
                return Err(EstimationError::Invalid {
                    detail: "the object_shape estimator needs the object's dimensions".into(),
                });
            }
            EstimatorKind::Adaptive => {
                let a = self.adaptive.as_ref().ok_or(EstimationError::Unavailable {
                    estimator: kind.name().into(),
                    reason: "it is not an adaptive calibration (mode \"adaptive\")".into(),
                })?;
                // eq 10.5 places the frame among the motions (eq 10.6); the angles
                // come from the frame as read (eq 10.7).
                let mapped = a.map(s);
                let mv: [f64; 5] = mapped.into();
                self.tempered_ratios(&mv, a.temperature, ratios);
                return Ok(self.blend(s, ratios));
            }
            EstimatorKind::Blend => {
                self.supports(kind)?;
                let b = self.blend.as_ref().ok_or(EstimationError::Invalid {
                    detail: "blend parameters missing".into(),
                })?;
                inverse_distance_ratios(b.half_power, &b.means, &sv, ratios);
                return Ok(self.blend_mapped(b, s, ratios));
            }
        }
        Ok(self.blend(s, ratios))
    }

    /// Eq 12.6 (eq 2.13 for a model without blend parameters) with the ratios given
    /// rather than estimated: what the model's cubics say when the motion is known. An
    /// evaluation's bound on every choice of ratios, not an estimator.
    pub fn angles_for_ratios(
        &self,
        s: &Sensors,
        ratios: &[f64],
    ) -> Result<JointAngles, EstimationError> {
        self.check_frame(s, ratios)?;
        Ok(match &self.blend {
            Some(b) => self.blend_mapped(b, s, ratios),
            None => self.blend(s, ratios),
        })
    }

    /// A frame the estimators accept, and a ratio buffer of the model's size.
    fn check_frame(&self, s: &Sensors, ratios: &[f64]) -> Result<(), EstimationError> {
        if ratios.len() != self.motions.len() {
            return Err(EstimationError::Invalid {
                detail: format!(
                    "ratio buffer holds {} values, the model has {} motions",
                    ratios.len(),
                    self.motions.len()
                ),
            });
        }
        for i in 0..FINGERS {
            super::numeric::in_band(
                || format!("sensor {}", i + 1),
                s[i],
                (-LIVE_SENSOR_LIMIT, LIVE_SENSOR_LIMIT),
            )?;
        }
        Ok(())
    }

    /// eqs 2.14-2.16 in the log domain: `r_p = exp(-½ (d²_p - d²_min)) / Σ_q ...`,
    /// with `d²_p = min_n (S - μ_pn)ᵀ Σ_pn⁻¹ (S - μ_pn)` (so `L_p = max_n L_pn`).
    fn likelihood_ratios(&self, s: &[f64; 5], ratios: &mut [f64]) {
        self.tempered_ratios(s, 1.0, ratios)
    }

    /// eq 10.6: eqs 2.14-2.16 with every `d²` divided by the temperature `t` (1: the
    /// thesis's likelihood).
    fn tempered_ratios(&self, s: &[f64; 5], t: f64, ratios: &mut [f64]) {
        for (m, r) in self.motions.iter().zip(ratios.iter_mut()) {
            let mut best = f64::INFINITY;
            for p in &m.points {
                best = best.min(mahalanobis2(s, p, best));
            }
            *r = best;
        }
        let dmin = ratios.iter().copied().fold(f64::INFINITY, f64::min);
        let mut sum = 0.0;
        let k = -0.5 / t;
        for r in ratios.iter_mut() {
            *r = (k * (*r - dmin)).exp();
            sum += *r;
        }
        // sum >= 1: the nearest motion contributes exp(0).
        for r in ratios.iter_mut() {
            *r /= sum;
        }
    }

    /// eqs 2.7-2.9: `l_p = min_n |S - s_pn|` (2.7) over the sample means; the two
    /// nearest motions α, β get `r_α = l_β / (l_α + l_β)`, `r_β = l_α / (l_α + l_β)`,
    /// the others 0. Both distances zero (the frame sits on both): 0.5 each. A model of
    /// one motion gives it ratio 1. Ties are broken by motion name order.
    fn euclidean_ratios(&self, s: &[f64; 5], ratios: &mut [f64]) {
        for (m, r) in self.motions.iter().zip(ratios.iter_mut()) {
            let mut best = f64::INFINITY;
            for p in &m.points {
                let acc: f64 = s.iter().zip(&p.mean).map(|(a, b)| (a - b) * (a - b)).sum();
                best = best.min(acc);
            }
            *r = best.sqrt();
        }
        if ratios.len() == 1 {
            ratios[0] = 1.0;
            return;
        }
        let (mut a, mut b) = (usize::MAX, usize::MAX);
        for k in 0..ratios.len() {
            if a == usize::MAX || ratios[k] < ratios[a] {
                b = a;
                a = k;
            } else if b == usize::MAX || ratios[k] < ratios[b] {
                b = k;
            }
        }
        let (la, lb) = (ratios[a], ratios[b]);
        let (ra, rb) = if la + lb > 0.0 {
            (lb / (la + lb), la / (la + lb))
        } else {
            (0.5, 0.5)
        };
        ratios.fill(0.0);
        ratios[a] = ra;
        ratios[b] = rb;
    }

    /// eq 12.6: eq 2.13 with motion `p`'s cubics read at `M_p(S)`.
    fn blend_mapped(&self, b: &PreparedBlend, s: &Sensors, ratios: &[f64]) -> JointAngles {
        let mut out = JointAngles::zeros();
        for ((m, map), &r) in self.motions.iter().zip(&b.maps).zip(ratios) {
            if r == 0.0 {
                continue;
            }
            for i in 0..FINGERS {
                let x = map[i].eval(s[i]);
                let [pip, mcp] = &m.cubics.fingers[i];
                let t2 = pip.eval(x);
                let t3 = mcp.eval(x);
                out[(i, 0)] += r * (2.0 / 3.0) * t2;
                out[(i, 1)] += r * t2;
                out[(i, 2)] += r * t3;
            }
        }
        out
    }

    /// eq 2.13 generalized: `θ_ij = Σ_p r_p θ_pij`, with `θ_pi1 = (2/3) θ_pi2` (eq 2.10)
    /// and `θ_pi2`, `θ_pi3` the clamped cubics (eqs 2.11, 2.12).
    fn blend(&self, s: &Sensors, ratios: &[f64]) -> JointAngles {
        let mut out = JointAngles::zeros();
        for (m, &r) in self.motions.iter().zip(ratios) {
            if r == 0.0 {
                continue;
            }
            for i in 0..FINGERS {
                let [pip, mcp] = &m.cubics.fingers[i];
                let t2 = pip.eval(s[i]);
                let t3 = mcp.eval(s[i]);
                out[(i, 0)] += r * (2.0 / 3.0) * t2;
                out[(i, 1)] += r * t2;
                out[(i, 2)] += r * t3;
            }
        }
        out
    }
}

/// eqs 12.4-12.5: `r_p = Σ_n w_pn / Σ_q Σ_n w_qn`, `w_pn = (d²_pn + ε²)^(-k/2)` with
/// `d²_pn = |S - μ^u_pn|²`, each weight taken relative to the nearest point's so the
/// largest is 1 (the ratios are unchanged by the common factor).
/// Returns the nearest point `(p, n)` and its `d²` (without `ε²`).
fn inverse_distance_ratios(
    half_power: f64,
    means: &[[[f64; 5]; N_POINTS]],
    s: &[f64; 5],
    ratios: &mut [f64],
) -> (usize, usize, f64) {
    let e2 = super::blend::BLEND_EPSILON * super::blend::BLEND_EPSILON;
    let d2 = |p: &[f64; 5]| -> f64 {
        let mut acc = 0.0;
        for i in 0..5 {
            let v = s[i] - p[i];
            acc += v * v;
        }
        acc + e2
    };
    let mut nearest = (0, 0, f64::INFINITY);
    for (p, points) in means.iter().enumerate() {
        for (n, m) in points.iter().enumerate() {
            let d = d2(m);
            if d < nearest.2 {
                nearest = (p, n, d);
            }
        }
    }
    let mut total = 0.0;
    for (points, r) in means.iter().zip(ratios.iter_mut()) {
        let mut sum = 0.0;
        for m in points {
            let q = nearest.2 / d2(m);
            sum += if half_power == 2.0 {
                q * q
            } else {
                q.powf(half_power)
            };
        }
        *r = sum;
        total += sum;
    }
    // total >= 1: the nearest point contributes 1.
    for r in ratios.iter_mut() {
        *r /= total;
    }
    (nearest.0, nearest.1, nearest.2 - e2)
}

/// Online adaptation of a blend model's means within one stream (METHOD.md section
/// 14): bounded state, one copy of the means.
#[derive(Debug, Clone)]
pub struct OnlineMeans {
    prior: Vec<[[f64; 5]; N_POINTS]>,
    current: Vec<[[f64; 5]; N_POINTS]>,
}

/// eq 14.1's rate `η`.
pub const ONLINE_RATE: f64 = 0.05;
/// eq 14.1's gate `G`, degrees: a frame farther than this from every point (the user
/// doing something the model does not know) moves nothing.
pub const ONLINE_GATE_DEG: f64 = 15.0;
/// eq 14.2's forgetting `λ` per frame (a time constant of 1500 frames, 17 s at 87.5 Hz).
pub const ONLINE_FORGETTING: f64 = 1.0 / 1500.0;
/// eq 14.3's bound `R`, degrees: no mean moves farther than this from its prior.
pub const ONLINE_BOUND_DEG: f64 = 15.0;

impl Model {
    /// A fresh online state for this model's blend means; `None` without them.
    pub fn online_means(&self) -> Option<OnlineMeans> {
        let b = self.blend.as_ref()?;
        Some(OnlineMeans {
            prior: b.means.clone(),
            current: b.means.clone(),
        })
    }

    /// The blend estimator (eqs 12.4-12.6) on the state's means, which then adapt to
    /// the frame (eqs 14.1-14.3).
    pub fn estimate_online_into(
        &self,
        state: &mut OnlineMeans,
        s: &Sensors,
        ratios: &mut [f64],
    ) -> Result<JointAngles, EstimationError> {
        self.check_frame(s, ratios)?;
        self.supports(EstimatorKind::Blend)?;
        let b = self.blend.as_ref().ok_or(EstimationError::Invalid {
            detail: "blend parameters missing".into(),
        })?;
        if state.current.len() != b.means.len() {
            return Err(EstimationError::Invalid {
                detail: "the online state belongs to another model".into(),
            });
        }
        let sv: [f64; 5] = (*s).into();
        let (p, n, d2) = inverse_distance_ratios(b.half_power, &state.current, &sv, ratios);
        let angles = self.blend_mapped(b, s, ratios);
        // eq 14.2: every mean forgets toward its prior.
        for (cur, prior) in state.current.iter_mut().zip(&state.prior) {
            for (c, q) in cur.iter_mut().zip(prior) {
                for i in 0..5 {
                    c[i] += ONLINE_FORGETTING * (q[i] - c[i]);
                }
            }
        }
        // eq 14.1: the nearest point moves toward the frame, inside the gate.
        if d2 <= ONLINE_GATE_DEG * ONLINE_GATE_DEG {
            let c = &mut state.current[p][n];
            for i in 0..5 {
                c[i] += ONLINE_RATE * (sv[i] - c[i]);
            }
            // eq 14.3: held within R of the prior.
            let q = &state.prior[p][n];
            let off: f64 = (0..5).map(|i| (c[i] - q[i]).powi(2)).sum::<f64>().sqrt();
            if off > ONLINE_BOUND_DEG {
                let k = ONLINE_BOUND_DEG / off;
                for i in 0..5 {
                    c[i] = q[i] + k * (c[i] - q[i]);
                }
            }
        }
        Ok(angles)
    }
}

/// `|L⁻¹ (S - μ)|²`, stopping early once the partial sum reaches `bound` (the sum only
/// grows, so the caller's minimum is unaffected).
#[inline]
fn mahalanobis2(s: &[f64; 5], p: &Point, bound: f64) -> f64 {
    let v = [
        s[0] - p.mean[0],
        s[1] - p.mean[1],
        s[2] - p.mean[2],
        s[3] - p.mean[3],
        s[4] - p.mean[4],
    ];
    let l = &p.linv;
    let y0 = l[0] * v[0];
    let y1 = l[1] * v[0] + l[2] * v[1];
    let y2 = l[3] * v[0] + l[4] * v[1] + l[5] * v[2];
    let mut acc = y0 * y0 + y1 * y1 + y2 * y2;
    if acc >= bound {
        return acc;
    }
    let y3 = l[6] * v[0] + l[7] * v[1] + l[8] * v[2] + l[9] * v[3];
    let y4 = l[10] * v[0] + l[11] * v[1] + l[12] * v[2] + l[13] * v[3] + l[14] * v[4];
    acc += y3 * y3 + y4 * y4;
    acc
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::{Covariance, Cubic, PointStats};

    fn cubic(coeffs: [f64; 4]) -> Cubic {
        Cubic {
            coeffs,
            range: [-100.0, 100.0],
        }
    }

    /// A motion whose 25 points all sit at `mean` with covariance `var I`; PIP and MCP
    /// of every finger follow the given cubics.
    fn motion(mean: [f64; 5], var: f64, pip: [f64; 4], mcp: [f64; 4]) -> MotionProfile {
        MotionProfile {
            cubics: FingerCubics {
                fingers: [[cubic(pip), cubic(mcp)]; 5],
            },
            points: (0..N_POINTS)
                .map(|_| PointStats {
                    mean: Sensors::from(mean),
                    cov: Covariance::identity() * var,
                })
                .collect(),
            n_trials: 10,
        }
    }

    fn two() -> Model {
        let mut m = BTreeMap::new();
        m.insert(
            "a".to_string(),
            motion([0.0; 5], 1.0, [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 2.0, 0.0]),
        );
        m.insert(
            "b".to_string(),
            motion(
                [10.0, 0.0, 0.0, 0.0, 0.0],
                1.0,
                [0.0, 0.0, 0.0, 10.0],
                [0.0; 4],
            ),
        );
        Model::new(&m).unwrap()
    }

    const S: [f64; 5] = [4.0, 0.0, 0.0, 0.0, 0.0];

    #[test]
    fn euclidean_by_hand() {
        // l_a = 4, l_b = 6: r_a = 6/10, r_b = 4/10 (eqs 2.8, 2.9).
        let e = two()
            .estimate(&Sensors::from(S), EstimatorKind::Euclidean)
            .unwrap();
        assert!((e.ratios[0] - 0.6).abs() < 1e-12 && (e.ratios[1] - 0.4).abs() < 1e-12);
        // eq 2.13: PIP = 0.6 * 4 + 0.4 * 10 = 6.4, DIP = 2/3 of it, MCP = 0.6 * 8.
        assert!((e.angles[(0, 1)] - 6.4).abs() < 1e-12);
        assert!((e.angles[(0, 0)] - 6.4 * 2.0 / 3.0).abs() < 1e-12);
        assert!((e.angles[(0, 2)] - 4.8).abs() < 1e-12);
        // Finger 2 sensor is 0: PIP = 0.6 * 0 + 0.4 * 10.
        assert!((e.angles[(1, 1)] - 4.0).abs() < 1e-12);
    }

    #[test]
    fn likelihood_by_hand() {
        // d²_a = 16, d²_b = 36: r_a = 1 / (1 + e^-10) (eqs 2.14-2.16).
        let model = two();
        let e = model
            .estimate(&Sensors::from(S), EstimatorKind::Likelihood)
            .unwrap();
        let ra = 1.0 / (1.0 + (-10.0f64).exp());
        assert!((e.ratios[0] - ra).abs() < 1e-12);
        assert!((e.ratios[1] - (1.0 - ra)).abs() < 1e-12);
        assert_eq!(model.motion_names(), &["a".to_string(), "b".to_string()]);
        // Covariance 4 I on motion a: d²_a = 16 / 4 = 4, d²_b = 36 -> r_a = 1/(1+e^-16).
        let mut m = BTreeMap::new();
        m.insert("a".to_string(), motion([0.0; 5], 4.0, [0.0; 4], [0.0; 4]));
        m.insert(
            "b".to_string(),
            motion([10.0, 0.0, 0.0, 0.0, 0.0], 1.0, [0.0; 4], [0.0; 4]),
        );
        let e = Model::new(&m)
            .unwrap()
            .estimate(&Sensors::from(S), EstimatorKind::Likelihood)
            .unwrap();
        assert!((e.ratios[0] - 1.0 / (1.0 + (-16.0f64).exp())).abs() < 1e-12);
    }

    #[test]
    fn full_covariance_distance() {
        // Σ = [[2, 1], [1, 2]] on fingers 1, 2 (others 1): Σ⁻¹ = [[2, -1], [-1, 2]] / 3,
        // so v = (1, 1) has d² = (2 - 1 - 1 + 2) / 3 = 2/3, and v = (1, -1) has d² = 2.
        let mut m = motion([0.0; 5], 1.0, [0.0; 4], [0.0; 4]);
        for p in &mut m.points {
            p.cov[(0, 0)] = 2.0;
            p.cov[(1, 1)] = 2.0;
            p.cov[(0, 1)] = 1.0;
            p.cov[(1, 0)] = 1.0;
        }
        let mut map = BTreeMap::new();
        map.insert("a".to_string(), m);
        let model = Model::new(&map).unwrap();
        let pt = &model.motions[0].points[0];
        let d = mahalanobis2(&[1.0, 1.0, 0.0, 0.0, 0.0], pt, f64::INFINITY);
        assert!((d - 2.0 / 3.0).abs() < 1e-12, "{d}");
        let d = mahalanobis2(&[1.0, -1.0, 0.0, 0.0, 0.0], pt, f64::INFINITY);
        assert!((d - 2.0).abs() < 1e-12, "{d}");
    }

    #[test]
    fn nearest_two_of_three_and_ties() {
        let mut m = BTreeMap::new();
        m.insert("a".to_string(), motion([0.0; 5], 1.0, [0.0; 4], [0.0; 4]));
        m.insert("b".to_string(), motion([0.0; 5], 1.0, [0.0; 4], [0.0; 4]));
        m.insert("c".to_string(), motion([50.0; 5], 1.0, [0.0; 4], [0.0; 4]));
        let model = Model::new(&m).unwrap();
        // On both a and b: both distances zero -> 0.5 each, c gets 0.
        let e = model
            .estimate(&Sensors::zeros(), EstimatorKind::Euclidean)
            .unwrap();
        assert_eq!(e.ratios, vec![0.5, 0.5, 0.0]);
        // On c: l_c = 0 -> r_c = 1.
        let e = model
            .estimate(&Sensors::repeat(50.0), EstimatorKind::Euclidean)
            .unwrap();
        assert_eq!(e.ratios[2], 1.0);
        assert_eq!(e.ratios[0] + e.ratios[1], 0.0);
    }

    #[test]
    fn far_frames_stay_finite() {
        let model = two();
        for kind in [EstimatorKind::Likelihood, EstimatorKind::Euclidean] {
            let e = model
                .estimate(&Sensors::repeat(LIVE_SENSOR_LIMIT), kind)
                .unwrap();
            let sum: f64 = e.ratios.iter().sum();
            assert!((sum - 1.0).abs() < 1e-12);
            assert!(e.angles.iter().all(|v| v.is_finite()));
        }
        // Far from both, the nearer one (b) takes everything instead of 0/0.
        let e = model
            .estimate(
                &Sensors::new(5000.0, 0.0, 0.0, 0.0, 0.0),
                EstimatorKind::Likelihood,
            )
            .unwrap();
        assert_eq!(e.ratios, vec![0.0, 1.0]);
    }

    #[test]
    fn refuses_bad_frames_and_models() {
        let model = two();
        let e = model
            .estimate(
                &Sensors::new(0.0, f64::NAN, 0.0, 0.0, 0.0),
                EstimatorKind::Likelihood,
            )
            .unwrap_err();
        assert_eq!(e.to_string(), "sensor 2 is not a finite number");
        assert!(matches!(
            model.estimate(&Sensors::repeat(2e4), EstimatorKind::Euclidean),
            Err(EstimationError::OutOfRange { .. })
        ));
        assert!(matches!(
            model.estimate_into(&Sensors::zeros(), EstimatorKind::Euclidean, &mut [0.0; 3]),
            Err(EstimationError::Invalid { .. })
        ));
        assert!(Model::new(&BTreeMap::new()).is_err());
        let mut m = BTreeMap::new();
        let mut bad = motion([0.0; 5], 1.0, [0.0; 4], [0.0; 4]);
        bad.points[3].cov[(2, 2)] = f64::NAN;
        m.insert("a".to_string(), bad);
        assert_eq!(
            Model::new(&m).unwrap_err(),
            EstimationError::SingularCovariance {
                motion: "a".into(),
                point: 3
            }
        );
        let mut short = motion([0.0; 5], 1.0, [0.0; 4], [0.0; 4]);
        short.points.pop();
        m.insert("a".to_string(), short);
        assert!(matches!(
            Model::new(&m),
            Err(EstimationError::Invalid { .. })
        ));
    }

    #[test]
    fn estimator_names_and_ratios() {
        for k in EstimatorKind::ALL {
            let v = serde_json::to_value(k).unwrap();
            assert_eq!(v, k.name());
            let back: EstimatorKind = serde_json::from_value(v).unwrap();
            assert_eq!(back, k);
        }
        assert_eq!(EstimatorKind::default(), EstimatorKind::Likelihood);
        assert!(EstimatorKind::Euclidean.has_ratios());
        assert!(!EstimatorKind::Correlation.has_ratios());
        assert!(serde_json::from_str::<EstimatorKind>("\"objectshape\"").is_err());
    }

    #[test]
    fn line_methods_need_their_data() {
        // Motions "a", "b": no grip motion, no basic grasps.
        let model = two();
        for kind in [EstimatorKind::Correlation, EstimatorKind::ObjectShape] {
            let e = model
                .estimate_into(&Sensors::zeros(), kind, &mut [0.0; 2])
                .unwrap_err();
            assert!(matches!(e, EstimationError::Unavailable { .. }), "{e}");
            assert!(e.to_string().contains(kind.name()), "{e}");
        }
        let obj = ObjectDims {
            grip_width: 5.0,
            non_grip_width: 5.0,
            grip_depth: 5.0,
        };
        assert!(model.object_lines(&obj).is_err());
        // With a grip motion: correlation lines from its cubics, ratios left at zero.
        let mut m = BTreeMap::new();
        let mut grip = motion([0.0; 5], 1.0, [0.0, 0.0, 0.5, 1.0], [0.0, 0.0, 1.0, 0.0]);
        for (n, p) in grip.points.iter_mut().enumerate() {
            p.mean = Sensors::repeat(3.0 * n as f64);
        }
        m.insert("standard".to_string(), grip);
        let model = Model::new(&m).unwrap();
        model.supports(EstimatorKind::Correlation).unwrap();
        let mut ratios = [0.7];
        let a = model
            .estimate_into(
                &Sensors::repeat(20.0),
                EstimatorKind::Correlation,
                &mut ratios,
            )
            .unwrap();
        // MCP = S = 20, PIP = 0.5 MCP + 1 = 11, DIP = 22/3.
        assert!((a[(2, 2)] - 20.0).abs() < 1e-9);
        assert!((a[(2, 1)] - 11.0).abs() < 1e-9);
        assert!((a[(2, 0)] - 22.0 / 3.0).abs() < 1e-9);
        assert_eq!(ratios, [0.0]);
    }

    #[test]
    fn adaptive_ratios_on_the_mapped_frame_angles_on_the_frame_by_hand() {
        // Motions a (mean 0) and b (mean 10 on the thumb), unit covariances. The map
        // doubles the thumb's sensor: S = 2 reads as S' = 4, so d²_a = 16, d²_b = 36, and
        // at T = 2 r_a = 1 / (1 + e^(-(36 - 16) / 4)) (eqs 10.5, 10.7). The angles take
        // the frame as read (eq 10.8): PIP_a = S = 2, PIP_b = 10.
        let mut motions = BTreeMap::new();
        for (k, v) in two().names.iter().zip([
            motion([0.0; 5], 1.0, [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 2.0, 0.0]),
            motion(
                [10.0, 0.0, 0.0, 0.0, 0.0],
                1.0,
                [0.0, 0.0, 0.0, 10.0],
                [0.0; 4],
            ),
        ]) {
            motions.insert(k.clone(), v);
        }
        let mut map = [Linear::IDENTITY; 5];
        map[0].slope = 2.0;
        let user = UserModel {
            hand_size_cm: 18.0,
            base_persons: Vec::new(),
            extrapolated: false,
            motions,
            object_shape: None,
            adaptive: Some(AdaptiveParams {
                sensor_map: map,
                temperature: 2.0,
                bandwidth_cm: None,
            }),
            hand_size: None,
            blend: None,
            enrollment: None,
        };
        let model = Model::from_user_model(&user).unwrap();
        assert_eq!(model.default_estimator(), EstimatorKind::Adaptive);
        let e = model
            .estimate(
                &Sensors::new(2.0, 0.0, 0.0, 0.0, 0.0),
                EstimatorKind::Adaptive,
            )
            .unwrap();
        let ra = 1.0 / (1.0 + (-5.0f64).exp());
        assert!((e.ratios[0] - ra).abs() < 1e-12, "{:?}", e.ratios);
        assert!((e.angles[(0, 1)] - (ra * 2.0 + (1.0 - ra) * 10.0)).abs() < 1e-12);
        // At T = 1 with the identity map it is the thesis's likelihood exactly.
        let mut plain = user.clone();
        plain.adaptive = Some(AdaptiveParams {
            sensor_map: [Linear::IDENTITY; 5],
            temperature: 1.0,
            bandwidth_cm: None,
        });
        let m = Model::from_user_model(&plain).unwrap();
        let s = Sensors::new(4.0, 1.0, -2.0, 0.5, 3.0);
        assert_eq!(
            m.estimate(&s, EstimatorKind::Adaptive).unwrap(),
            m.estimate(&s, EstimatorKind::Likelihood).unwrap()
        );
        // A model without adaptive parameters refuses the estimator.
        assert!(matches!(
            two().estimate(&s, EstimatorKind::Adaptive),
            Err(EstimationError::Unavailable { .. })
        ));
    }

    #[test]
    fn singular_covariance_is_regularized() {
        // All-zero covariance (trials that agree exactly): floored at RIDGE_ABS.
        let mut m = BTreeMap::new();
        m.insert("a".to_string(), motion([0.0; 5], 0.0, [0.0; 4], [0.0; 4]));
        m.insert("b".to_string(), motion([1.0; 5], 0.0, [0.0; 4], [0.0; 4]));
        let model = Model::new(&m).unwrap();
        let pt = &model.motions[0].points[0];
        let d = mahalanobis2(&[0.01, 0.0, 0.0, 0.0, 0.0], pt, f64::INFINITY);
        assert!((d - 1e-4 / crate::estimation::profile::RIDGE_ABS).abs() < 1e-9);
        let e = model
            .estimate(&Sensors::repeat(0.6), EstimatorKind::Likelihood)
            .unwrap();
        assert!(e.ratios.iter().all(|r| r.is_finite()));
        assert_eq!(e.ratios, vec![0.0, 1.0]);
    }

    /// `two()` with blend parameters: identity maps, or finger 1 read at twice its value.
    fn two_blended(slope: f64) -> Model {
        let mut motions = BTreeMap::new();
        motions.insert(
            "a".to_string(),
            motion([0.0; 5], 1.0, [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 2.0, 0.0]),
        );
        motions.insert(
            "b".to_string(),
            motion(
                [10.0, 0.0, 0.0, 0.0, 0.0],
                1.0,
                [0.0, 0.0, 0.0, 10.0],
                [0.0; 4],
            ),
        );
        let mut map = [Linear::IDENTITY; 5];
        map[0].slope = slope;
        let blend = crate::estimation::BlendParams {
            rescale: crate::estimation::Rescale::FistRatio,
            power: 4.0,
            motions: motions
                .iter()
                .map(|(n, m)| {
                    let means = m
                        .points
                        .iter()
                        .map(|p| crate::estimation::blend::pull_back(&map, &p.mean))
                        .collect();
                    (n.clone(), crate::estimation::BlendMotion { map, means })
                })
                .collect(),
        };
        let user = UserModel {
            hand_size_cm: 18.0,
            base_persons: Vec::new(),
            extrapolated: false,
            motions,
            object_shape: None,
            adaptive: None,
            blend: Some(blend),
            enrollment: None,
            hand_size: None,
        };
        Model::from_user_model(&user).unwrap()
    }

    #[test]
    fn blend_weighs_every_point_by_inverse_distance_to_the_fourth() {
        let model = two_blended(1.0);
        assert_eq!(model.default_estimator(), EstimatorKind::Blend);
        let e = model
            .estimate(&Sensors::from(S), EstimatorKind::Blend)
            .unwrap();
        // d² = 16 to a's 25 points, 36 to b's: r_a = 16⁻² / (16⁻² + 36⁻²).
        let (wa, wb) = (1.0 / 256.0, 1.0 / 1296.0);
        let ra = wa / (wa + wb);
        assert!((e.ratios[0] - ra).abs() < 1e-6, "{:?}", e.ratios);
        assert!((e.ratios[0] + e.ratios[1] - 1.0).abs() < 1e-12);
        // PIP of finger 1: a's cubic is S, b's is 10; DIP is two thirds (eq 2.10).
        let pip = ra * 4.0 + (1.0 - ra) * 10.0;
        assert!((e.angles[(0, 1)] - pip).abs() < 1e-5);
        assert!((e.angles[(0, 0)] - pip * 2.0 / 3.0).abs() < 1e-5);
        // A frame exactly on a sample point takes (almost) all the weight, finitely.
        let on = model
            .estimate(
                &Sensors::new(10.0, 0.0, 0.0, 0.0, 0.0),
                EstimatorKind::Blend,
            )
            .unwrap();
        assert!(on.ratios[1] > 1.0 - 1e-12 && on.ratios.iter().all(|r| r.is_finite()));
        // Far from everything, still finite and summing to one.
        let far = model
            .estimate(&Sensors::repeat(9_999.0), EstimatorKind::Blend)
            .unwrap();
        assert!((far.ratios.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(far.angles.iter().all(|a| a.is_finite()));
        // Without blend parameters the estimator is unavailable.
        assert!(matches!(
            two().estimate(&Sensors::from(S), EstimatorKind::Blend),
            Err(EstimationError::Unavailable { .. })
        ));
    }

    #[test]
    fn blend_reads_the_cubics_at_the_rescaled_frame_and_the_means_in_the_users_space() {
        // Finger 1 rescaled by 2: the user's 2 is the model's 4.
        let model = two_blended(2.0);
        let half = Sensors::new(2.0, 0.0, 0.0, 0.0, 0.0);
        let e = model.estimate(&half, EstimatorKind::Blend).unwrap();
        // b's means pulled back to 5 (eq 12.3): d² = 4 to a, 9 to b.
        let (wa, wb) = (1.0 / 16.0, 1.0 / 81.0);
        assert!(
            (e.ratios[0] - wa / (wa + wb)).abs() < 1e-6,
            "{:?}",
            e.ratios
        );
        // Cubic input: a's PIP of finger 1 is the rescaled value, 4.
        let ra = e.ratios[0];
        assert!((e.angles[(0, 1)] - (ra * 4.0 + (1.0 - ra) * 10.0)).abs() < 1e-9);
        // The same cubics with the ratios given: the estimate's ratios give its angles,
        // and a's alone gives a's cubic at the rescaled frame.
        assert_eq!(model.angles_for_ratios(&half, &e.ratios).unwrap(), e.angles);
        let a = model.angles_for_ratios(&half, &[1.0, 0.0]).unwrap();
        assert_eq!(a[(0, 1)], 4.0);
        assert_eq!(a[(0, 2)], 8.0);
        assert!(model.angles_for_ratios(&half, &[1.0]).is_err());
    }
}
