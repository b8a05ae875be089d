//! Checks of a generated model's functions, for any model: every generated
//! derivative against Richardson-extrapolated central differences of the
//! lower-order generated function, the residual against differences of the
//! amended potential, the symmetry the theory gives the KKT matrix and
//! F_zz, the consistency of the combined functions, and golden values.
//!
//! ```
//! use spintol::models::governor::Governor;
//! use spintol::verify::{check, VerifySettings};
//!
//! let report = check(&Governor, &VerifySettings::default())?;
//! assert!(report.passed(), "{report}");
//! # Ok::<(), spintol::Error>(())
//! ```
//!
//! What is compared with what (z = [q; λ], b the parameters, Ω the spin
//! rate; D_x f is the Richardson difference (4 D(h/2) − D(h)) / 3 of the
//! central differences D(h) = (f(x + h) − f(x − h)) / 2h, at the best of
//! three step sizes h₀, h₀/4, h₀/16 with h₀ = 10⁻³ (|x| + 10⁻²)):
//!
//! | function | against |
//! |---|---|
//! | `residual` (q rows, λ = 0) | ∇_q V_eff by differences of `v_eff` |
//! | `jacobian` | D_z of `residual`, column by column; and J = Jᵀ |
//! | `residual_jacobian` | `residual` and `jacobian` (equal to 1e-13) |
//! | `jacobian_magnitude` | the bound \|J_ij\| ≤ magnitude_ij |
//! | `d_params`, `d_omega` | D_b, D_Ω of `residual` |
//! | `d2_zz` | D_z along u of `jacobian`·v; and F_zz[u, v] = F_zz[v, u] |
//! | `jacobian_dir`, `jacobian_dw` | D_z along v, D_Ω of `jacobian` |
//! | `d2_zp`, `d2_zw` | D_b, D_Ω of `jacobian`·v |
//! | `d2_pp`, `d2_pw` | D_b, D_Ω of `d_params` |
//! | `d2_ww` | D_Ω of `d_omega` |
//! | `outputs_z`, `outputs_b`, `outputs_w` | D_z, D_b, D_Ω of `outputs` (models with outputs) |
//! | `outputs_zz` | D_z along u of `outputs_z`·v; and Y_zz[u, v] = Y_zz[v, u] |
//! | `outputs_zb`, `outputs_zw` | D_b, D_Ω of `outputs_z`·v |
//! | `outputs_bb`, `outputs_bw` | D_b, D_Ω of `outputs_b` |
//! | `outputs_ww` | D_Ω of `outputs_w` |
//! | `kinetic M` | second differences in q̇ of the generated kinetic energy T(q, q̇) ([`check_with_kinetic`]) |
//! | `kinetic G` | ∂g_i/∂q_j − ∂g_j/∂q_i, g = ∂T/∂q̇ at q̇ = 0, by differences ([`check_with_kinetic`]) |
//!
//! An entry passes when |exact − difference| ≤ tolerance · max(|difference|,
//! floor): relative, with a floor tied to the array's scale so that entries
//! zero up to round-off are judged against the rest. The floor is the larger
//! of 10⁻³ · the largest |difference| of its row and column (or of its
//! array), and 10⁻⁶ · the array's largest entry *in that entry's units*:
//! every entry is measured against its natural size — the size of its
//! equation's terms (from `jacobian_magnitude` and the natural sizes of z:
//! 1 rad for an angle, the model's length scale for a length, the force that
//! balances the generalized forces for a multiplier) divided by the natural
//! sizes of the variables it is differentiated by (|b_k|, max(|Ω|, 1)). So
//! a row that vanishes at a state at rest (∂Π_θ/∂b of a pendulum hanging
//! straight down) is judged against the other rows of the same array, and
//! its round-off (10⁻³⁷ against exactly 0) passes, while a wrong derivative
//! anywhere in the array still fails.

use crate::error::{Error, Result};
use crate::model::Model;
use crate::solve::{solve, Settings};
use std::fmt;

/// What [`check`] does.
#[derive(Debug, Clone, PartialEq)]
pub struct VerifySettings {
    /// Seed of the random points (the same seed, the same points).
    pub(crate) seed: u64,
    /// Random points: z near the initial guess (q by ±20 %, λ in ±50),
    /// b within ±10 % of nominal, Ω in `omega_range`, u and v in [−1, 1].
    pub(crate) random_points: usize,
    /// Range of the random points' Ω, rad/s.
    pub(crate) omega_range: (f64, f64),
    /// Also check at the equilibria solved from the initial guess at these
    /// speeds (a speed where the solve fails is noted in the report).
    pub(crate) equilibrium_speeds: Vec<f64>,
    /// Relative tolerance of an entry (default 1e-7).
    pub(crate) tolerance: f64,
    /// At most this many parameter columns of the b-derivatives are checked
    /// per point (evenly spread; all of them for models up to this size).
    pub(crate) max_param_columns: usize,
}

impl Default for VerifySettings {
    fn default() -> Self {
        VerifySettings {
            seed: 20261214,
            random_points: 5,
            omega_range: (1.0, 7.0),
            equilibrium_speeds: vec![2.0, 4.0],
            tolerance: 1e-7,
            max_param_columns: 64,
        }
    }
}

/// Where a function's worst error occurred.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckPoint {
    /// Which point: `random point 3`, `equilibrium at Ω = 4 rad/s`.
    pub label: String,
    /// z there.
    pub z: Vec<f64>,
    /// b there.
    pub b: Vec<f64>,
    /// Ω there, rad/s.
    pub omega: f64,
    /// Which entry of which comparison: `column 2 [1]`.
    pub entry: String,
    /// The generated value.
    pub exact: f64,
    /// The independent value it was compared with.
    pub reference: f64,
}

/// The verdict on one generated function.
#[derive(Debug, Clone, PartialEq)]
pub struct FunctionCheck {
    /// The function (a [`Model`] method name, or `jacobian symmetry`).
    pub function: &'static str,
    /// Worst relative error over every compared entry and point (as
    /// defined in the module docs; 0 if nothing was compared).
    pub worst_error: f64,
    /// Where it occurred.
    pub at: Option<CheckPoint>,
    /// The tolerance it is judged against.
    pub tolerance: f64,
    /// Entries compared.
    pub comparisons: usize,
    /// Points where the function (or its reference) was not finite.
    pub non_finite: Vec<String>,
    /// Non-zero entries whose finite-difference reference is too noisy to
    /// judge to the tolerance (round-off of the differenced function above
    /// tolerance × the entry's size): they agree within that round-off,
    /// which is all a difference can tell.
    pub unresolved: usize,
}

impl FunctionCheck {
    /// Compared somewhere, within tolerance everywhere and finite
    /// everywhere.
    pub fn passed(&self) -> bool {
        self.comparisons > 0 && self.worst_error <= self.tolerance && self.non_finite.is_empty()
    }
}

/// The result of [`check`].
#[derive(Debug, Clone, PartialEq)]
pub struct VerifyReport {
    /// The model checked.
    pub model: &'static str,
    /// One entry per checked function, in the order of the module docs.
    pub functions: Vec<FunctionCheck>,
    /// Points used (random and equilibria).
    pub points: usize,
    /// Remarks, for instance an equilibrium speed whose solve failed.
    pub notes: Vec<String>,
}

impl VerifyReport {
    /// Every function passed.
    pub fn passed(&self) -> bool {
        self.functions.iter().all(FunctionCheck::passed)
    }

    /// The functions that failed.
    pub fn failures(&self) -> Vec<&FunctionCheck> {
        self.functions.iter().filter(|f| !f.passed()).collect()
    }
}

