//! Cosine bell functions used as task activations and transition blends.

use std::f64::consts::PI;

/// `ymin` below `xmin`, `ymax` above `xmax`, a half-cosine blend in between.
///
/// `Increasing(xmin, xmax, ymin, ymax, x)` of the iCAT literature.
#[inline]
pub fn increasing(xmin: f64, xmax: f64, ymin: f64, ymax: f64, x: f64) -> f64 {
    if x <= xmin {
        ymin
    } else if x >= xmax {
        ymax
    } else {
        (ymax - ymin) * (0.5 * (PI * (x - xmin) / (xmax - xmin) + PI).cos() + 0.5) + ymin
    }
}

/// `ymax` below `xmin`, `ymin` above `xmax`, a half-cosine blend in between.
///
/// `Decreasing(xmin, xmax, ymin, ymax, x)` of the iCAT literature.
#[inline]
pub fn decreasing(xmin: f64, xmax: f64, ymin: f64, ymax: f64, x: f64) -> f64 {
    if x <= xmin {
        ymax
    } else if x >= xmax {
        ymin
    } else {
        (ymax - ymin) * (0.5 * (PI * (x - xmin) / (xmax - xmin)).cos() + 0.5) + ymin
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_and_midpoint() {
        assert_eq!(increasing(0.0, 1.0, 0.0, 1.0, -1.0), 0.0);
        assert_eq!(increasing(0.0, 1.0, 0.0, 1.0, 2.0), 1.0);
        assert!((increasing(0.0, 1.0, 0.0, 1.0, 0.5) - 0.5).abs() < 1e-15);
        assert_eq!(decreasing(0.0, 1.0, 0.0, 2.0, -1.0), 2.0);
        assert_eq!(decreasing(0.0, 1.0, 0.0, 2.0, 2.0), 0.0);
        assert!(
            (decreasing(0.0, 1.0, 0.0, 2.0, 0.25) - (0.5 * (PI / 4.0).cos() + 0.5) * 2.0).abs()
                < 1e-15
        );
    }

    #[test]
    fn continuous_and_monotone() {
        let mut prev_i = increasing(0.2, 0.7, -1.0, 3.0, 0.0);
        let mut prev_d = decreasing(0.2, 0.7, -1.0, 3.0, 0.0);
        for k in 1..=1000 {
            let x = k as f64 * 1e-3;
            let i = increasing(0.2, 0.7, -1.0, 3.0, x);
            let d = decreasing(0.2, 0.7, -1.0, 3.0, x);
            assert!(i >= prev_i && i - prev_i < 0.02, "increasing jumps at {x}");
            assert!(d <= prev_d && prev_d - d < 0.02, "decreasing jumps at {x}");
            prev_i = i;
            prev_d = d;
        }
    }
}
