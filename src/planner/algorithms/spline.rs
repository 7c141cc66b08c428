//! Cubic smoothing spline of a sampled path with a bounded deviation.
//!
//! The cubic smoothing spline (Reinsch 1967) minimises
//! `sum |y_i - g(t_i)|² + lambda * ∫ |g''(t)|² dt`; with equally spaced knots
//! `t_i = i` its values `g` at the knots solve `(I + lambda Qᵀ R⁻¹ Q) g = y`,
//! `Q` the second difference and `R = circ(1, 4, 1)/6`. On a closed path both
//! are circulant, so the solve is a filter in the Fourier domain:
//! `G_k = Y_k / (1 + lambda q_k² / r_k)` with `q_k = 2 cos θ_k - 2`,
//! `r_k = (4 + 2 cos θ_k)/6`, `θ_k = 2πk/N` — exact, and it keeps the mean
//! (and any affine frame: a path in a plane stays in it). An open path is
//! smoothed as its even reflection (natural ends). `lambda` is the largest
//! (by bisection on a log scale) whose smoothed points all stay within the
//! allowed deviation of the input points.

use crate::planner::geometry::math::Point3;
use rayon::prelude::*;

/// A smoothed path and what the smoothing did.
#[derive(Debug, Clone)]
pub struct Smoothed {
    pub points: Vec<Point3>,
    pub lambda: f64,
    /// Largest and RMS distance of a smoothed point from its input point, mm.
    pub max_dev_mm: f64,
    pub rms_dev_mm: f64,
}

/// The periodic sequence the filter works on (the input, or its even
/// reflection when open).
fn periodic(points: &[Point3], closed: bool) -> Vec<Point3> {
    let n = points.len();
    if closed || n < 3 {
        return points.to_vec();
    }
    let mut v = points.to_vec();
    v.extend(points[1..n - 1].iter().rev());
    v
}

struct Spectrum {
    n: usize,
    cos: Vec<f64>,
    sin: Vec<f64>,
    /// Real and imaginary parts of each coordinate's DFT.
    re: Vec<[f64; 3]>,
    im: Vec<[f64; 3]>,
}

impl Spectrum {
    fn new(y: &[Point3]) -> Self {
        let n = y.len();
        let (cos, sin): (Vec<f64>, Vec<f64>) = (0..n)
            .map(|m| {
                let a = std::f64::consts::TAU * m as f64 / n as f64;
                (a.cos(), a.sin())
            })
            .unzip();
        let (re, im): (Vec<[f64; 3]>, Vec<[f64; 3]>) = (0..n)
            .into_par_iter()
            .map(|k| {
                let (mut r, mut i) = ([0.0; 3], [0.0; 3]);
                for (j, p) in y.iter().enumerate() {
                    let m = (k * j) % n;
                    for c in 0..3 {
                        r[c] += p[c] * cos[m];
                        i[c] -= p[c] * sin[m];
                    }
                }
                (r, i)
            })
            .unzip();
        Spectrum {
            n,
            cos,
            sin,
            re,
            im,
        }
    }

    /// The first `count` smoothed points for `lambda`.
    fn smooth(&self, lambda: f64, count: usize) -> Vec<Point3> {
        let n = self.n;
        let gain: Vec<f64> = (0..n)
            .map(|k| {
                let c = self.cos[k];
                let q = 2.0 * c - 2.0;
                let r = (4.0 + 2.0 * c) / 6.0;
                1.0 / (1.0 + lambda * q * q / r)
            })
            .collect();
        (0..count)
            .into_par_iter()
            .map(|j| {
                let mut s = [0.0; 3];
                for (k, g) in gain.iter().enumerate() {
                    let m = (k * j) % n;
                    let (c, si) = (self.cos[m], self.sin[m]);
                    for (d, sd) in s.iter_mut().enumerate() {
                        *sd += g * (self.re[k][d] * c - self.im[k][d] * si);
                    }
                }
                Point3::new(s[0], s[1], s[2]) / n as f64
            })
            .collect()
    }
}

fn deviation(a: &[Point3], b: &[Point3]) -> (f64, f64) {
    let (mut m, mut s) = (0.0f64, 0.0);
    for (p, q) in a.iter().zip(b) {
        let d = (p - q).norm();
        m = m.max(d);
        s += d * d;
    }
    (m, (s / a.len().max(1) as f64).sqrt())
}

/// Smooths `points` as much as `max_dev_mm` allows (0: unchanged).
pub fn smooth_bounded(points: &[Point3], closed: bool, max_dev_mm: f64) -> Smoothed {
    let n = points.len();
    let unchanged = Smoothed {
        points: points.to_vec(),
        lambda: 0.0,
        max_dev_mm: 0.0,
        rms_dev_mm: 0.0,
    };
    if n < 4 || max_dev_mm.is_nan() || max_dev_mm <= 0.0 {
        return unchanged;
    }
    let spec = Spectrum::new(&periodic(points, closed));
    let eval = |l: f64| {
        let g = spec.smooth(l, n);
        let (m, r) = deviation(points, &g);
        (g, m, r)
    };
    // Bisection on log10(lambda) over [-4, 8].
    let (mut lo, mut hi) = (-4.0f64, 8.0f64);
    let mut best = None;
    let top = eval(10f64.powf(hi));
    if top.1 <= max_dev_mm {
        return Smoothed {
            points: top.0,
            lambda: 10f64.powf(hi),
            max_dev_mm: top.1,
            rms_dev_mm: top.2,
        };
    }
    for _ in 0..24 {
        let mid = 0.5 * (lo + hi);
        let r = eval(10f64.powf(mid));
        if r.1 <= max_dev_mm {
            lo = mid;
            best = Some((mid, r));
        } else {
            hi = mid;
        }
    }
    match best {
        Some((l, (g, m, r))) => Smoothed {
            points: g,
            lambda: 10f64.powf(l),
            max_dev_mm: m,
            rms_dev_mm: r,
        },
        None => unchanged,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_lambda_is_identity_and_noise_is_reduced_within_bound() {
        let n = 200;
        let mut rng = crate::planner::core::rng::Rng::new(5);
        let truth: Vec<Point3> = (0..n)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / n as f64;
                Point3::new(50.0 * a.cos(), 30.0 * a.sin(), 7.0)
            })
            .collect();
        let noisy: Vec<Point3> = truth
            .iter()
            .map(|p| p + nalgebra::Vector3::new(rng.normal(), rng.normal(), 0.0) * 0.05)
            .collect();
        let spec = Spectrum::new(&noisy);
        let same = spec.smooth(0.0, n);
        assert!(deviation(&same, &noisy).0 < 1e-9);
        let s = smooth_bounded(&noisy, true, 0.1);
        assert!(s.max_dev_mm <= 0.1 + 1e-12 && s.lambda > 0.0);
        // Closer to the noise-free ellipse than the input, and still in z = 7.
        let before = deviation(&noisy, &truth).1;
        let after = deviation(&s.points, &truth).1;
        assert!(after < 0.6 * before, "{after} vs {before}");
        assert!(s.points.iter().all(|p| (p.z - 7.0).abs() < 1e-9));
        // An open path keeps its ends near where they were.
        let open = smooth_bounded(&noisy[..120], false, 0.05);
        assert!(open.max_dev_mm <= 0.05 + 1e-12);
        assert_eq!(open.points.len(), 120);
        assert!(smooth_bounded(&noisy, true, 0.0).lambda == 0.0);
    }
}