impl fmt::Display for VerifyReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{}: {} points", self.model, self.points)?;
        writeln!(
            f,
            "{:<22} {:>10} {:>10} {:>8} {:>10}  verdict",
            "function", "worst", "tolerance", "entries", "unresolved"
        )?;
        for c in &self.functions {
            let verdict = if c.passed() {
                "ok".to_string()
            } else if !c.non_finite.is_empty() {
                format!("FAILED: not finite at {}", c.non_finite.join("; "))
            } else {
                match &c.at {
                    Some(p) => format!(
                        "FAILED at {} (Ω = {}), {}: generated {:e}, reference {:e}",
                        p.label, p.omega, p.entry, p.exact, p.reference
                    ),
                    None => "FAILED".to_string(),
                }
            };
            writeln!(
                f,
                "{:<22} {:>10.1e} {:>10.0e} {:>8} {:>10}  {verdict}",
                c.function, c.worst_error, c.tolerance, c.comparisons, c.unresolved
            )?;
        }
        for n in &self.notes {
            writeln!(f, "note: {n}")?;
        }
        Ok(())
    }
}

/// The output functions, in report order after [`FUNCTIONS`] (checked for
/// models with outputs).
const OUTPUT_FUNCTIONS: [&str; 10] = [
    "outputs_z",
    "outputs_b",
    "outputs_w",
    "outputs_zz",
    "outputs_zz symmetry",
    "outputs_zb",
    "outputs_zw",
    "outputs_bb",
    "outputs_bw",
    "outputs_ww",
];

/// The functions in report order.
const FUNCTIONS: [&str; 16] = [
    "residual",
    "jacobian",
    "jacobian symmetry",
    "residual_jacobian",
    "jacobian_magnitude",
    "d_params",
    "d_omega",
    "d2_zz",
    "d2_zz symmetry",
    "jacobian_dir",
    "d2_zp",
    "d2_zw",
    "d2_pp",
    "d2_pw",
    "d2_ww",
    "jacobian_dw",
];

struct Point<const NZ: usize, const NP: usize> {
    label: String,
    z: [f64; NZ],
    b: [f64; NP],
    w: f64,
    u: [f64; NZ],
    v: [f64; NZ],
    /// A solved equilibrium (may sit where an output has a kink), not a
    /// random point.
    equilibrium: bool,
}

/// A small deterministic generator (SplitMix64), so that the points do not
/// depend on the rand crate's algorithm.
struct Mix(u64);

impl Mix {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

/// The running verdict of one function.
struct Tally {
    check: FunctionCheck,
}

impl Tally {
    fn new(function: &'static str, tolerance: f64) -> Tally {
        Tally {
            check: FunctionCheck {
                function,
                worst_error: 0.0,
                at: None,
                tolerance,
                comparisons: 0,
                non_finite: Vec::new(),
                unresolved: 0,
            },
        }
    }
}

struct Checker<'a, const NZ: usize, const NP: usize> {
    tallies: Vec<Tally>,
    point: Option<&'a Point<NZ, NP>>,
}

impl<const NZ: usize, const NP: usize> Checker<'_, NZ, NP> {
    fn tally(&mut self, function: &str) -> &mut Tally {
        let k = self.tallies.iter().position(|t| t.check.function == function).expect("a listed function");
        &mut self.tallies[k]
    }

    /// Compares arrays entrywise with the relative-with-floor measure;
    /// `exact[i]` against `reference[i]`.
    fn compare(&mut self, function: &'static str, what: &str, exact: &[f64], reference: &[f64], cols: usize) {
        self.compare_noisy(function, what, exact, reference, &vec![0.0; reference.len()], cols, false, None)
    }

    /// As [`Checker::compare`], with `noise` the size of the round-off in
    /// the reference: a difference within it counts as agreement (so an
    /// entry that is zero up to round-off in both passes).
    /// `cols` > 1 reads the arrays as row-major matrices with that many
    /// columns: an entry's floor is then 10⁻³ of the smaller of its row's
    /// and its column's largest |reference| (rows and columns carry
    /// different units), else of the whole array's. With `fd`, entries
    /// whose reference round-off exceeds the tolerance are counted as
    /// unresolved. `units`, where given, is each entry's natural size (see
    /// the module docs), which sets a second floor.
    #[allow(clippy::too_many_arguments)]
    fn compare_noisy(
        &mut self,
        function: &'static str,
        what: &str,
        exact: &[f64],
        reference: &[f64],
        noise: &[f64],
        cols: usize,
        fd: bool,
        units: Option<&[f64]>,
    ) {
        let p = self.point.expect("a current point");
        let label = p.label.clone();
        let t = self.tally(function);
        if let Some(i) = exact.iter().chain(reference).position(|x| !x.is_finite()) {
            let which = if i < exact.len() { "generated" } else { "reference" };
            t.check.non_finite.push(format!("{label} ({what}, {which} value)"));
            return;
        }
        let fl = floors(reference, cols, units);
        let tol = t.check.tolerance;
        for (i, (g, w)) in exact.iter().zip(reference).enumerate() {
            // Within the reference's round-off counts as agreement.
            let denom = w.abs().max(fl[i]).max(1e-300);
            let err = if g == w { 0.0 } else { ((g - w).abs() - noise[i]).max(0.0) / denom };
            t.check.comparisons += 1;
            // A value the difference cannot judge to the tolerance (a zero
            // within the round-off is consistent both ways, not counted).
            if fd && noise[i] > tol * denom && g.abs() > noise[i] {
                t.check.unresolved += 1;
            }
            if err > t.check.worst_error || t.check.at.is_none() {
                t.check.worst_error = err;
                t.check.at = Some(CheckPoint {
                    label: label.clone(),
                    z: p.z.to_vec(),
                    b: p.b.to_vec(),
                    omega: p.w,
                    entry: format!("{what} [{i}]"),
                    exact: *g,
                    reference: *w,
                });
            }
        }
    }

    /// Compares with the best of three Richardson differences of `f` at
    /// steps h, h/4, h/16 (the one closest to `exact`): a wrong derivative
    /// disagrees at every step, a right one agrees where truncation and
    /// round-off are both small.
    fn compare_fd(
        &mut self,
        function: &'static str,
        what: &str,
        exact: &[f64],
        f: &dyn Fn(f64) -> Vec<f64>,
        h: f64,
        cols: usize,
        units: &[f64],
    ) {
        self.compare_fd_sized(function, what, exact, f, h, cols, units, &[]);
    }

    /// As [`Checker::compare_fd`], where `f`'s entries are computed from
    /// terms of the natural sizes `f_sizes` (their round-off is a few ulps
    /// of those, not of their values, which may cancel to zero).
    #[allow(clippy::too_many_arguments)]
    fn compare_fd_sized(
        &mut self,
        function: &'static str,
        what: &str,
        exact: &[f64],
        f: &dyn Fn(f64) -> Vec<f64>,
        h: f64,
        cols: usize,
        units: &[f64],
        f_sizes: &[f64],
    ) {
        let mut best: Option<(f64, Vec<f64>, Vec<f64>)> = None;
        for k in 0..3 {
            let (d, noise) = richardson(f, h / 4f64.powi(k), f_sizes);
            let fl = floors(&d, cols, Some(units));
            // The step is chosen by the raw difference, before any
            // round-off allowance (else the noisiest step could win by
            // its larger allowance).
            let err = exact.iter().zip(&d).zip(&fl).fold(0.0_f64, |m, ((g, w), f)| {
                let e = (g - w).abs() / w.abs().max(*f).max(1e-300);
                if e.is_nan() {
                    f64::INFINITY
                } else {
                    m.max(e)
                }
            });
            if best.as_ref().is_none_or(|(e, _, _)| err < *e) {
                best = Some((err, d, noise));
            }
        }
        let (_, d, noise) = best.expect("three steps");
        self.compare_noisy(function, what, exact, &d, &noise, cols, true, Some(units));
    }
}

