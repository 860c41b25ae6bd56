//! The methods an experiment compares, by name, and each one calibrated for one user as
//! a [`TrialEstimator`] that turns the frames of one trial into joint angles.
use crate::estimation::{
    EstimationError, EstimatorKind, EstimatorState, JointAngles, Model, ObjectDims, ObjectLines,
    OnlineMeans, Sensors,
};
use serde::Serialize;

/// Every method `handfit eval` scores. Serialized in snake_case; maps keyed by it are
/// in this order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// The thesis's system 1: hand size from the fist, two base persons interpolated
    /// (eqs 3.1, 3.5-3.9, 3.17).
    Personalized,
    /// The thesis's system 2: the base person nearest the male average, unchanged.
    Fixed,
    /// The per-finger linear curl of open-source glove drivers.
    Curl,
    /// A model fitted on the user's own reference-glove recording (other trials than
    /// the tested ones): the limit a method calibrated from a fist can approach.
    Own,
    /// The correlation method (eqs 2.1-2.3) on the personalized model's grip motion.
    Correlation,
    /// The object-shape method (eqs 2.4-2.5) on the personalized model's basic grasps,
    /// for motions that grasp a known object.
    ObjectShape,
    /// The adaptive calibration (METHOD.md section 10) with its estimator.
    Adaptive,
    /// The blend calibration (METHOD.md section 12) on the interpolated model (eqs
    /// 3.5-3.9) without a rescale.
    Blend,
    /// ... with the per-finger fist ratio (eq 12.2).
    BlendFistRatio,
    /// ... with eq 10.5's open-to-fist map (eq 12.2).
    BlendOpenFist,
    /// The blend calibration on the kernel-mixed model (eqs 10.2, 10.3) without a
    /// rescale.
    BlendMixed,
    /// ... with the fist ratio.
    BlendMixedFistRatio,
    /// ... with the open-to-fist map.
    BlendMixedOpenFist,
    /// The default blend calibration made for the user's measured hand length (to the
    /// half centimetre a ruler gives) instead of eq 3.1's estimate.
    BlendMeasured,
    /// The default blend calibration enrolled with one sensor-only trial of each
    /// representative motion (METHOD.md section 13), as the server enrolls.
    Enrolled,
    /// As `Enrolled`, with each motion's map refitted (eq 13.3) as well.
    EnrolledRefit,
    /// As `Enrolled`, with one gain per finger refitted (eq 13.5).
    EnrolledGain,
    /// As `Enrolled`, with the trials' means shrunk toward the prior's (eq 13.6).
    EnrolledShrunk,
    /// As `Enrolled`, with eqs 13.5 and 13.6.
    EnrolledGainShrunk,
    /// The default blend calibration with online adaptation of its means (METHOD.md
    /// section 14), one state carried through all of a user's trials as one session.
    Online,
    /// The default blend calibration's cubics with the motion performed given (ratio 1),
    /// for the model's motions; the blend for others. What exactly right ratios give:
    /// the reference for every adaptation of the means alone (eqs 13.2, 13.6, section
    /// 14), which changes the ratios and not the cubics. Not an estimator.
    MotionKnown,
}

impl Method {
    /// Every method, in table order.
    pub const ALL: [Method; 21] = [
        Method::Personalized,
        Method::Fixed,
        Method::Curl,
        Method::Own,
        Method::Correlation,
        Method::ObjectShape,
        Method::Adaptive,
        Method::Blend,
        Method::BlendFistRatio,
        Method::BlendOpenFist,
        Method::BlendMixed,
        Method::BlendMixedFistRatio,
        Method::BlendMixedOpenFist,
        Method::BlendMeasured,
        Method::Enrolled,
        Method::EnrolledRefit,
        Method::EnrolledGain,
        Method::EnrolledShrunk,
        Method::EnrolledGainShrunk,
        Method::Online,
        Method::MotionKnown,
    ];

