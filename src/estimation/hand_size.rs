//! The hand-size model `h = a S_total + b` (eq 3.1).
//!
//! A clenched fist is the one posture every user can make unambiguously, and it gives
//! each hand's largest sensor values; their total predicts hand size linearly. `a`, `b`
//! are fitted by least squares over the base persons' fists.
use super::EstimationError;
use super::numeric::{HAND_SIZE_BAND, fit_line, in_band};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HandSizePoint {
    pub fist_total: f64,
    pub hand_size_cm: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HandSizeModel {
    pub a: f64,
    pub b: f64,
    pub r2: f64,
    pub points: Vec<HandSizePoint>,
}

impl HandSizeModel {
    /// Least squares over `points` (eq 3.1). Needs at least two points with different
    /// fist totals (else the slope is undetermined); hand sizes must lie in [10, 30] cm.
    /// With exactly two points the line passes through both and R² is 1.
    pub fn fit(points: Vec<HandSizePoint>) -> Result<HandSizeModel, EstimationError> {
        if points.len() < 2 {
            return Err(EstimationError::TooFewSamples {
                what: "hand-size points".into(),
                got: points.len(),
                need: 2,
            });
        }
        for (k, p) in points.iter().enumerate() {
            super::numeric::finite(|| format!("hand-size point {k}: fist_total"), p.fist_total)?;
            in_band(
                || format!("hand-size point {k}: hand_size_cm"),
                p.hand_size_cm,
                HAND_SIZE_BAND,
            )?;
        }
        let line = fit_line(
            "hand-size model",
            points.iter().map(|p| (p.fist_total, p.hand_size_cm)),
        )
        .map_err(|e| match e {
            EstimationError::Invalid { .. } => EstimationError::Invalid {
                detail: "hand-size model: every point has the same fist total, so hand size \
                         cannot be told from the fist"
                    .into(),
            },
            other => other,
        })?;
        Ok(HandSizeModel {
            a: line.slope,
            b: line.intercept,
            r2: line.r2,
            points,
        })
    }

    /// `h = a S_total + b` (eq 3.1). Callers check the result is believable.
    pub fn predict(&self, fist_total: f64) -> f64 {
        self.a * fist_total + self.b
    }

    /// Checks a model received from outside: finite coefficients.
    pub fn validate(&self) -> Result<(), EstimationError> {
        super::numeric::finite(|| "hand-size model a".into(), self.a)?;
        super::numeric::finite(|| "hand-size model b".into(), self.b)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(x: f64, h: f64) -> HandSizePoint {
        HandSizePoint {
            fist_total: x,
            hand_size_cm: h,
        }
    }

    #[test]
    fn hand_computed_fit() {
        // (500, 17), (550, 18), (600, 20): mean x 550, mean h 55/3, deviations of h
        // -4/3, -1/3, 5/3; sxy = (-50)(-4/3) + 0 + 50 (5/3) = 150, sxx = 5000 -> a = 0.03,
        // b = 55/3 - 0.03 * 550 = 11/6.
        let m =
            HandSizeModel::fit(vec![pt(500.0, 17.0), pt(550.0, 18.0), pt(600.0, 20.0)]).unwrap();
        assert!((m.a - 0.03).abs() < 1e-12);
        assert!((m.b - 11.0 / 6.0).abs() < 1e-9);
        // Predictions 16.8333, 18.3333, 19.8333: SS_res = 1/36 + 1/9 + 1/36 = 1/6,
        // SS_tot = 16/9 + 1/9 + 25/9 = 14/3, so R² = 1 - (1/6)/(14/3) = 27/28.
        let ss_res: f64 = [(500.0, 17.0), (550.0, 18.0), (600.0, 20.0)]
            .iter()
            .map(|(x, h)| (h - m.predict(*x)).powi(2))
            .sum();
        let ss_tot = (17.0f64 - 55.0 / 3.0).powi(2)
            + (18.0f64 - 55.0 / 3.0).powi(2)
            + (20.0f64 - 55.0 / 3.0).powi(2);
        assert!((m.r2 - (1.0 - ss_res / ss_tot)).abs() < 1e-12);
        assert!((m.r2 - 27.0 / 28.0).abs() < 1e-12);
        assert!((m.predict(575.0) - (0.03 * 575.0 + 11.0 / 6.0)).abs() < 1e-12);
    }

    #[test]
    fn two_points_pass_through_both() {
        let m = HandSizeModel::fit(vec![pt(400.0, 17.0), pt(500.0, 20.0)]).unwrap();
        assert!((m.predict(400.0) - 17.0).abs() < 1e-12);
        assert!((m.predict(500.0) - 20.0).abs() < 1e-12);
        assert!((m.r2 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn refuses_degenerate_points() {
        assert!(matches!(
            HandSizeModel::fit(vec![pt(400.0, 17.0)]),
            Err(EstimationError::TooFewSamples { .. })
        ));
        let e = HandSizeModel::fit(vec![pt(400.0, 17.0), pt(400.0, 19.0)]).unwrap_err();
        assert!(e.to_string().contains("same fist total"), "{e}");
        assert!(matches!(
            HandSizeModel::fit(vec![pt(400.0, 17.0), pt(f64::NAN, 19.0)]),
            Err(EstimationError::NotFinite { .. })
        ));
        assert!(matches!(
            HandSizeModel::fit(vec![pt(400.0, 17.0), pt(500.0, 5.0)]),
            Err(EstimationError::OutOfRange { .. })
        ));
    }
}