/// The floor of each entry (see [`Checker::compare_noisy`]): from its row
/// and column (or its array), and, with `units`, from the array's largest
/// entry in natural units.
fn floors(reference: &[f64], cols: usize, units: Option<&[f64]>) -> Vec<f64> {
    let n = reference.len();
    let mut fl = if cols <= 1 || n % cols != 0 {
        let scale = reference.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        vec![1e-3 * scale; n]
    } else {
        let rows = n / cols;
        let row_max: Vec<f64> = (0..rows)
            .map(|r| reference[r * cols..(r + 1) * cols].iter().fold(0.0_f64, |m, x| m.max(x.abs())))
            .collect();
        let col_max: Vec<f64> =
            (0..cols).map(|c| (0..rows).fold(0.0_f64, |m, r| m.max(reference[r * cols + c].abs()))).collect();
        (0..n).map(|i| 1e-3 * row_max[i / cols].min(col_max[i % cols])).collect()
    };
    if let Some(u) = units.filter(|u| u.len() == n) {
        let scale = reference
            .iter()
            .zip(u)
            .filter(|(_, u)| **u > 0.0 && u.is_finite())
            .fold(0.0_f64, |m, (x, u)| m.max(x.abs() / u));
        if scale.is_finite() {
            for (f, u) in fl.iter_mut().zip(u) {
                if u.is_finite() {
                    *f = f.max(1e-6 * scale * u);
                }
            }
        }
    }
    fl
}

/// The natural sizes at one point (see the module docs): of each equation
/// of F (`equation`), of each entry of z, of each parameter and of Ω.
struct Sizes<const NZ: usize, const NP: usize> {
    equation: [f64; NZ],
    z: [f64; NZ],
    b: [f64; NP],
    omega: f64,
}

impl<const NZ: usize, const NP: usize> Sizes<NZ, NP> {
    fn at<M: Model<NZ, NP>>(p: &Point<NZ, NP>, mag: &[[f64; NZ]; NZ]) -> Self {
        let nq = M::NQ;
        let length_scale = crate::solve::scales::<M, NZ, NP>(&p.z).1;
        let mut z: [f64; NZ] = std::array::from_fn(|i| match M::COORDINATES.get(i) {
            Some(c) if c.kind == crate::model::CoordKind::Angle => 1.0,
            Some(_) => length_scale.max(p.z[i].abs()),
            None => 0.0,
        });
        // A multiplier's size: the force whose terms balance the largest
        // generalized force of the coordinates (or its own value).
        let force = (0..nq).fold(0.0_f64, |m, r| m.max((0..nq).fold(0.0_f64, |a, c| a.max(mag[r][c] * z[c]))));
        for c in nq..NZ {
            let coupling = (0..nq).fold(0.0_f64, |m, r| m.max(mag[r][c]));
            let s = if coupling > 0.0 { force / coupling } else { 0.0 };
            z[c] = p.z[c].abs().max(s);
            if !(z[c] > 0.0 && z[c].is_finite()) {
                z[c] = 1.0;
            }
        }
        let equation = std::array::from_fn(|r| (0..NZ).fold(0.0_f64, |m, c| m.max(mag[r][c] * z[c])));
        let b = std::array::from_fn(|k| {
            let x = p.b[k].abs().max(zero_shift(&M::PARAMETERS[k]));
            if x > 0.0 {
                x
            } else {
                1.0
            }
        });
        Sizes { equation, z, b, omega: p.w.abs().max(1.0) }
    }

    /// Σ |v_a| / z_a: the natural size of a direction in z.
    fn direction(&self, v: &[f64; NZ]) -> f64 {
        v.iter().zip(&self.z).map(|(a, s)| a.abs() / s).sum()
    }

    /// Each equation's size times `per` (a vector entry per equation).
    fn vector(&self, per: f64) -> Vec<f64> {
        self.equation.iter().map(|w| w * per).collect()
    }

    /// Row-major NZ × `cols`: equation size times `col(c)`.
    fn matrix(&self, cols: usize, col: &dyn Fn(usize) -> f64) -> Vec<f64> {
        self.equation.iter().flat_map(|w| (0..cols).map(|c| w * col(c)).collect::<Vec<_>>()).collect()
    }
}

/// d/dt f(t) at t = 0 by central differences with one Richardson step,
/// (4 D(h/2) − D(h)) / 3, truncation error O(h⁴); with the size of each
/// entry's round-off, 64 ε max|f_i| / (h/2) (a value is exact only to its
/// last bits, and the Richardson combination divides by about h/3).
fn richardson(f: &dyn Fn(f64) -> Vec<f64>, h: f64, f_sizes: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut size: Vec<f64> = Vec::new();
    let mut d = |h: f64| -> Vec<f64> {
        let (p, m) = (f(h), f(-h));
        if size.is_empty() {
            size = if f_sizes.len() == p.len() { f_sizes.to_vec() } else { vec![0.0; p.len()] };
        }
        for (i, (a, b)) in p.iter().zip(&m).enumerate() {
            size[i] = size[i].max(a.abs()).max(b.abs());
        }
        p.iter().zip(&m).map(|(a, b)| (a - b) / (2.0 * h)).collect()
    };
    let (d1, d2) = (d(h), d(h / 2.0));
    let noise = size.iter().map(|s| 64.0 * f64::EPSILON * s / (h / 2.0)).collect();
    (d1.iter().zip(&d2).map(|(a, b)| (4.0 * b - a) / 3.0).collect(), noise)
}

/// How far a parameter whose nominal is 0 is moved from it at the check's
/// points: its absolute tolerance if it has one, else 0.01 (in its unit);
/// 0 for a parameter with a non-zero nominal (it moves relatively).
fn zero_shift(p: &crate::model::Parameter) -> f64 {
    if p.nominal != 0.0 {
        return 0.0;
    }
    match p.tolerance {
        Some(t) if !t.percent && t.amount > 0.0 => t.amount,
        _ => 0.01,
    }
}

fn step(x: f64) -> f64 {
    1e-3 * (x.abs() + 1e-2)
}

fn flat<const A: usize, const B: usize>(m: &[[f64; B]; A]) -> Vec<f64> {
    m.iter().flat_map(|r| r.iter().copied()).collect()
}

/// The points of a check: random ones near the nominal parameters and the
/// initial guess, then the equilibria at the settings' speeds.
fn points<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    s: &VerifySettings,
    notes: &mut Vec<String>,
) -> Vec<Point<NZ, NP>> {
    let mut rng = Mix(s.seed);
    let mut out = Vec::new();
    let uv = |rng: &mut Mix| -> ([f64; NZ], [f64; NZ]) {
        (std::array::from_fn(|_| rng.range(-1.0, 1.0)), std::array::from_fn(|_| rng.range(-1.0, 1.0)))
    };
    for n in 0..s.random_points {
        let mut z = M::INITIAL_GUESS;
        for (i, zi) in z.iter_mut().enumerate() {
            *zi += if i < M::NQ { rng.range(-0.2, 0.2) * (zi.abs() + 0.1) } else { rng.range(-50.0, 50.0) };
        }
        let mut b = M::NOMINAL;
        for (k, bi) in b.iter_mut().enumerate() {
            // A parameter with nominal 0 (an offset) moves by its own scale.
            *bi = *bi * (1.0 + rng.range(-0.1, 0.1)) + zero_shift(&M::PARAMETERS[k]) * rng.range(-1.0, 1.0);
        }
        let w = rng.range(s.omega_range.0, s.omega_range.1);
        let (u, v) = uv(&mut rng);
        out.push(Point { label: format!("random point {}", n + 1), z, b, w, u, v, equilibrium: false });
    }
    for &w in &s.equilibrium_speeds {
        match solve(model, &M::INITIAL_GUESS, &M::NOMINAL, w, &Settings::default()) {
            Ok(eq) => {
                let (u, v) = uv(&mut rng);
                out.push(Point {
                    label: format!("equilibrium at Ω = {w} rad/s"),
                    z: eq.z,
                    b: eq.b,
                    w,
                    u,
                    v,
                    equilibrium: true,
                });
            }
            Err(e) => {
                notes.push(format!("no equilibrium from the initial guess at Ω = {w} rad/s ({e}); not checked there"))
            }
        }
    }
    out
}