    /// The name printed in tables.
    pub fn label(self) -> &'static str {
        match self {
            Method::Personalized => "personalized",
            Method::Fixed => "fixed",
            Method::Curl => "curl",
            Method::Own => "own",
            Method::Correlation => "correlation",
            Method::ObjectShape => "object_shape",
            Method::Adaptive => "adaptive",
            Method::Blend => "blend",
            Method::BlendFistRatio => "blend_fist_ratio",
            Method::BlendOpenFist => "blend_open_fist",
            Method::BlendMixed => "blend_mixed",
            Method::BlendMixedFistRatio => "blend_mixed_fist_ratio",
            Method::BlendMixedOpenFist => "blend_mixed_open_fist",
            Method::BlendMeasured => "blend_measured",
            Method::Enrolled => "enrolled",
            Method::EnrolledRefit => "enrolled_refit",
            Method::EnrolledGain => "enrolled_gain",
            Method::EnrolledShrunk => "enrolled_shrunk",
            Method::EnrolledGainShrunk => "enrolled_gain_shrunk",
            Method::Online => "online",
            Method::MotionKnown => "motion_known",
        }
    }

    /// A longer name for the summary table.
    pub fn description(self) -> &'static str {
        match self {
            Method::Personalized => "personalized",
            Method::Fixed => "fixed (system 2)",
            Method::Curl => "linear curl baseline",
            Method::Own => "own recording (limit)",
            Method::Correlation => "correlation (eq 2.1-2.3)",
            Method::ObjectShape => "object shape (eq 2.4-2.5)",
            Method::Adaptive => "adaptive (section 10)",
            Method::Blend => "blend, no rescale (section 12)",
            Method::BlendFistRatio => "blend, fist ratio (eq 12.2)",
            Method::BlendOpenFist => "blend, open-fist map (eq 12.2)",
            Method::BlendMixed => "blend on mixed, no rescale",
            Method::BlendMixedFistRatio => "blend on mixed, fist ratio",
            Method::BlendMixedOpenFist => "blend on mixed, open-fist map",
            Method::BlendMeasured => "default blend, measured hand length",
            Method::Enrolled => "enrolled, 1 trial per motion (section 13)",
            Method::EnrolledRefit => "enrolled, maps refitted (eq 13.3)",
            Method::EnrolledGain => "enrolled, finger gains refitted (eq 13.5)",
            Method::EnrolledShrunk => "enrolled, means shrunk (eq 13.6)",
            Method::EnrolledGainShrunk => "enrolled, eqs 13.5 and 13.6",
            Method::Online => "default blend, online means (section 14)",
            Method::MotionKnown => "default blend's cubics, motion given (a reference)",
        }
    }
}

/// One method calibrated for one user.
pub trait TrialEstimator {
    /// Ratios it reports per frame, one per representative motion; 0 when it has none.
    fn n_ratios(&self) -> usize {
        0
    }

    /// Called before each trial (by its index among the motion's trials), with the
    /// object held when the motion grasps one. `Ok(false)`: the method does not apply
    /// to this motion.
    fn begin_trial(
        &mut self,
        trial: usize,
        object: Option<&ObjectDims>,
    ) -> Result<bool, EstimationError> {
        let _ = (trial, object);
        Ok(true)
    }

    /// Called before a motion's trials with its name (what a bound may be told).
    fn begin_motion(&mut self, motion: &str) {
        let _ = motion;
    }

    /// One frame of normalized sensors; `t_s` is its time in seconds when known.
    fn estimate(
        &mut self,
        s: &Sensors,
        t_s: Option<f64>,
        ratios: &mut [f64],
    ) -> Result<JointAngles, EstimationError>;
}

/// A prepared model with one of the representative-motion estimators.
pub struct MotionModel {
    pub model: Model,
    pub kind: EstimatorKind,
}

impl TrialEstimator for MotionModel {
    fn n_ratios(&self) -> usize {
        self.model.motion_names().len()
    }

    fn estimate(
        &mut self,
        s: &Sensors,
        _t_s: Option<f64>,
        ratios: &mut [f64],
    ) -> Result<JointAngles, EstimationError> {
        self.model.estimate_into(s, self.kind, ratios)
    }
}

