//! The Euclidean (eqs 2.7-2.13) and likelihood (eqs 2.14-2.16) estimators over a
//! prepared model whose covariances are factorized once.
//!
//! [`Model::new`] regularizes every covariance ([`regularize_covariance`]), factorizes it
//! `Σ = L Lᵀ` (Cholesky) and keeps `L⁻¹`, so the squared Mahalanobis distance of a frame
//! is `d² = |L⁻¹ (S - μ)|²`: 15 multiply-adds per point, no allocation. The likelihood
//! ratios are computed in the log domain as `softmax(-½ d²_min)`, which never divides
//! zero by zero however far the frame is from every motion.
use super::numeric::LIVE_SENSOR_LIMIT;
use super::profile::regularize_covariance;
use super::{
    EstimationError, FINGERS, FingerCubics, JointAngles, MotionProfile, N_POINTS, Sensors,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EstimatorKind {
    #[default]
    Likelihood,
    Euclidean,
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

/// A set of motions ready to estimate with: each covariance's Cholesky factor kept.
#[derive(Debug, Clone)]
pub struct Model {
    names: Vec<String>,
    motions: Vec<Prepared>,
}

impl Model {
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
        Ok(Model {
            names,
            motions: prepared,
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
    /// [`Model::motion_names`] order) so the hot path does not allocate.
    ///
    /// Each sensor value must be finite and within ±[`LIVE_SENSOR_LIMIT`].
    pub fn estimate_into(
        &self,
        s: &Sensors,
        kind: EstimatorKind,
        ratios: &mut [f64],
    ) -> Result<JointAngles, EstimationError> {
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
        let sv: [f64; 5] = (*s).into();
        match kind {
            EstimatorKind::Likelihood => self.likelihood_ratios(&sv, ratios),
            EstimatorKind::Euclidean => self.euclidean_ratios(&sv, ratios),
        }
        Ok(self.blend(s, ratios))
    }

    /// eqs 2.14-2.16 in the log domain: `r_p = exp(-½ (d²_p - d²_min)) / Σ_q ...`,
    /// with `d²_p = min_n (S - μ_pn)ᵀ Σ_pn⁻¹ (S - μ_pn)` (so `L_p = max_n L_pn`).
    fn likelihood_ratios(&self, s: &[f64; 5], ratios: &mut [f64]) {
        for (m, r) in self.motions.iter().zip(ratios.iter_mut()) {
            let mut best = f64::INFINITY;
            for p in &m.points {
                best = best.min(mahalanobis2(s, p, best));
            }
            *r = best;
        }
        let dmin = ratios.iter().copied().fold(f64::INFINITY, f64::min);
        let mut sum = 0.0;
        for r in ratios.iter_mut() {
            *r = (-0.5 * (*r - dmin)).exp();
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
}