impl VerifySettings {
    /// The same settings with another seed of the random points.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// The same settings with `n` random points (the settings are checked as
    /// a whole by [`VerifySettings::validate`]).
    pub fn with_random_points(mut self, n: usize) -> Result<Self> {
        self.random_points = n;
        self.validate().map(|()| self)
    }

    /// The same settings with the random points' Ω in [lo, hi].
    pub fn with_omega_range(mut self, lo: f64, hi: f64) -> Result<Self> {
        self.omega_range = (lo, hi);
        self.validate().map(|()| self)
    }

    /// The same settings checking also at the equilibria at these speeds
    /// (none: only random points).
    pub fn with_equilibrium_speeds(mut self, speeds: Vec<f64>) -> Result<Self> {
        self.equilibrium_speeds = speeds;
        self.validate().map(|()| self)
    }

    /// The same settings with another relative tolerance, in (0, 1).
    pub fn with_tolerance(mut self, tolerance: f64) -> Result<Self> {
        self.tolerance = tolerance;
        self.validate().map(|()| self)
    }

    /// The same settings checking at most `n` parameter columns per point.
    pub fn with_max_param_columns(mut self, n: usize) -> Result<Self> {
        self.max_param_columns = n;
        self.validate().map(|()| self)
    }

    /// Checks the settings: a finite speed range lo < hi, finite speeds, a
    /// tolerance in (0, 1), at least one point and one parameter column,
    /// at most 10 000 points.
    pub fn validate(&self) -> Result<()> {
        let (lo, hi) = self.omega_range;
        let points = self.random_points + self.equilibrium_speeds.len();
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(Error::InvalidInput(format!(
                "verify: speed range ({lo:?}, {hi:?}) must be finite with lo < hi"
            )));
        }
        if let Some(w) = self.equilibrium_speeds.iter().find(|w| !w.is_finite()) {
            return Err(Error::InvalidInput(format!("verify: equilibrium speed {w} is not finite")));
        }
        if !(self.tolerance > 0.0 && self.tolerance < 1.0) {
            return Err(Error::InvalidInput(format!("verify: tolerance {} must be in (0, 1)", self.tolerance)));
        }
        if points == 0 || points > 10_000 || self.max_param_columns == 0 {
            return Err(Error::InvalidInput(format!(
                "verify: {points} points and {} parameter columns, expected 1 to 10 000 points and at least one column",
                self.max_param_columns
            )));
        }
        Ok(())
    }
}

/// Checks every generated function of `model` (see the module docs), or
/// [`Error::InvalidInput`] for bad settings.
pub fn check<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    s: &VerifySettings,
) -> Result<VerifyReport> {
    s.validate()?;
    let mut notes = Vec::new();
    let pts = points(model, s, &mut notes);
    Ok(check_at(model, s, &pts, notes))
}

/// [`check`] at the points `pts`, with the notes gathered so far.
fn check_at<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    s: &VerifySettings,
    pts: &[Point<NZ, NP>],
    mut notes: Vec<String>,
) -> VerifyReport {
    let outputs: &[&'static str] = if M::OUTPUTS.is_empty() { &[] } else { &OUTPUT_FUNCTIONS };
    let tallies = FUNCTIONS
        .iter()
        .chain(outputs)
        .map(|&f| {
            // Identities the generated code must meet to round-off.
            let tol = match f {
                "residual_jacobian"
                | "jacobian symmetry"
                | "d2_zz symmetry"
                | "jacobian_magnitude"
                | "outputs_zz symmetry" => 1e-12,
                _ => s.tolerance,
            };
            Tally::new(f, tol)
        })
        .collect();
    let mut c: Checker<NZ, NP> = Checker { tallies, point: None };
    let cols: Vec<usize> = if NP <= s.max_param_columns.max(1) {
        (0..NP).collect()
    } else {
        let n = s.max_param_columns.max(1);
        (0..n).map(|i| i * NP / n).collect()
    };
    if cols.len() < NP {
        notes.push(format!("{} of {NP} parameter columns checked per point", cols.len()));
    }
    for p in pts {
        c.point = Some(p);
        let mut mag = [[0.0; NZ]; NZ];
        model.jacobian_magnitude(&p.z, &p.b, p.w, &mut mag);
        let sz = Sizes::at::<M>(p, &mag);
        check_first_order(&mut c, model, p, &mag, &sz);
        check_parameters(&mut c, model, p, &sz, &cols);
        check_directions(&mut c, model, p, &sz, &cols);
        check_speed(&mut c, model, p, &sz);
        if !M::OUTPUTS.is_empty() {
            if p.equilibrium && (!outputs_differentiable(model, p) || output_kink(model, p)) {
                // `radius(P)` with P on the axis, `speed(P)` of a point at
                // rest: the output's value is defined, its derivatives are
                // not (or are one-sided, and differences across the kink
                // are no reference). They are checked at the random
                // points, which are not special and where every output
                // must be smooth.
                notes.push(format!(
                    "outputs not differentiable at {} (a distance, radius, speed or acceleration through zero, or another kink), their derivatives checked at the other points",
                    p.label
                ));
            } else {
                check_outputs(&mut c, model, p, &sz, &cols);
            }
        }
    }
    VerifyReport {
        model: M::NAME,
        functions: c.tallies.into_iter().map(|t| t.check).collect(),
        points: pts.len(),
        notes,
    }
}

/// [`check`] and, for a model with generated kinetic terms
/// ([`crate::model::ScalarResidual::KINETIC`]), `kinetic M` and `kinetic G`: the
/// mass matrix against the second differences of the generated kinetic
/// energy T(q, q̇) in q̇ (polarization, exact for a quadratic), and the
/// gyroscopic matrix against G_ij = ∂g_i/∂q_j − ∂g_j/∂q_i with
/// g_i = ∂T/∂q̇_i at q̇ = 0 (by differences in q̇) and its q-derivatives by
/// Richardson differences, at the same points.
pub fn check_with_kinetic<M: crate::model::ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    s: &VerifySettings,
) -> Result<VerifyReport> {
    s.validate()?;
    let mut notes = Vec::new();
    let pts = points(model, s, &mut notes);
    let mut report = check_at(model, s, &pts, notes);
    if !M::KINETIC {
        return Ok(report);
    }
    let tallies = vec![Tally::new("kinetic M", 1e-10), Tally::new("kinetic G", s.tolerance)];
    let mut c: Checker<NZ, NP> = Checker { tallies, point: None };
    for p in &pts {
        c.point = Some(p);
        check_kinetic(&mut c, model, p);
    }
    report.functions.extend(c.tallies.into_iter().map(|t| t.check));
    Ok(report)
}