/// A stream through an [`EstimatorState`] (the adaptive estimator's smoothing), one
/// sequence per trial: each trial was recorded apart, so each starts afresh.
pub struct Stream {
    pub model: Model,
    pub state: EstimatorState,
}

impl TrialEstimator for Stream {
    fn n_ratios(&self) -> usize {
        self.model.motion_names().len()
    }

    fn begin_trial(&mut self, _: usize, _: Option<&ObjectDims>) -> Result<bool, EstimationError> {
        self.state.reset();
        Ok(true)
    }

    fn estimate(
        &mut self,
        s: &Sensors,
        t_s: Option<f64>,
        ratios: &mut [f64],
    ) -> Result<JointAngles, EstimationError> {
        self.state.estimate_into(&self.model, s, t_s, ratios)
    }
}

/// The blend estimator with online adaptation (METHOD.md section 14): the state is
/// never reset between trials, so one user's trials are one long session, its motions
/// in turn (the bottle, no representative motion, among them).
pub struct Online {
    pub model: Model,
    pub state: OnlineMeans,
}

impl TrialEstimator for Online {
    fn n_ratios(&self) -> usize {
        self.model.motion_names().len()
    }

    fn estimate(
        &mut self,
        s: &Sensors,
        _t_s: Option<f64>,
        ratios: &mut [f64],
    ) -> Result<JointAngles, EstimationError> {
        self.model.estimate_online_into(&mut self.state, s, ratios)
    }
}

/// [`Method::MotionKnown`]: the model's cubics at the performed motion's ratio 1; the
/// blend for a motion the model does not hold.
pub struct MotionKnown {
    pub model: Model,
    given: Option<Vec<f64>>,
}

impl MotionKnown {
    pub fn new(model: Model) -> MotionKnown {
        MotionKnown { model, given: None }
    }
}

impl TrialEstimator for MotionKnown {
    fn n_ratios(&self) -> usize {
        self.model.motion_names().len()
    }

    fn begin_motion(&mut self, motion: &str) {
        let names = self.model.motion_names();
        self.given = names.iter().position(|n| n == motion).map(|p| {
            let mut r = vec![0.0; names.len()];
            r[p] = 1.0;
            r
        });
    }

    fn estimate(
        &mut self,
        s: &Sensors,
        _t_s: Option<f64>,
        ratios: &mut [f64],
    ) -> Result<JointAngles, EstimationError> {
        match &self.given {
            Some(r) => {
                ratios.copy_from_slice(r);
                self.model.angles_for_ratios(s, r)
            }
            None => self.model.estimate_into(s, EstimatorKind::Blend, ratios),
        }
    }
}

/// Models fitted on a user's own recording: fold `k` scores the trials whose index is
/// `k` modulo the number of folds, and was fitted without them.
pub struct OwnModel {
    pub folds: Vec<Model>,
    pub kind: EstimatorKind,
    current: usize,
}

impl OwnModel {
    pub fn new(folds: Vec<Model>, kind: EstimatorKind) -> OwnModel {
        OwnModel {
            folds,
            kind,
            current: 0,
        }
    }
}

impl TrialEstimator for OwnModel {
    fn n_ratios(&self) -> usize {
        self.folds.first().map_or(0, |m| m.motion_names().len())
    }

    fn begin_trial(
        &mut self,
        trial: usize,
        _: Option<&ObjectDims>,
    ) -> Result<bool, EstimationError> {
        self.current = trial % self.folds.len().max(1);
        Ok(!self.folds.is_empty())
    }

    fn estimate(
        &mut self,
        s: &Sensors,
        _t_s: Option<f64>,
        ratios: &mut [f64],
    ) -> Result<JointAngles, EstimationError> {
        self.folds[self.current].estimate_into(s, self.kind, ratios)
    }
}

/// The correlation method (eqs 2.1-2.3), or the object-shape method (eqs 2.4-2.5) for
/// the object of each trial, on a prepared model.
pub struct LineMethod {
    model: Model,
    kind: EstimatorKind,
    object: Option<ObjectLines>,
    scratch: Vec<f64>,
}

