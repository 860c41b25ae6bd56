//! Small shared numerics of the estimation layer: input checks with errors that name
//! the field, a least-squares line, and the bands every input is held to.
use super::EstimationError;

/// Normalized sensor values of recordings and profiles, in MCP-equivalent degrees
/// (eq 2.6 maps the MCP at 0..90 degrees to 0..90). A bend sensor reads at most a few
/// times its 90-degree value, so anything outside this band is a calibration fault.
pub const SENSOR_BAND: (f64, f64) = (-90.0, 270.0);
/// Reference-glove joint angles, degrees (hyperextension to full flexion, with margin).
pub const ANGLE_BAND: (f64, f64) = (-90.0, 180.0);
/// Hand size (wrist crease to middle fingertip), cm: far outside every adult and child.
pub const HAND_SIZE_BAND: (f64, f64) = (10.0, 30.0);
/// Live frames given to the estimators: anything finite inside this band is accepted
/// (a glove worn past its calibration reads beyond [`SENSOR_BAND`]); beyond it a value
/// cannot come from a bend sensor, and refusing it keeps every distance finite.
pub const LIVE_SENSOR_LIMIT: f64 = 1.0e4;

pub fn finite(what: impl FnOnce() -> String, v: f64) -> Result<(), EstimationError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(EstimationError::NotFinite { what: what() })
    }
}

/// Finite and within `[band.0, band.1]`.
pub fn in_band(what: impl Fn() -> String, v: f64, band: (f64, f64)) -> Result<(), EstimationError> {
    finite(&what, v)?;
    if v < band.0 || v > band.1 {
        return Err(EstimationError::OutOfRange {
            what: what(),
            value: v,
            min: band.0,
            max: band.1,
        });
    }
    Ok(())
}

/// A line `y = slope x + intercept` by least squares, with its R².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    pub slope: f64,
    pub intercept: f64,
    /// `1 - SS_res / SS_tot`; 1 when `y` is constant and fitted exactly.
    pub r2: f64,
}

/// Least-squares line through `(x, y)` pairs; the `x` must not all be equal.
/// Centred sums keep it accurate when `x` sits far from zero (e.g. raw 12-bit values).
pub fn fit_line(
    what: &str,
    pairs: impl Iterator<Item = (f64, f64)> + Clone,
) -> Result<Line, EstimationError> {
    let mut n = 0usize;
    let (mut sx, mut sy) = (0.0, 0.0);
    for (x, y) in pairs.clone() {
        if !x.is_finite() || !y.is_finite() {
            return Err(EstimationError::NotFinite {
                what: format!("{what}: sample {n}"),
            });
        }
        n += 1;
        sx += x;
        sy += y;
    }
    if n < 2 {
        return Err(EstimationError::TooFewSamples {
            what: format!("{what}: samples"),
            got: n,
            need: 2,
        });
    }
    let (mx, my) = (sx / n as f64, sy / n as f64);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for (x, y) in pairs.clone() {
        let (dx, dy) = (x - mx, y - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let scale = mx.abs().max(1.0);
    if sxx <= (1e-12 * scale).powi(2) * n as f64 {
        return Err(EstimationError::Invalid {
            detail: format!("{what}: the x values do not change, so no line can be fitted"),
        });
    }
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let ss_res: f64 = pairs
        .map(|(x, y)| (y - (slope * x + intercept)).powi(2))
        .sum();
    let r2 = r_squared(ss_res, syy);
    Ok(Line {
        slope,
        intercept,
        r2,
    })
}

/// `1 - SS_res / SS_tot`. When the data are constant (`SS_tot` = 0) there is nothing to
/// explain: R² is taken as 1 if the residuals vanish too, else 0.
pub fn r_squared(ss_res: f64, ss_tot: f64) -> f64 {
    if ss_tot > 0.0 {
        1.0 - ss_res / ss_tot
    } else if ss_res <= 1e-18 {
        1.0
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_through_hand_computed_points() {
        // y = 2x + 1 exactly, plus one point pair off the line:
        // (0,1),(1,3),(2,5),(3,7): slope 2, intercept 1, R² 1.
        let pts = [(0.0, 1.0), (1.0, 3.0), (2.0, 5.0), (3.0, 7.0)];
        let l = fit_line("t", pts.iter().copied()).unwrap();
        assert!((l.slope - 2.0).abs() < 1e-12);
        assert!((l.intercept - 1.0).abs() < 1e-12);
        assert!((l.r2 - 1.0).abs() < 1e-12);
        // (0,0),(1,1),(2,0): mean x 1, mean y 1/3, sxy = 0 -> slope 0, intercept 1/3.
        let l = fit_line("t", [(0.0, 0.0), (1.0, 1.0), (2.0, 0.0)].into_iter()).unwrap();
        assert!(l.slope.abs() < 1e-12);
        assert!((l.intercept - 1.0 / 3.0).abs() < 1e-12);
        assert!(l.r2.abs() < 1e-12);
    }

    #[test]
    fn line_refuses_constant_x_and_nan() {
        assert!(matches!(
            fit_line("t", [(1.0, 0.0), (1.0, 2.0)].into_iter()),
            Err(EstimationError::Invalid { .. })
        ));
        assert!(matches!(
            fit_line("t", [(1.0, f64::NAN), (2.0, 2.0)].into_iter()),
            Err(EstimationError::NotFinite { .. })
        ));
        assert!(matches!(
            fit_line("t", [(1.0, 0.0)].into_iter()),
            Err(EstimationError::TooFewSamples { .. })
        ));
    }

    #[test]
    fn band_checks() {
        assert!(in_band(|| "x".into(), 5.0, (0.0, 10.0)).is_ok());
        assert!(matches!(
            in_band(|| "x".into(), 11.0, (0.0, 10.0)),
            Err(EstimationError::OutOfRange { .. })
        ));
        assert!(matches!(
            in_band(|| "x".into(), f64::INFINITY, (0.0, 10.0)),
            Err(EstimationError::NotFinite { .. })
        ));
    }
}
