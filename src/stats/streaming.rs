//! Statistics of a stream of samples in constant memory, so that Monte
//! Carlo runs of any length (10⁹ samples and more) need no more memory than
//! short ones, and give the same numbers however the work is split.
//!
//! - [`Sums`]: power sums Σ Yᵃ Xᵇ about fixed centres (Y = y − c_y, and the
//!   control variate X), from which means, variances, the fourth central
//!   moment and the control-variate estimator follow. Sums of blocks are
//!   added in block order, so results do not depend on the thread count.
//! - [`Quantiles`]: exact order statistics while the values fit a fixed
//!   budget; beyond it a histogram whose range is set by the values seen so
//!   far (widened threefold), with exact counts below and above it, and
//!   linear interpolation within a bin. Its resolution (the bin width) is
//!   reported with every quantile.

/// Power sums of one output: `s[a][b] = Σ Yᵃ Xᵇ` for a, b ≤ 4, a + b ≤ 4.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Sums {
    /// Number of samples summed (a float, as it divides the sums).
    pub n: f64,
    s: [[f64; 5]; 5],
}

/// Central moments of Y (and X) estimated from [`Sums`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Moments {
    /// Mean of Y (about its centre).
    pub mean_y: f64,
    /// Mean of X.
    pub mean_x: f64,
    /// Population central moment E\[u²\], u = Y − mean_y (divided by N,
    /// not N − 1).
    pub m2_y: f64,
    /// Population central moment E\[u⁴\].
    pub m4_y: f64,
    /// Population central moment E\[v²\], v = X − mean_x.
    pub m2_x: f64,
    /// Population central moment E\[v⁴\].
    pub m4_x: f64,
    /// E\[u² v²\], v = X − mean_x.
    pub m22: f64,
}

impl Moments {
    /// The sample standard deviation of Y from `n` samples (Bessel's
    /// correction) and its standard error for independent samples,
    /// σ √((β − 1)/(4n)) with β the sample kurtosis (3 for a normal).
    pub fn sigma_and_error(&self, n: f64) -> (f64, f64) {
        let var = self.m2_y * n / (n - 1.0);
        let kurt = if self.m2_y > 0.0 { self.m4_y / (self.m2_y * self.m2_y) } else { 3.0 };
        (var.sqrt(), var.sqrt() * ((kurt - 1.0).max(0.0) / (4.0 * n)).sqrt())
    }

    /// All moments finite (power sums that overflowed give inf or NaN).
    pub fn is_finite(&self) -> bool {
        [self.mean_y, self.mean_x, self.m2_y, self.m4_y, self.m2_x, self.m4_x, self.m22].iter().all(|v| v.is_finite())
    }
}

/// max(v, 0) for a moment that round-off may have made slightly negative;
/// NaN stays NaN (so that [`Moments::is_finite`] sees it).
fn clamp0(v: f64) -> f64 {
    if v < 0.0 {
        0.0
    } else {
        v
    }
}

impl Sums {
    /// Adds one sample (Y about its centre, X the control variate or 0).
    pub fn push(&mut self, y: f64, x: f64) {
        self.n += 1.0;
        let mut ya = 1.0;
        for a in 0..5 {
            let mut xb = ya;
            for b in 0..5 - a {
                self.s[a][b] += xb;
                xb *= x;
            }
            ya *= y;
        }
    }

    /// Adds another block's sums.
    pub fn merge(&mut self, other: &Sums) {
        self.n += other.n;
        for a in 0..5 {
            for b in 0..5 - a {
                self.s[a][b] += other.s[a][b];
            }
        }
    }

    /// The moments, or None with fewer than two samples.
    pub fn moments(&self) -> Option<Moments> {
        let n = self.n;
        if n < 2.0 {
            return None;
        }
        let e = |a: usize, b: usize| self.s[a][b] / n;
        let (my, mx) = (e(1, 0), e(0, 1));
        let m2_y = clamp0(e(2, 0) - my * my);
        let m2_x = clamp0(e(0, 2) - mx * mx);
        let m4 = |k: fn(usize) -> (usize, usize), m: f64| {
            let (e4, e3, e2) = (e(k(4).0, k(4).1), e(k(3).0, k(3).1), e(k(2).0, k(2).1));
            clamp0(e4 - 4.0 * m * e3 + 6.0 * m * m * e2 - 3.0 * m.powi(4))
        };
        let m4_y = m4(|k| (k, 0), my);
        let m4_x = m4(|k| (0, k), mx);
        let m22 = e(2, 2) - 2.0 * mx * e(2, 1) - 2.0 * my * e(1, 2)
            + mx * mx * e(2, 0)
            + my * my * e(0, 2)
            + 4.0 * my * mx * e(1, 1)
            - 3.0 * my * my * mx * mx;
        Some(Moments { mean_y: my, mean_x: mx, m2_y, m4_y, m2_x, m4_x, m22: clamp0(m22) })
    }
}

