//! Helpers shared by the integration tests: Richardson-extrapolated central
//! differences and comparison with explicit tolerances.
#![allow(dead_code)]

/// d/dt f(t) at t = 0 by central differences with one Richardson step,
/// (4 D(h/2) − D(h)) / 3, whose truncation error is O(h⁴).
pub fn richardson(f: impl Fn(f64) -> Vec<f64>, h: f64) -> Vec<f64> {
    let d = |h: f64| -> Vec<f64> {
        let (p, m) = (f(h), f(-h));
        p.iter().zip(&m).map(|(a, b)| (a - b) / (2.0 * h)).collect()
    };
    let (d1, d2) = (d(h), d(h / 2.0));
    d1.iter().zip(&d2).map(|(a, b)| (4.0 * b - a) / 3.0).collect()
}

/// Asserts |got − want| ≤ rel · max(|want|, floor · max|want|) entrywise:
/// relative, with a floor tied to the array's own scale so that entries that
/// are zero up to round-off are judged against the magnitude of the rest.
pub fn assert_close(what: &str, got: &[f64], want: &[f64], rel: f64, floor: f64) {
    assert_close_abs(what, got, want, rel, floor, 0.0);
}

/// As [`assert_close`], plus an absolute allowance `abs` (for differences
/// whose round-off noise ε|f|/h is known and larger than a zero exact value).
pub fn assert_close_abs(what: &str, got: &[f64], want: &[f64], rel: f64, floor: f64, abs: f64) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    let scale = want.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        let tol = rel * w.abs().max(floor * scale).max(1e-300) + abs;
        assert!(g.is_finite(), "{what}[{i}] is not finite: {g}");
        assert!((g - w).abs() <= tol, "{what}[{i}]: got {g:e}, want {w:e}, |diff| = {:e} > {tol:e}", (g - w).abs());
    }
}

pub fn flat2<const A: usize, const B: usize>(m: &[[f64; B]; A]) -> Vec<f64> {
    m.iter().flat_map(|r| r.iter().copied()).collect()
}