impl LineMethod {
    /// `None` when the model lacks what the method needs.
    pub fn new(model: Model, kind: EstimatorKind) -> Option<LineMethod> {
        model.supports(kind).ok()?;
        let scratch = vec![0.0; model.motion_names().len()];
        Some(LineMethod {
            model,
            kind,
            object: None,
            scratch,
        })
    }
}

impl TrialEstimator for LineMethod {
    fn begin_trial(
        &mut self,
        _: usize,
        object: Option<&ObjectDims>,
    ) -> Result<bool, EstimationError> {
        if self.kind != EstimatorKind::ObjectShape {
            return Ok(true);
        }
        match object {
            Some(o) => {
                self.object = Some(self.model.object_lines(o)?);
                Ok(true)
            }
            None => Ok(false),
        }
    }

    fn estimate(
        &mut self,
        s: &Sensors,
        _t_s: Option<f64>,
        _ratios: &mut [f64],
    ) -> Result<JointAngles, EstimationError> {
        match &self.object {
            Some(lines) if self.kind == EstimatorKind::ObjectShape => {
                self.model.estimate_object_into(s, lines, &mut self.scratch)
            }
            _ => self.model.estimate_into(s, self.kind, &mut self.scratch),
        }
    }
}

/// The per-finger linear "curl" of open-source glove drivers: each finger's sensor value
/// between its open-hand and fist values gives a curl fraction in [0, 1], and each joint
/// angle is that fraction of the joint's fist angle.
pub struct Curl {
    open: Sensors,
    fist: Sensors,
    fist_angles: JointAngles,
}

impl Curl {
    pub fn new(open: Sensors, fist: Sensors, fist_angles: JointAngles) -> Curl {
        Curl {
            open,
            fist,
            fist_angles,
        }
    }

    pub fn angles(&self, s: &Sensors) -> JointAngles {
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

impl TrialEstimator for Curl {
    fn estimate(
        &mut self,
        s: &Sensors,
        _t_s: Option<f64>,
        _ratios: &mut [f64],
    ) -> Result<JointAngles, EstimationError> {
        Ok(self.angles(s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curl_is_a_clamped_fraction_of_the_fist_posture() {
        let fist_angles = JointAngles::from_fn(|i, j| 10.0 * (i + 1) as f64 + j as f64);
        let open = Sensors::repeat(10.0);
        let mut fist = Sensors::repeat(110.0);
        fist[4] = 10.0; // no span: reported straight
        let curl = Curl::new(open, fist, fist_angles);
        let a = curl.angles(&Sensors::new(60.0, 10.0, 200.0, -5.0, 80.0));
        assert_eq!(a.row(0), (fist_angles.row(0) * 0.5));
        assert_eq!(a.row(1), fist_angles.row(1) * 0.0);
        assert_eq!(a.row(2), fist_angles.row(2));
        assert_eq!(a.row(3), fist_angles.row(3) * 0.0);
        assert_eq!(a.row(4), fist_angles.row(4) * 0.0);
    }

    #[test]
    fn methods_serialize_in_snake_case_and_order() {
        let names: Vec<String> = Method::ALL
            .iter()
            .map(|m| {
                serde_json::to_value(m)
                    .unwrap()
                    .as_str()
                    .unwrap()
                    .to_string()
            })
            .collect();
        assert_eq!(
            names,
            [
                "personalized",
                "fixed",
                "curl",
                "own",
                "correlation",
                "object_shape",
                "adaptive",
                "blend",
                "blend_fist_ratio",
                "blend_open_fist",
                "blend_mixed",
                "blend_mixed_fist_ratio",
                "blend_mixed_open_fist",
                "blend_measured",
                "enrolled",
                "enrolled_refit",
                "enrolled_gain",
                "enrolled_shrunk",
                "enrolled_gain_shrunk",
                "online",
                "motion_known"
            ]
        );
        for m in Method::ALL {
            assert_eq!(serde_json::to_value(m).unwrap(), m.label());
        }
        assert!(Method::Personalized < Method::Curl);
    }
}