/// Bins of the histogram used once the exact budget is spent.
const BINS: usize = 16_384;

/// Order statistics of one output, exact or by histogram (see the module doc).
#[derive(Debug, Clone)]
pub struct Quantiles {
    exact: Vec<f64>,
    cap: usize,
    hist: Option<Histogram>,
}

#[derive(Debug, Clone)]
struct Histogram {
    lo: f64,
    width: f64,
    counts: Vec<u64>,
    below: u64,
    above: u64,
    min: f64,
    max: f64,
}

impl Quantiles {
    /// Exact while at most `cap` values have been seen, with room reserved
    /// for `expected` values (at most `cap + 1`), so that pushing them never
    /// reallocates.
    pub fn with_expected(cap: usize, expected: usize) -> Quantiles {
        let cap = cap.max(16);
        Quantiles { exact: Vec::with_capacity(expected.min(cap + 1)), cap, hist: None }
    }

    /// Adds one value.
    pub fn push(&mut self, v: f64) {
        if let Some(h) = &mut self.hist {
            h.push(v);
            return;
        }
        self.exact.push(v);
        if self.exact.len() > self.cap {
            let min = self.exact.iter().copied().fold(f64::INFINITY, f64::min);
            let max = self.exact.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let span = max - min;
            let span = if span > 0.0 { span } else { min.abs().max(1e-300) * 1e-12 };
            let lo = min - span;
            let width = 3.0 * span / BINS as f64;
            let mut h = Histogram {
                lo,
                width,
                counts: vec![0; BINS],
                below: 0,
                above: 0,
                min: f64::INFINITY,
                max: f64::NEG_INFINITY,
            };
            for &x in &self.exact {
                h.push(x);
            }
            self.exact = Vec::new();
            self.hist = Some(h);
        }
    }

    /// The quantiles at ascending `levels` (type 7 when exact), and the
    /// resolution of the estimate (0 when exact). A level whose value lies
    /// outside the histogram's range gives None.
    pub fn at(&mut self, levels: &[f64]) -> (Vec<(f64, Option<f64>)>, f64) {
        match &self.hist {
            None => (exact_quantiles(&self.exact, levels).into_iter().map(|(p, v)| (p, Some(v))).collect(), 0.0),
            Some(h) => (levels.iter().map(|&p| (p, h.quantile(p))).collect(), h.width),
        }
    }
}

impl Histogram {
    fn push(&mut self, v: f64) {
        self.min = self.min.min(v);
        self.max = self.max.max(v);
        let k = ((v - self.lo) / self.width).floor();
        if k < 0.0 {
            self.below += 1;
        } else if k >= BINS as f64 {
            self.above += 1;
        } else {
            self.counts[k as usize] += 1;
        }
    }

    fn quantile(&self, p: f64) -> Option<f64> {
        let total = self.below + self.above + self.counts.iter().sum::<u64>();
        if total == 0 {
            return None;
        }
        let rank = p * (total - 1) as f64;
        if p <= 0.0 {
            return Some(self.min);
        }
        if p >= 1.0 {
            return Some(self.max);
        }
        let mut acc = self.below as f64;
        if rank < acc {
            return None;
        }
        for (k, &c) in self.counts.iter().enumerate() {
            let c = c as f64;
            if c > 0.0 && rank < acc + c {
                let frac = (rank - acc + 0.5) / c;
                return Some(self.lo + (k as f64 + frac.clamp(0.0, 1.0)) * self.width);
            }
            acc += c;
        }
        None
    }
}