/// `kinetic M` and `kinetic G` at one point ([`check_with_kinetic`]).
fn check_kinetic<M: crate::model::ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    c: &mut Checker<NZ, NP>,
    m: &M,
    p: &Point<NZ, NP>,
) {
    let nq = M::NQ;
    let (mut mm, mut gg) = (vec![0.0; nq * nq], vec![0.0; nq * nq]);
    m.kinetic_generic(&p.z, &p.b, p.w, &mut mm, &mut gg);
    let t = |z: &[f64; NZ], qd: &[f64]| m.kinetic_energy_generic(z, qd, &p.b, p.w);
    // Velocities of a size at which ½ q̇ᵀMq̇ is comparable with T₀, so that
    // the differences do not drown in T₀'s round-off.
    let t0 = t(&p.z, &vec![0.0; nq]).abs();
    let mscale = (0..nq).fold(0.0_f64, |a, i| a.max(mm[i * nq + i].abs()));
    let sc = if mscale > 0.0 { (t0.max(mscale) / mscale).sqrt() } else { 1.0 };
    let e = |i: usize, j: usize, a: f64, b: f64| -> Vec<f64> {
        let mut v = vec![0.0; nq];
        v[i] += a * sc;
        v[j] += b * sc;
        v
    };
    let mut reference = vec![0.0; nq * nq];
    let mut noise = vec![0.0; nq * nq];
    for i in 0..nq {
        for j in 0..nq {
            let vals = [
                t(&p.z, &e(i, j, 1.0, 1.0)),
                t(&p.z, &e(i, j, 1.0, -1.0)),
                t(&p.z, &e(i, j, -1.0, 1.0)),
                t(&p.z, &e(i, j, -1.0, -1.0)),
            ];
            reference[i * nq + j] = (vals[0] - vals[1] - vals[2] + vals[3]) / (4.0 * sc * sc);
            noise[i * nq + j] = 64.0 * f64::EPSILON * vals.iter().map(|v| v.abs()).sum::<f64>() / (4.0 * sc * sc);
        }
    }
    c.compare_noisy("kinetic M", "M against T's second differences in q̇", &mm, &reference, &noise, nq, false, None);
    // g_i(q) = ∂T/∂q̇_i at q̇ = 0, exact as a central difference.
    let g_at = |z: &[f64; NZ]| -> Vec<f64> {
        (0..nq).map(|i| (t(z, &e(i, i, 0.5, 0.5)) - t(z, &e(i, i, -0.5, -0.5))) / (2.0 * sc)).collect()
    };
    let mut d = vec![vec![0.0; nq]; nq];
    let mut dn = vec![vec![0.0; nq]; nq];
    for j in 0..nq {
        let (col, cn) = richardson(&|h| g_at(&along(&p.z, &unit(j), h)), step(p.z[j]), &[]);
        for i in 0..nq {
            d[i][j] = col[i];
            dn[i][j] = cn[i];
        }
    }
    let gref: Vec<f64> = (0..nq * nq).map(|k| d[k / nq][k % nq] - d[k % nq][k / nq]).collect();
    let gnoise: Vec<f64> = (0..nq * nq).map(|k| dn[k / nq][k % nq] + dn[k % nq][k / nq]).collect();
    c.compare_noisy("kinetic G", "G against differences of ∂T/∂q̇ in q", &gg, &gref, &gnoise, nq, true, None);
}

/// F at (z, b, Ω) as a vector.
fn residual_at<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    w: f64,
) -> Vec<f64> {
    let mut o = [0.0; NZ];
    m.residual(z, b, w, &mut o);
    o.to_vec()
}

/// J at (z, b, Ω).
fn jacobian_at<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    w: f64,
) -> [[f64; NZ]; NZ] {
    let mut o = [[0.0; NZ]; NZ];
    m.jacobian(z, b, w, &mut o);
    o
}

/// ∂F/∂b at (z, b, Ω), on the heap.
fn d_params_at<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    w: f64,
) -> Box<[[f64; NP]; NZ]> {
    let mut o = crate::linalg::zeroed_box::<[[f64; NP]; NZ]>();
    m.d_params(z, b, w, &mut o);
    o
}

/// z + t d.
fn along<const NZ: usize>(z: &[f64; NZ], d: &[f64; NZ], t: f64) -> [f64; NZ] {
    std::array::from_fn(|i| z[i] + t * d[i])
}

/// The unit vector e_j.
fn unit<const NZ: usize>(j: usize) -> [f64; NZ] {
    std::array::from_fn(|i| if i == j { 1.0 } else { 0.0 })
}

/// b with b_k + t.
fn bump<const NP: usize>(b: &[f64; NP], k: usize, t: f64) -> [f64; NP] {
    let mut c = *b;
    c[k] += t;
    c
}

/// J v.
fn jv<const NZ: usize>(j: &[[f64; NZ]; NZ], v: &[f64; NZ]) -> Vec<f64> {
    j.iter().map(|r| r.iter().zip(v).map(|(a, b)| a * b).sum()).collect()
}

/// Π at λ = 0 against differences of V_eff, J against differences of F
/// and against Jᵀ, `residual_jacobian` against both, and the magnitude
/// bound.
fn check_first_order<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    c: &mut Checker<NZ, NP>,
    m: &M,
    p: &Point<NZ, NP>,
    mag: &[[f64; NZ]; NZ],
    sz: &Sizes<NZ, NP>,
) {
    let (z, b, w) = (&p.z, &p.b, p.w);
    // Two forms of one function agree to round-off of the terms they
    // sum: of F about max|J| (1 + max|z|) ε, of J its magnitude ε.
    let eps = 64.0 * f64::EPSILON;
    // Π at λ = 0 is ∇_q V_eff.
    let mut z0 = *z;
    z0[M::NQ..].iter_mut().for_each(|x| *x = 0.0);
    let r0 = residual_at(m, &z0, b, w);
    for j in 0..M::NQ {
        c.compare_fd(
            "residual",
            &format!("∂V_eff/∂q_{j}"),
            &r0[j..=j],
            &|t| vec![m.v_eff(&along(&z0, &unit(j), t), b, w)],
            step(z0[j]),
            1,
            &[],
        );
    }
    let jac = jacobian_at(m, z, b, w);
    for j in 0..NZ {
        let col: Vec<f64> = (0..NZ).map(|i| jac[i][j]).collect();
        c.compare_fd(
            "jacobian",
            &format!("column {j}"),
            &col,
            &|t| residual_at(m, &along(z, &unit(j), t), b, w),
            step(z[j]),
            1,
            &sz.vector(1.0 / sz.z[j]),
        );
    }
    let transpose: Vec<f64> = (0..NZ).flat_map(|i| (0..NZ).map(move |j| (i, j))).map(|(i, j)| jac[j][i]).collect();
    c.compare("jacobian symmetry", "J against Jᵀ", &flat(&jac), &transpose, NZ);
    let (mut f2, mut j2) = ([0.0; NZ], [[0.0; NZ]; NZ]);
    m.residual_jacobian(z, b, w, &mut f2, &mut j2);
    let fnoise: Vec<f64> =
        mag.iter().map(|row| eps * row.iter().zip(z).map(|(a, x)| a * (1.0 + x.abs())).sum::<f64>()).collect();
    let jnoise: Vec<f64> = flat(mag).iter().map(|a| eps * a).collect();
    c.compare_noisy("residual_jacobian", "F", &f2, &residual_at(m, z, b, w), &fnoise, 1, false, None);
    c.compare_noisy("residual_jacobian", "J", &flat(&j2), &flat(&jac), &jnoise, NZ, false, None);
    // The bound as a comparison: min(|J|, magnitude) against |J|.
    let bounded: Vec<f64> = flat(&jac).iter().zip(flat(mag)).map(|(j, g)| j.abs().min(g)).collect();
    let abs_j: Vec<f64> = flat(&jac).iter().map(|j| j.abs()).collect();
    c.compare("jacobian_magnitude", "min(|J|, magnitude) against |J|", &bounded, &abs_j, NZ);
}

