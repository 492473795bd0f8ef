//! Speed-dependent linear bearing and seal coefficients: tables of k and c against the speed
//! of the journal's rotor, interpolated by monotone piecewise cubic Hermite interpolation
//! (PCHIP, Fritsch–Carlson with Fritsch–Butland slopes, as scipy's `PchipInterpolator`): it
//! passes through every knot, never overshoots between two knots, and is C¹. There is no
//! well-kept small crate for it (the interpolation crates pull in ndarray stacks), hence the
//! forty lines here, tested against the properties above.

use super::elements::Coeffs2;

/// A monotone cubic through `(x, y)` knots (x strictly increasing, at least 2).
#[derive(Debug, Clone, PartialEq)]
pub struct Pchip {
    x: Vec<f64>,
    y: Vec<f64>,
    slope: Vec<f64>,
}

impl Pchip {
    /// The interpolant; `x` must be strictly increasing and as long as `y` (checked by the
    /// scenario reader, which names the field).
    pub fn new(x: &[f64], y: &[f64]) -> Self {
        let n = x.len();
        let h: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
        let delta: Vec<f64> = (0..n.saturating_sub(1))
            .map(|i| (y[i + 1] - y[i]) / h[i])
            .collect();
        let mut slope = vec![0.0; n];
        if n == 2 {
            slope = vec![delta[0]; 2];
        } else if n > 2 {
            for i in 1..n - 1 {
                // Weighted harmonic mean where the secants agree in sign, else a flat knot.
                if delta[i - 1] * delta[i] > 0.0 {
                    let (w1, w2) = (2.0 * h[i] + h[i - 1], h[i] + 2.0 * h[i - 1]);
                    slope[i] = (w1 + w2) / (w1 / delta[i - 1] + w2 / delta[i]);
                }
            }
            slope[0] = end_slope(h[0], h[1], delta[0], delta[1]);
            slope[n - 1] = end_slope(h[n - 2], h[n - 3], delta[n - 2], delta[n - 3]);
        }
        Self {
            x: x.to_vec(),
            y: y.to_vec(),
            slope,
        }
    }

    /// The value at `x`, held at the end values outside the knots (callers refuse speeds
    /// outside a table before they get here).
    pub fn at(&self, x: f64) -> f64 {
        let n = self.x.len();
        if x <= self.x[0] {
            return self.y[0];
        }
        if x >= self.x[n - 1] {
            return self.y[n - 1];
        }
        let i = self.x.partition_point(|&k| k <= x) - 1;
        let h = self.x[i + 1] - self.x[i];
        let t = (x - self.x[i]) / h;
        let (t2, t3) = (t * t, t * t * t);
        (2.0 * t3 - 3.0 * t2 + 1.0) * self.y[i]
            + (t3 - 2.0 * t2 + t) * h * self.slope[i]
            + (-2.0 * t3 + 3.0 * t2) * self.y[i + 1]
            + (t3 - t2) * h * self.slope[i + 1]
    }
}

/// The three-point end slope, limited so that the interpolant stays monotone.
fn end_slope(h0: f64, h1: f64, d0: f64, d1: f64) -> f64 {
    let s = ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1);
    if s * d0 <= 0.0 {
        0.0
    } else if d0 * d1 <= 0.0 && s.abs() > 3.0 * d0.abs() {
        3.0 * d0
    } else {
        s
    }
}

/// A bearing's or seal's eight coefficients against the speed of the rotor carrying its
/// inner race (the journal), rpm.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedTable {
    /// Knot speeds, rpm of the journal's rotor, strictly increasing.
    pub rpm: Vec<f64>,
    /// kxx, kxy, kyx, kyy (N/m), cxx, cxy, cyx, cyy (N·s/m), each through the knots.
    curves: [Pchip; 8],
}

impl SpeedTable {
    /// From knot speeds and the eight coefficient series (each as long as `rpm`).
    pub fn new(rpm: Vec<f64>, series: [Vec<f64>; 8]) -> Self {
        let curves = series.map(|y| Pchip::new(&rpm, &y));
        Self { rpm, curves }
    }

    /// The speeds it covers, rpm.
    pub fn range(&self) -> (f64, f64) {
        (
            self.rpm.first().copied().unwrap_or(0.0),
            self.rpm.last().copied().unwrap_or(0.0),
        )
    }

    /// Stiffness and damping at `rpm` of the journal's rotor (its absolute value: the
    /// table is given for the speed's magnitude).
    pub fn at(&self, rpm: f64) -> (Coeffs2, Coeffs2) {
        let v: [f64; 8] = std::array::from_fn(|i| self.curves[i].at(rpm.abs()));
        (
            Coeffs2 {
                xx: v[0],
                xy: v[1],
                yx: v[2],
                yy: v[3],
            },
            Coeffs2 {
                xx: v[4],
                xy: v[5],
                yx: v[6],
                yy: v[7],
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pchip_passes_through_its_knots_keeps_lines_and_never_overshoots() {
        let x = [0.0, 1.0, 2.5, 3.0, 5.0];
        let y = [1.0, 2.0, 2.0, 7.0, 8.0];
        let p = Pchip::new(&x, &y);
        for (xi, yi) in x.iter().zip(&y) {
            assert_eq!(p.at(*xi), *yi);
        }
        // Monotone data stay monotone and within each interval's values.
        let mut last = f64::NEG_INFINITY;
        for k in 0..=500 {
            let v = p.at(5.0 * k as f64 / 500.0);
            assert!(v >= last - 1e-12, "not monotone at {k}");
            last = v;
        }
        for k in 0..=100 {
            let v = p.at(1.0 + 1.5 * k as f64 / 100.0);
            assert!((v - 2.0).abs() < 1e-12, "a flat stretch stays flat: {v}");
        }
        let line = Pchip::new(&x, &x.map(|v| 3.0 * v - 1.0));
        for k in 0..=50 {
            let xi = 5.0 * k as f64 / 50.0;
            assert!((line.at(xi) - (3.0 * xi - 1.0)).abs() < 1e-12);
        }
    }
}