/// Quantiles at ascending `levels` by linear interpolation between order
/// statistics (type 7), by successive selection in the part of the data not
/// yet partitioned: O(N) in all rather than a sort. Selection runs on integer
/// keys that order like the floats (IEEE 754 total order).
pub fn exact_quantiles(x: &[f64], levels: &[f64]) -> Vec<(f64, f64)> {
    let key = |v: f64| {
        let b = v.to_bits() as i64;
        b ^ ((((b >> 63) as u64) >> 1) as i64)
    };
    let unkey = |k: i64| f64::from_bits((k ^ ((((k >> 63) as u64) >> 1) as i64)) as u64);
    let mut keys: Vec<i64> = x.iter().map(|&v| key(v)).collect();
    let n = keys.len();
    let mut out = Vec::with_capacity(levels.len());
    if n == 0 {
        return levels.iter().map(|&p| (p, f64::NAN)).collect();
    }
    let mut start = 0;
    for &p in levels {
        let h = (n - 1) as f64 * p;
        let lo = (h.floor() as usize).max(start);
        let (_, &mut a, rest) = keys[start..].select_nth_unstable(lo - start);
        let a = unkey(a);
        let frac = h - lo as f64;
        let v = if frac > 0.0 && !rest.is_empty() {
            a + frac * (unkey(*rest.iter().min().expect("non-empty")) - a)
        } else {
            a
        };
        out.push((p, v));
        start = lo;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_order_statistics() {
        let x: Vec<f64> = (0..101).rev().map(|i| f64::from(i) - 50.0).collect();
        let q = exact_quantiles(&x, &[0.0, 0.025, 0.5, 0.975, 1.0]);
        assert_eq!(q.iter().map(|p| p.1).collect::<Vec<_>>(), vec![-50.0, -47.5, 0.0, 47.5, 50.0]);
    }

    #[test]
    fn sums_give_the_moments_of_a_two_pass_computation() {
        let y: Vec<f64> = (0..1000).map(|i| ((i * 37 % 101) as f64 - 50.0) * 1e-3 + 0.25).collect();
        let x: Vec<f64> = (0..1000).map(|i| ((i * 53 % 97) as f64 - 48.0) * 2e-3).collect();
        let mut s = Sums::default();
        for (a, b) in y.iter().zip(&x) {
            s.push(a - 0.25, *b);
        }
        let m = s.moments().unwrap();
        let n = y.len() as f64;
        let my = y.iter().sum::<f64>() / n;
        let mx = x.iter().sum::<f64>() / n;
        let c = |f: &dyn Fn(f64, f64) -> f64| y.iter().zip(&x).map(|(a, b)| f(a - my, b - mx)).sum::<f64>() / n;
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1e-30);
        assert!(close(m.mean_y + 0.25, my) && close(m.mean_x, mx));
        assert!(close(m.m2_y, c(&|u, _| u * u)) && close(m.m4_y, c(&|u, _| u.powi(4))));
        assert!(close(m.m2_x, c(&|_, v| v * v)) && close(m.m4_x, c(&|_, v| v.powi(4))));
        assert!(close(m.m22, c(&|u, v| u * u * v * v)));
        // Merging two halves equals one pass.
        let (mut a, mut b) = (Sums::default(), Sums::default());
        for (i, (p, q)) in y.iter().zip(&x).enumerate() {
            if i < 400 {
                a.push(p - 0.25, *q)
            } else {
                b.push(p - 0.25, *q)
            }
        }
        a.merge(&b);
        assert!(close(a.moments().unwrap().m4_y, m.m4_y));
    }

    #[test]
    fn histogram_quantiles_are_within_their_resolution() {
        // A deterministic, roughly normal stream (sum of 12 uniforms − 6).
        let mut state = 12345u64;
        let mut u = move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let v: Vec<f64> = (0..200_000).map(|_| (0..12).map(|_| u()).sum::<f64>() - 6.0).collect();
        let levels = [0.00135, 0.025, 0.5, 0.975, 0.99865];
        let exact = exact_quantiles(&v, &levels);
        let mut q = Quantiles::with_expected(1000, 0);
        for &x in &v {
            q.push(x);
        }
        let (est, res) = q.at(&levels);
        assert!(res > 0.0 && res < 0.01);
        for ((p, e), (_, h)) in exact.iter().zip(&est) {
            let h = h.expect("inside the range");
            assert!((h - e).abs() <= 2.0 * res, "p = {p}: histogram {h} vs exact {e} (resolution {res})");
        }
    }
}