/// ∂F/∂b and ∂²F/∂b² (the checked columns) against differences in b.
fn check_parameters<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    c: &mut Checker<NZ, NP>,
    m: &M,
    p: &Point<NZ, NP>,
    sz: &Sizes<NZ, NP>,
    cols: &[usize],
) {
    let (z, b, w) = (&p.z, &p.b, p.w);
    let fb = d_params_at(m, z, b, w);
    let mut fbb = crate::linalg::zeroed_box::<[[[f64; NP]; NP]; NZ]>();
    m.d2_pp(z, b, w, &mut fbb);
    for &k in cols {
        let h = step(b[k]);
        let col: Vec<f64> = (0..NZ).map(|i| fb[i][k]).collect();
        let per_b = sz.vector(1.0 / sz.b[k]);
        c.compare_fd("d_params", &format!("column {k}"), &col, &|t| residual_at(m, z, &bump(b, k, t), w), h, 1, &per_b);
        let exact: Vec<f64> = (0..NZ).flat_map(|i| (0..NP).map(move |l| (i, l))).map(|(i, l)| fbb[i][l][k]).collect();
        let units = sz.matrix(NP, &|l| 1.0 / (sz.b[l] * sz.b[k]));
        c.compare_fd(
            "d2_pp",
            &format!("slice {k}"),
            &exact,
            &|t| flat(&d_params_at(m, z, &bump(b, k, t), w)),
            h,
            NP,
            &units,
        );
    }
}

/// The directional second derivatives (F_zz[u, v] and its symmetry, ∂J/∂z·v,
/// F_zb\[v\]) against differences of J.
fn check_directions<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    c: &mut Checker<NZ, NP>,
    m: &M,
    p: &Point<NZ, NP>,
    sz: &Sizes<NZ, NP>,
    cols: &[usize],
) {
    let (z, b, w) = (&p.z, &p.b, p.w);
    let mut zz = [0.0; NZ];
    m.d2_zz(z, b, w, &p.u, &p.v, &mut zz);
    let (du, dv) = (sz.direction(&p.u), sz.direction(&p.v));
    c.compare_fd(
        "d2_zz",
        "F_zz[u, v]",
        &zz,
        &|t| jv(&jacobian_at(m, &along(z, &p.u, t), b, w), &p.v),
        1e-3,
        1,
        &sz.vector(du * dv),
    );
    let mut zz2 = [0.0; NZ];
    m.d2_zz(z, b, w, &p.v, &p.u, &mut zz2);
    c.compare("d2_zz symmetry", "F_zz[u, v] against F_zz[v, u]", &zz, &zz2, 1);
    let mut jd = [[0.0; NZ]; NZ];
    m.jacobian_dir(z, b, w, &p.v, &mut jd);
    c.compare_fd(
        "jacobian_dir",
        "∂J/∂z · v",
        &flat(&jd),
        &|t| flat(&jacobian_at(m, &along(z, &p.v, t), b, w)),
        1e-3,
        NZ,
        &sz.matrix(NZ, &|j| dv / sz.z[j]),
    );
    let mut zp = crate::linalg::zeroed_box::<[[f64; NP]; NZ]>();
    m.d2_zp(z, b, w, &p.v, &mut zp);
    for &k in cols {
        let col: Vec<f64> = (0..NZ).map(|i| zp[i][k]).collect();
        c.compare_fd(
            "d2_zp",
            &format!("column {k}"),
            &col,
            &|t| jv(&jacobian_at(m, z, &bump(b, k, t), w), &p.v),
            step(b[k]),
            1,
            &sz.vector(dv / sz.b[k]),
        );
    }
}

/// The derivatives in Ω (∂F/∂Ω, F_zΩ\[v\], F_bΩ, F_ΩΩ, ∂J/∂Ω) against
/// differences in Ω.
fn check_speed<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    c: &mut Checker<NZ, NP>,
    m: &M,
    p: &Point<NZ, NP>,
    sz: &Sizes<NZ, NP>,
) {
    let (z, b, w) = (&p.z, &p.b, p.w);
    let dv = sz.direction(&p.v);
    let mut fw = [0.0; NZ];
    m.d_omega(z, b, w, &mut fw);
    c.compare_fd("d_omega", "∂F/∂Ω", &fw, &|t| residual_at(m, z, b, w + t), step(w), 1, &sz.vector(1.0 / sz.omega));
    let mut zw = [0.0; NZ];
    m.d2_zw(z, b, w, &p.v, &mut zw);
    c.compare_fd(
        "d2_zw",
        "F_zΩ[v]",
        &zw,
        &|t| jv(&jacobian_at(m, z, b, w + t), &p.v),
        step(w),
        1,
        &sz.vector(dv / sz.omega),
    );
    let mut pw = crate::linalg::zeroed_box::<[[f64; NP]; NZ]>();
    m.d2_pw(z, b, w, &mut pw);
    c.compare_fd(
        "d2_pw",
        "F_bΩ",
        &flat(&pw),
        &|t| flat(&d_params_at(m, z, b, w + t)),
        step(w),
        NP,
        &sz.matrix(NP, &|k| 1.0 / (sz.b[k] * sz.omega)),
    );
    let mut ww = [0.0; NZ];
    m.d2_ww(z, b, w, &mut ww);
    c.compare_fd(
        "d2_ww",
        "F_ΩΩ",
        &ww,
        &|t| {
            let mut o = [0.0; NZ];
            m.d_omega(z, b, w + t, &mut o);
            o.to_vec()
        },
        step(w),
        1,
        &sz.vector(1.0 / (sz.omega * sz.omega)),
    );
    let mut jw = [[0.0; NZ]; NZ];
    m.jacobian_dw(z, b, w, &mut jw);
    c.compare_fd(
        "jacobian_dw",
        "∂J/∂Ω",
        &flat(&jw),
        &|t| flat(&jacobian_at(m, z, b, w + t)),
        step(w),
        NZ,
        &sz.matrix(NZ, &|j| 1.0 / (sz.z[j] * sz.omega)),
    );
}

/// The outputs at (z, b, Ω) and their generated derivatives, as vectors
/// (rows of `cols` entries for the matrices).
fn outputs_at<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    w: f64,
) -> Vec<f64> {
    let mut o = vec![0.0; M::OUTPUTS.len()];
    m.outputs(z, b, w, &mut o);
    o
}

fn outputs_z_at<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    w: f64,
) -> Vec<[f64; NZ]> {
    let mut o = vec![[0.0; NZ]; M::OUTPUTS.len()];
    m.outputs_z(z, b, w, &mut o);
    o
}

fn outputs_b_at<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    w: f64,
) -> Vec<[f64; NP]> {
    let mut o = vec![[0.0; NP]; M::OUTPUTS.len()];
    m.outputs_b(z, b, w, &mut o);
    o
}

/// Y_z · v, one entry per output.
fn rows_dot<const N: usize>(rows: &[[f64; N]], v: &[f64; N]) -> Vec<f64> {
    rows.iter().map(|r| r.iter().zip(v).map(|(a, b)| a * b).sum()).collect()
}

