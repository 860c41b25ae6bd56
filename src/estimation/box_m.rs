//! Box's M test of equal covariances (eqs 3.13-3.16).
//!
//! For two groups with sample covariances `S_A`, `S_B` over `n_A`, `n_B` trials and
//! `q = 5` variables, `χ² = b (-2 ln V)` follows a chi-square distribution with
//! `q (q + 1) / 2 = 15` degrees of freedom under equal covariances. The p-value comes
//! from `statrs`. The correction `b` (eq 3.15) is positive only with enough trials, so
//! each group needs at least `q + 1 = 6` (fewer also make the sample covariance
//! singular).
use super::{BasePerson, Covariance, EstimationError};
use serde::{Deserialize, Serialize};
use statrs::distribution::{ChiSquared, ContinuousCDF};
use std::collections::BTreeMap;

/// Variables: the five sensors.
pub const Q: usize = 5;
/// Degrees of freedom `q (q + 1) / 2`.
pub const DF: u32 = (Q * (Q + 1) / 2) as u32;
/// The level the thesis rejects equality at (the test is sensitive to non-normality).
pub const THESIS_ALPHA: f64 = 0.001;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoxMResult {
    /// `-2 ln V` (eq 3.14).
    pub m: f64,
    /// Correction `b` (eq 3.15).
    pub b: f64,
    pub chi2: f64,
    pub df: u32,
    pub p_value: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotionCovarianceTest {
    pub points: Vec<BoxMResult>,
    /// Points whose equality is rejected at `alpha`.
    pub rejected: usize,
    /// True when no point is rejected.
    pub equal: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CovarianceTest {
    pub alpha: f64,
    pub critical_value: f64,
    pub motions: BTreeMap<String, MotionCovarianceTest>,
}

fn chi_squared() -> ChiSquared {
    // 15 > 0 always constructs.
    ChiSquared::new(DF as f64).expect("chi-square with positive degrees of freedom")
}

/// The upper-`alpha` critical value of chi-square with 15 degrees of freedom.
pub fn critical_value(alpha: f64) -> Result<f64, EstimationError> {
    if !(alpha > 0.0 && alpha < 1.0) {
        return Err(EstimationError::OutOfRange {
            what: "alpha".into(),
            value: alpha,
            min: 0.0,
            max: 1.0,
        });
    }
    Ok(chi_squared().inverse_cdf(1.0 - alpha))
}

/// `ln |S|` through the Cholesky factor; `None` when `S` is not positive definite.
fn ln_det(s: &Covariance) -> Option<f64> {
    let l = s.cholesky()?.l();
    let v = 2.0 * (0..Q).map(|i| l[(i, i)].ln()).sum::<f64>();
    v.is_finite().then_some(v)
}

pub fn box_m(
    s_a: &Covariance,
    n_a: usize,
    s_b: &Covariance,
    n_b: usize,
) -> Result<BoxMResult, EstimationError> {
    for (what, n) in [("A", n_a), ("B", n_b)] {
        if n < Q + 1 {
            return Err(EstimationError::TooFewSamples {
                what: format!("Box's M: trials of group {what}"),
                got: n,
                need: Q + 1,
            });
        }
    }
    for (what, s) in [("A", s_a), ("B", s_b)] {
        if s.iter().any(|v| !v.is_finite()) {
            return Err(EstimationError::NotFinite {
                what: format!("Box's M: covariance of group {what}"),
            });
        }
    }
    let (na, nb) = (n_a as f64, n_b as f64);
    // eq 3.13: pooled covariance.
    let s_ab = (s_a * (na - 1.0) + s_b * (nb - 1.0)) / (na + nb - 2.0);
    let not_pd = |what: &str| EstimationError::Invalid {
        detail: format!("Box's M: covariance {what} is not positive definite"),
    };
    let (la, lb, lab) = (
        ln_det(s_a).ok_or_else(|| not_pd("of group A"))?,
        ln_det(s_b).ok_or_else(|| not_pd("of group B"))?,
        ln_det(&s_ab).ok_or_else(|| not_pd("pooled"))?,
    );
    // eq 3.14
    let m = (na + nb - 2.0) * lab - (na - 1.0) * la - (nb - 1.0) * lb;
    // eq 3.15
    let q = Q as f64;
    let b = 1.0
        - (1.0 / (na - 1.0) + 1.0 / (nb - 1.0) - 1.0 / (na + nb - 2.0))
            * (2.0 * q * q + 3.0 * q - 1.0)
            / (6.0 * (q + 1.0));
    // eq 3.16; -2 ln V >= 0 in exact arithmetic (ln det is concave), rounding may dip below.
    let chi2 = (b * m).max(0.0);
    let p_value = chi_squared().sf(chi2);
    Ok(BoxMResult {
        m,
        b,
        chi2,
        df: DF,
        p_value,
    })
}

/// Box's M per motion and time point between two base persons, over the motions they
/// share (motions only one of them has are not tested; none shared is an error).
/// A point is rejected when `χ² >= χ²(alpha)`, as the thesis decides.
pub fn covariance_test(
    a: &BasePerson,
    b: &BasePerson,
    alpha: f64,
) -> Result<CovarianceTest, EstimationError> {
    let critical = critical_value(alpha)?;
    let mut motions = BTreeMap::new();
    for (name, ma) in &a.motions {
        let Some(mb) = b.motions.get(name) else {
            continue;
        };
        if ma.points.len() != mb.points.len() {
            return Err(EstimationError::Invalid {
                detail: format!(
                    "motion {name:?}: {} and {} sample points",
                    ma.points.len(),
                    mb.points.len()
                ),
            });
        }
        let mut points = Vec::with_capacity(ma.points.len());
        for (n, (pa, pb)) in ma.points.iter().zip(&mb.points).enumerate() {
            let r = box_m(&pa.cov, ma.n_trials, &pb.cov, mb.n_trials).map_err(|e| match e {
                EstimationError::Invalid { .. } => EstimationError::SingularCovariance {
                    motion: name.clone(),
                    point: n,
                },
                EstimationError::TooFewSamples { what, got, need } => {
                    EstimationError::TooFewSamples {
                        what: format!("motion {name:?}: {what}"),
                        got,
                        need,
                    }
                }
                other => other,
            })?;
            points.push(r);
        }
        let rejected = points.iter().filter(|r| r.chi2 >= critical).count();
        motions.insert(
            name.clone(),
            MotionCovarianceTest {
                points,
                rejected,
                equal: rejected == 0,
            },
        );
    }
    if motions.is_empty() {
        return Err(EstimationError::MotionMismatch {
            detail: format!("{:?} and {:?} share no motion", a.name, b.name),
        });
    }
    Ok(CovarianceTest {
        alpha,
        critical_value: critical,
        motions,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_statistic() {
        // S_A = 2I, S_B = I, n = 10 each: S_AB = 1.5 I (eq 3.13),
        // -2 ln V = 18 * 5 ln 1.5 - 9 * 5 ln 2 (eq 3.14),
        // b = 1 - (1/9 + 1/9 - 1/18) * 64 / 36 = 1 - 16/54 (eq 3.15).
        let r = box_m(
            &(Covariance::identity() * 2.0),
            10,
            &Covariance::identity(),
            10,
        )
        .unwrap();
        let m = 90.0 * 1.5f64.ln() - 45.0 * 2.0f64.ln();
        assert!((r.m - m).abs() < 1e-12);
        assert!((r.b - (1.0 - 16.0 / 54.0)).abs() < 1e-12);
        assert!((r.chi2 - r.b * m).abs() < 1e-12);
        assert_eq!(r.df, 15);
        let want_p = chi_squared().sf(r.b * m);
        assert!((r.p_value - want_p).abs() < 1e-15);
        // Identical covariances: statistic 0, p-value 1.
        let c = Covariance::from_fn(|i, j| if i == j { 2.0 } else { 0.3 });
        let r = box_m(&c, 12, &c, 8).unwrap();
        assert!(r.chi2.abs() < 1e-9 && (r.p_value - 1.0).abs() < 1e-9);
    }

    #[test]
    fn refuses_small_groups_and_singular_matrices() {
        let i = Covariance::identity();
        assert!(matches!(
            box_m(&i, 5, &i, 10),
            Err(EstimationError::TooFewSamples { need: 6, .. })
        ));
        assert!(matches!(
            box_m(&Covariance::zeros(), 10, &i, 10),
            Err(EstimationError::Invalid { .. })
        ));
        let mut nan = i;
        nan[(1, 1)] = f64::NAN;
        assert!(matches!(
            box_m(&i, 10, &nan, 10),
            Err(EstimationError::NotFinite { .. })
        ));
    }
}
