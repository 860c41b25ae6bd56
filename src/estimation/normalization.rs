//! Glove normalization `S_i = N1_i s_i + N2_i` (eq 2.6) to MCP-equivalent degrees.
//!
//! Each finger's raw values are recorded with its MCP joint at known angles (0, 30, 60
//! and 90 degrees, other joints straight) and a line is fitted from raw value to angle
//! by least squares, so every glove's output shares one scale. A left-hand glove is
//! normalized the same way, its sensors given thumb first like a right one.
use super::numeric::{finite, fit_line};
use super::{EstimationError, FINGERS, Sensors};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Normalization {
    /// `[N1_i, N2_i]` per finger, thumb first.
    pub coefficients: [[f64; 2]; 5],
}

impl Normalization {
    /// Fits from raw values recorded with the MCP joint at the given angles (0, 30, 60, 90).
    ///
    /// Needs at least two samples at two different angles. A finger whose raw values do
    /// not change across the samples has zero gain (a dead or unplugged sensor) and is
    /// refused: its normalization would divide by zero.
    pub fn fit(samples: &[(f64, Sensors)]) -> Result<Normalization, EstimationError> {
        if samples.len() < 2 {
            return Err(EstimationError::TooFewSamples {
                what: "normalization samples".into(),
                got: samples.len(),
                need: 2,
            });
        }
        for (k, (angle, raw)) in samples.iter().enumerate() {
            finite(|| format!("normalization sample {k}: angle"), *angle)?;
            for i in 0..FINGERS {
                finite(
                    || format!("normalization sample {k}: raw value of finger {}", i + 1),
                    raw[i],
                )?;
            }
        }
        let a0 = samples[0].0;
        if samples.iter().all(|(a, _)| *a == a0) {
            return Err(EstimationError::Invalid {
                detail: format!(
                    "normalization samples are all at {a0} degrees; need at least two different angles"
                ),
            });
        }
        let mut coefficients = [[0.0; 2]; FINGERS];
        for (i, c) in coefficients.iter_mut().enumerate() {
            let what = format!("normalization of finger {}", i + 1);
            // eq 2.6: S_i = N1_i s_i + N2_i, with S_i the MCP angle.
            let line = fit_line(&what, samples.iter().map(|(a, raw)| (raw[i], *a))).map_err(
                |e| match e {
                    EstimationError::Invalid { .. } => EstimationError::Invalid {
                        detail: format!(
                            "finger {} has zero gain: its raw values do not change between \
                             the MCP angles, so the sensor cannot be normalized",
                            i + 1
                        ),
                    },
                    other => other,
                },
            )?;
            if line.slope == 0.0 || !line.slope.is_finite() || !line.intercept.is_finite() {
                return Err(EstimationError::Invalid {
                    detail: format!("finger {} has zero or unusable gain", i + 1),
                });
            }
            *c = [line.slope, line.intercept];
        }
        Ok(Normalization { coefficients })
    }

    /// `S_i = N1_i s_i + N2_i` (eq 2.6).
    pub fn apply(&self, raw: &Sensors) -> Sensors {
        Sensors::from_fn(|i, _| self.coefficients[i][0] * raw[i] + self.coefficients[i][1])
    }

    /// Checks coefficients received from outside: finite, non-zero gain.
    pub fn validate(&self) -> Result<(), EstimationError> {
        for (i, [n1, n2]) in self.coefficients.iter().enumerate() {
            finite(|| format!("normalization N1 of finger {}", i + 1), *n1)?;
            finite(|| format!("normalization N2 of finger {}", i + 1), *n2)?;
            if *n1 == 0.0 {
                return Err(EstimationError::Invalid {
                    detail: format!("normalization of finger {} has zero gain", i + 1),
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples(gains: [f64; 5], offsets: [f64; 5]) -> Vec<(f64, Sensors)> {
        [0.0, 30.0, 60.0, 90.0]
            .iter()
            .map(|&a| (a, Sensors::from_fn(|i, _| offsets[i] + gains[i] * a)))
            .collect()
    }

    #[test]
    fn recovers_inverse_of_a_linear_glove() {
        // raw = 1000 + 12 a  =>  S = (raw - 1000) / 12 = raw/12 - 83.33...
        let s = samples(
            [12.0, 10.0, -8.0, 20.0, 5.0],
            [1000.0, 500.0, 3000.0, 0.0, 2048.0],
        );
        let n = Normalization::fit(&s).unwrap();
        assert!((n.coefficients[0][0] - 1.0 / 12.0).abs() < 1e-12);
        assert!((n.coefficients[0][1] + 1000.0 / 12.0).abs() < 1e-9);
        for (a, raw) in &s {
            let out = n.apply(raw);
            for i in 0..5 {
                assert!((out[i] - a).abs() < 1e-9, "finger {i}: {} vs {a}", out[i]);
            }
        }
    }

    #[test]
    fn least_squares_through_noisy_points() {
        // Finger 1 raw: 0, 31, 59, 90 at 0/30/60/90: hand computed slope and intercept
        // of angle on raw: mean raw 45, mean angle 45, sxx = 2025+196+196+2025 = 4442,
        // sxy = 45*45 + 14*15 + 14*15 + 45*45 = 4470 -> N1 = 4470/4442, N2 = 45 - 45 N1.
        let raws = [0.0, 31.0, 59.0, 90.0];
        let s: Vec<(f64, Sensors)> = [0.0, 30.0, 60.0, 90.0]
            .iter()
            .zip(raws)
            .map(|(&a, r)| (a, Sensors::from_fn(|i, _| r + i as f64 * a)))
            .collect();
        let n = Normalization::fit(&s).unwrap();
        let n1 = 4470.0 / 4442.0;
        assert!((n.coefficients[0][0] - n1).abs() < 1e-12);
        assert!((n.coefficients[0][1] - (45.0 - 45.0 * n1)).abs() < 1e-9);
    }

    #[test]
    fn refuses_zero_gain_and_bad_input() {
        let s = samples([12.0, 0.0, 8.0, 20.0, 5.0], [1000.0; 5]);
        let e = Normalization::fit(&s).unwrap_err();
        assert!(e.to_string().contains("finger 2 has zero gain"), "{e}");
        let mut s = samples([1.0; 5], [0.0; 5]);
        s[2].1[4] = f64::NAN;
        assert!(matches!(
            Normalization::fit(&s),
            Err(EstimationError::NotFinite { .. })
        ));
        assert!(matches!(
            Normalization::fit(&s[..1]),
            Err(EstimationError::TooFewSamples { .. })
        ));
        let same: Vec<_> = (0..4).map(|k| (30.0, Sensors::repeat(k as f64))).collect();
        assert!(matches!(
            Normalization::fit(&same),
            Err(EstimationError::Invalid { .. })
        ));
    }
}