/// Every output function against differences of the lower-order one: Y_z,
/// Y_b, Y_Ω of `outputs`; Y_zz[u, v] (and its symmetry), Y_zb\[v\], Y_zΩ\[v\]
/// of `outputs_z`·v; Y_bb, Y_bΩ of `outputs_b`; Y_ΩΩ of `outputs_w`.
/// Each output's natural size at `p` ([`Model::output_magnitudes`]; zero
/// for a model that does not give them, and where not finite).
fn output_sizes<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(m: &M, p: &Point<NZ, NP>) -> Vec<f64> {
    let mut out = vec![0.0; M::OUTPUTS.len()];
    m.output_magnitudes(&p.z, &p.b, p.w, &mut out);
    out.iter().map(|&s| if s.is_finite() { s } else { 0.0 }).collect()
}

/// Whether every output has finite values and first derivatives at `p`.
fn outputs_differentiable<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(m: &M, p: &Point<NZ, NP>) -> bool {
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    finite(&outputs_at(m, &p.z, &p.b, p.w))
        && outputs_z_at(m, &p.z, &p.b, p.w).iter().all(|r| finite(r))
        && outputs_b_at(m, &p.z, &p.b, p.w).iter().all(|r| finite(r))
}

/// Whether an output has a kink at `p` along some coordinate (|x| at
/// x ≈ 0, a norm through zero): one-sided differences of opposite sign
/// that shrink like the step (linearly), where at a smooth extremum they
/// would shrink like its square.
fn output_kink<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(m: &M, p: &Point<NZ, NP>) -> bool {
    let y0 = outputs_at(m, &p.z, &p.b, p.w);
    let sides = |j: usize, h: f64| {
        let (yp, ym) =
            (outputs_at(m, &along(&p.z, &unit(j), h), &p.b, p.w), outputs_at(m, &along(&p.z, &unit(j), -h), &p.b, p.w));
        (0..y0.len())
            .map(|k| ((yp[k] - y0[k]).abs() + (y0[k] - ym[k]).abs(), (yp[k] - ym[k]).abs()))
            .collect::<Vec<_>>()
    };
    (0..NZ).any(|j| {
        let h = step(p.z[j]);
        let (wide, narrow) = (sides(j, h), sides(j, h / 8.0));
        wide.iter().zip(&narrow).any(|(&(s, d), &(s8, d8))| {
            let opposite = s > 0.0 && d < 0.5 * s && s8 > 0.0 && d8 < 0.5 * s8;
            opposite && s < 16.0 * s8
        })
    })
}

fn check_outputs<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    c: &mut Checker<NZ, NP>,
    m: &M,
    p: &Point<NZ, NP>,
    sz: &Sizes<NZ, NP>,
    cols: &[usize],
) {
    let (z, b, w) = (&p.z, &p.b, p.w);
    let ny = M::OUTPUTS.len();
    // Each output's natural size (the size of the terms it is made of), so
    // that an output that is zero by cancellation (the moment of a pin
    // about its free axis) is judged by the size of its terms.
    let size = output_sizes(m, p);
    let per = |d: f64| -> Vec<f64> { size.iter().map(|s| s / d).collect() };
    let per_b = |d: f64| -> Vec<f64> { size.iter().flat_map(|s| sz.b.iter().map(move |bl| s / (bl * d))).collect() };
    let (du, dv) = (sz.direction(&p.u), sz.direction(&p.v));
    let yz = outputs_z_at(m, z, b, w);
    for j in 0..NZ {
        let col: Vec<f64> = yz.iter().map(|r| r[j]).collect();
        let f = |t: f64| outputs_at(m, &along(z, &unit(j), t), b, w);
        c.compare_fd_sized("outputs_z", &format!("column {j}"), &col, &f, step(z[j]), 1, &per(sz.z[j]), &size);
    }
    let yb = outputs_b_at(m, z, b, w);
    let mut ybb = vec![[[0.0; NP]; NP]; ny];
    m.outputs_bb(z, b, w, &mut ybb);
    for &k in cols {
        let col: Vec<f64> = yb.iter().map(|r| r[k]).collect();
        let h = step(b[k]);
        let f = |t: f64| outputs_at(m, z, &bump(b, k, t), w);
        c.compare_fd_sized("outputs_b", &format!("column {k}"), &col, &f, h, 1, &per(sz.b[k]), &size);
        let exact: Vec<f64> = ybb.iter().flat_map(|s| (0..NP).map(move |l| s[l][k])).collect();
        let f = |t: f64| outputs_b_at(m, z, &bump(b, k, t), w).concat();
        c.compare_fd_sized("outputs_bb", &format!("slice {k}"), &exact, &f, h, NP, &per_b(sz.b[k]), &per_b(1.0));
    }
    let mut yw = vec![0.0; ny];
    m.outputs_w(z, b, w, &mut yw);
    let f = |t: f64| outputs_at(m, z, b, w + t);
    c.compare_fd_sized("outputs_w", "∂Y/∂Ω", &yw, &f, step(w), 1, &per(sz.omega), &size);
    let mut zz = vec![0.0; ny];
    m.outputs_zz(z, b, w, &p.u, &p.v, &mut zz);
    let f = |t: f64| rows_dot(&outputs_z_at(m, &along(z, &p.u, t), b, w), &p.v);
    c.compare_fd_sized("outputs_zz", "Y_zz[u, v]", &zz, &f, 1e-3, 1, &per(1.0 / (du * dv)), &per(1.0 / dv));
    let mut zz2 = vec![0.0; ny];
    m.outputs_zz(z, b, w, &p.v, &p.u, &mut zz2);
    // Both sides are generated: each carries round-off of a few ulps of
    // its natural size.
    let units = per(1.0 / (du * dv));
    let noise: Vec<f64> = units.iter().map(|u| 64.0 * f64::EPSILON * u).collect();
    c.compare_noisy("outputs_zz symmetry", "Y_zz[u, v] against Y_zz[v, u]", &zz, &zz2, &noise, 1, false, Some(&units));
    let mut zb = vec![[0.0; NP]; ny];
    m.outputs_zb(z, b, w, &p.v, &mut zb);
    for &k in cols {
        let col: Vec<f64> = zb.iter().map(|r| r[k]).collect();
        let f = |t: f64| rows_dot(&outputs_z_at(m, z, &bump(b, k, t), w), &p.v);
        c.compare_fd_sized(
            "outputs_zb",
            &format!("column {k}"),
            &col,
            &f,
            step(b[k]),
            1,
            &per(sz.b[k] / dv),
            &per(1.0 / dv),
        );
    }
    let mut zw = vec![0.0; ny];
    m.outputs_zw(z, b, w, &p.v, &mut zw);
    let f = |t: f64| rows_dot(&outputs_z_at(m, z, b, w + t), &p.v);
    c.compare_fd_sized("outputs_zw", "Y_zΩ[v]", &zw, &f, step(w), 1, &per(sz.omega / dv), &per(1.0 / dv));
    let mut bw = vec![[0.0; NP]; ny];
    m.outputs_bw(z, b, w, &mut bw);
    let f = |t: f64| outputs_b_at(m, z, b, w + t).concat();
    c.compare_fd_sized("outputs_bw", "Y_bΩ", &bw.concat(), &f, step(w), NP, &per_b(sz.omega), &per_b(1.0));
    let mut ww = vec![0.0; ny];
    m.outputs_ww(z, b, w, &mut ww);
    let f = |t: f64| {
        let mut o = vec![0.0; ny];
        m.outputs_w(z, b, w + t, &mut o);
        o
    };
    c.compare_fd_sized("outputs_ww", "Y_ΩΩ", &ww, &f, step(w), 1, &per(sz.omega * sz.omega), &per(1.0 / sz.omega));
}

/// Every generated function's values at three fixed, non-special points
/// (perturbed initial guesses with λ ≠ 0, parameters off nominal, Ω = 3.1
/// and two others), one line each: `MODEL FUNCTION INDEX VALUE` with 17
/// significant digits. Any generator change that alters a value shows in a
/// comparison of two such texts ([`compare_golden`]).
pub fn golden_values<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(model: &M) -> String {
    let m = model;
    let mut out = String::new();
    for (p, w) in [(0usize, 3.1), (1, 0.7), (2, 5.3)] {
        let shift = 0.05 * (p as f64 + 1.0);
        let z: [f64; NZ] = std::array::from_fn(|i| {
            M::INITIAL_GUESS[i] + shift * (i as f64 + 1.0) + if i >= M::NQ { 7.0 } else { 0.0 }
        });
        let b: [f64; NP] = std::array::from_fn(|k| {
            M::NOMINAL[k] * (1.0 + 0.01 * (k + p) as f64)
                + zero_shift(&M::PARAMETERS[k]) * 0.5 * (1.0 + (k + p) as f64) / (NP as f64)
        });
        let u: [f64; NZ] = std::array::from_fn(|i| 0.3 - 0.1 * i as f64);
        let v: [f64; NZ] = std::array::from_fn(|i| 0.2 + 0.15 * i as f64);
        let tag = if p == 0 { String::new() } else { format!("@{p}") };
        let mut emit = |f: &str, vals: &[f64]| {
            use fmt::Write;
            for (i, x) in vals.iter().enumerate() {
                let _ = writeln!(out, "{} {f}{tag} {i} {x:.17e}", M::NAME);
            }
        };
        emit("v_eff", &[m.v_eff(&z, &b, w)]);
        let mut r = [0.0; NZ];
        m.residual(&z, &b, w, &mut r);
        emit("residual", &r);
        let mut j = [[0.0; NZ]; NZ];
        m.jacobian(&z, &b, w, &mut j);
        emit("jacobian", &flat(&j));
        let mut f2 = [0.0; NZ];
        m.residual_jacobian(&z, &b, w, &mut f2, &mut j);
        emit("residual_jacobian.f", &f2);
        emit("residual_jacobian.j", &flat(&j));
        m.jacobian_magnitude(&z, &b, w, &mut j);
        emit("jacobian_magnitude", &flat(&j));
        let mut fb = crate::linalg::zeroed_box::<[[f64; NP]; NZ]>();
        m.d_params(&z, &b, w, &mut fb);
        emit("d_params", &flat(&fb));
        m.d_omega(&z, &b, w, &mut r);
        emit("d_omega", &r);
        m.d2_zz(&z, &b, w, &u, &v, &mut r);
        emit("d2_zz", &r);
        m.jacobian_dir(&z, &b, w, &v, &mut j);
        emit("jacobian_dir", &flat(&j));
        m.d2_zp(&z, &b, w, &v, &mut fb);
        emit("d2_zp", &flat(&fb));
        let mut pp = crate::linalg::zeroed_box::<[[[f64; NP]; NP]; NZ]>();
        m.d2_pp(&z, &b, w, &mut pp);
        emit("d2_pp", &pp.iter().flat_map(|a| a.iter().flat_map(|c| c.iter().copied())).collect::<Vec<_>>());
        m.d2_zw(&z, &b, w, &v, &mut r);
        emit("d2_zw", &r);
        m.d2_pw(&z, &b, w, &mut fb);
        emit("d2_pw", &flat(&fb));
        m.d2_ww(&z, &b, w, &mut r);
        emit("d2_ww", &r);
        m.jacobian_dw(&z, &b, w, &mut j);
        emit("jacobian_dw", &flat(&j));
        if !M::OUTPUTS.is_empty() {
            golden_outputs(m, &z, &b, w, &u, &v, &mut emit);
        }
    }
    out
}

/// The output functions' golden values at one point.
fn golden_outputs<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    w: f64,
    u: &[f64; NZ],
    v: &[f64; NZ],
    emit: &mut dyn FnMut(&str, &[f64]),
) {
    let ny = M::OUTPUTS.len();
    let mut y = vec![0.0; ny];
    m.outputs(z, b, w, &mut y);
    emit("outputs", &y);
    emit("outputs_z", &outputs_z_at(m, z, b, w).concat());
    emit("outputs_b", &outputs_b_at(m, z, b, w).concat());
    m.outputs_w(z, b, w, &mut y);
    emit("outputs_w", &y);
    m.outputs_zz(z, b, w, u, v, &mut y);
    emit("outputs_zz", &y);
    let mut rows = vec![[0.0; NP]; ny];
    m.outputs_zb(z, b, w, v, &mut rows);
    emit("outputs_zb", &rows.concat());
    let mut bb = vec![[[0.0; NP]; NP]; ny];
    m.outputs_bb(z, b, w, &mut bb);
    emit("outputs_bb", &bb.iter().flat_map(|a| a.iter().flat_map(|c| c.iter().copied())).collect::<Vec<_>>());
    m.outputs_zw(z, b, w, v, &mut y);
    emit("outputs_zw", &y);
    m.outputs_bw(z, b, w, &mut rows);
    emit("outputs_bw", &rows.concat());
    m.outputs_ww(z, b, w, &mut y);
    emit("outputs_ww", &y);
}

/// The outcome of [`compare_golden`].
#[derive(Debug, Clone, PartialEq)]
pub struct GoldenComparison {
    /// Entries compared (the shorter text's count).
    pub compared: usize,
    /// One line per value that differs by more than the tolerance, or per
    /// structural difference (a missing, extra or reordered entry, an
    /// unreadable line).
    pub mismatches: Vec<String>,
}

impl GoldenComparison {
    /// No mismatch.
    pub fn passed(&self) -> bool {
        self.mismatches.is_empty()
    }
}

/// Compares two texts of [`golden_values`] entry by entry: each value must
/// agree to `rel` relative (1e-13 in spintol's own tests), and be finite.
pub fn compare_golden(expected: &str, now: &str, rel: f64) -> GoldenComparison {
    let parse = |s: &str| -> Vec<std::result::Result<(String, f64), String>> {
        s.lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .map(|l| match l.rsplit_once(' ') {
                Some((key, val)) => val.parse().map(|v| (key.to_string(), v)).map_err(|_| l.to_string()),
                None => Err(l.to_string()),
            })
            .collect()
    };
    let (old, new) = (parse(expected), parse(now));
    let mut mismatches = Vec::new();
    if old.len() != new.len() {
        mismatches.push(format!("{} values expected, {} now", old.len(), new.len()));
    }
    let compared_all = old.len().min(new.len());
    for (a, b) in old.iter().zip(&new) {
        match (a, b) {
            (Ok((ka, va)), Ok((kb, vb))) => {
                if ka != kb {
                    mismatches.push(format!("entry `{ka}` expected, `{kb}` now"));
                } else if !vb.is_finite() || !va.is_finite() {
                    mismatches.push(format!("{kb}: not finite (expected {va}, now {vb})"));
                } else if !((va - vb).abs() <= rel * va.abs().max(1e-300) || va == vb) {
                    mismatches.push(format!(
                        "{kb}: expected {va:e}, now {vb:e} (relative difference {:.1e})",
                        ((va - vb) / va).abs()
                    ));
                }
            }
            (Err(l), _) | (_, Err(l)) => mismatches.push(format!("unreadable line `{l}`")),
        }
    }
    GoldenComparison { compared: compared_all, mismatches }
}
