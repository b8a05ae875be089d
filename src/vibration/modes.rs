//! Small vibrations about a dynamic equilibrium (SPEC §9): the linearized
//! motion M ẍ + G ẋ + K x + Φ_qᵀ μ = 0, Φ_q x = 0, reduced to the
//! constraint manifold with an orthonormal null-space basis N of Φ_q,
//! massless directions condensed statically, and the quadratic eigenproblem
//! (s² M̃ + s G̃ + K̃) φ = 0 solved in the mass-normalised coordinates
//! y = Lᵀ x (M̃ = L Lᵀ): symmetric eigenvalues of K̂ = L⁻¹ K̃ L⁻ᵀ without
//! gyroscopic coupling, else the eigenvalues of the first-order form
//! [0 I; −K̂ −Ĝ], each refined by Newton's method on the pencil.

use crate::error::{Error, NoModesReason, Result};
use crate::kinds::Stability;
use crate::model::{ModelInfo, ScalarResidual};
use crate::solve::stability::{classify, null_space};
use crate::solve::Equilibrium;
use nalgebra::{Complex, DMatrix, DVector, SymmetricEigen};

/// A complex number.
pub type C64 = Complex<f64>;

/// What a mode does, from its eigenvalue s.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModeKind {
    /// s = ±iω: an oscillation at frequency ω.
    Oscillation,
    /// s real and positive: the state moves away without oscillating.
    Divergence,
    /// Complex s with a positive real part: an oscillation that grows.
    Flutter,
    /// s = 0 to working precision: a zero-stiffness direction (a critical
    /// speed or a bifurcation).
    Neutral,
}

/// One mode of the linearized motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    /// The eigenvalue s (1/s); the mode moves as Re(φ e^{st}).
    pub s: C64,
    /// |Im s| in rad/s: the frequency in the rotating frame.
    pub frequency: f64,
    /// Re s in 1/s: positive for a divergent or fluttering mode.
    pub growth: f64,
    /// What the mode does.
    pub kind: ModeKind,
    /// The mode shape by free coordinate (the model's order), its largest
    /// component 1: amplitude and phase of each coordinate.
    pub shape: Vec<C64>,
    /// Whether another mode has the same eigenvalue (to 10⁻⁸ relative):
    /// its shape is one of a plane of shapes and its derivative is not
    /// defined alone.
    pub repeated: bool,
    /// How much of a circular whirl about the spin axis the mode is, in
    /// the rotating frame: Im(φᴴGφ) / (2|Ω| φᴴMφ), +1 for a point mass
    /// circling with the spin, −1 against it, 0 for a motion without
    /// gyroscopic coupling (a planar mechanism, Ω = 0). With several
    /// rates G holds them all and the ratio mixes them.
    pub whirl_ratio: f64,
    /// A forward or backward whirl, where |whirl_ratio| ≥ 0.9.
    pub whirl: Option<Whirl>,
}

/// The sense of a whirl about the spin axis, relative to the spin.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Whirl {
    /// With the spin: seen from the inertial frame at ω + |Ω|.
    Forward,
    /// Against the spin: seen from the inertial frame at |ω − |Ω||.
    Backward,
}

impl Mode {
    /// Whether the mode has a frequency (oscillation or flutter).
    pub fn oscillates(&self) -> bool {
        matches!(self.kind, ModeKind::Oscillation | ModeKind::Flutter)
    }

    /// The frequency in Hz.
    pub fn hz(&self) -> f64 {
        self.frequency / std::f64::consts::TAU
    }

    /// The frequency of a whirl as seen from the inertial frame: ω + |Ω|
    /// forward, |ω − |Ω|| backward (None for a mode that is not a whirl).
    pub fn inertial_frequency(&self, omega: f64) -> Option<f64> {
        match self.whirl? {
            Whirl::Forward => Some(self.frequency + omega.abs()),
            Whirl::Backward => Some((self.frequency - omega.abs()).abs()),
        }
    }

    /// The frequency as an order of the spin rate Ω: ω / |Ω| (infinite at
    /// Ω = 0, and 0 for a mode without frequency).
    pub fn order(&self, omega: f64) -> f64 {
        if self.frequency == 0.0 {
            0.0
        } else {
            self.frequency / omega.abs()
        }
    }
}

/// The modes of an equilibrium and the stability verdict they decide.
#[derive(Debug, Clone, PartialEq)]
pub struct Modes {
    /// The spin rate, rad/s.
    pub omega: f64,
    /// The modes, by ascending frequency (divergent modes, frequency 0,
    /// first, by growth). A flutter quadruple s, s̄, −s, −s̄ is one mode
    /// (the growing one); a conjugate pair ±iω is one mode.
    pub modes: Vec<Mode>,
    /// The complete verdict: the stiffness's (constrained Hessian) where it
    /// decides, the eigenvalues' where it cannot (SPEC §9).
    pub verdict: Stability,
    /// Whether the reduced gyroscopic matrix is non-zero (relative to the
    /// frequencies).
    pub gyroscopic: bool,
    /// Massless directions condensed statically.
    pub condensed: usize,
    /// The names of the model's coordinates.
    pub info: ModelInfo,
}

impl Modes {
    /// The frequencies, rad/s, in [`Modes::modes`] order.
    pub fn frequencies(&self) -> Vec<f64> {
        self.modes.iter().map(|m| m.frequency).collect()
    }

    /// The indices of the modes that have a frequency (oscillating or
    /// fluttering), ascending in frequency: the ranks the Campbell diagram
    /// and the frequency Monte Carlo count by.
    pub fn oscillating(&self) -> Vec<usize> {
        (0..self.modes.len()).filter(|&i| self.modes[i].oscillates()).collect()
    }
}

/// M and G of the free coordinates at (z, b, Ω), NQ × NQ each.
pub fn kinetic_matrices<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    omega: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    if !M::KINETIC {
        return Err(Error::NoModes { omega, reason: NoModesReason::NotGenerated });
    }
    let nq = M::INFO.nq();
    let (mut m, mut g) = (vec![0.0; nq * nq], vec![0.0; nq * nq]);
    model.kinetic_generic(z, b, omega, &mut m, &mut g);
    if m.iter().chain(&g).any(|x| !x.is_finite()) {
        return Err(Error::NoModes { omega, reason: NoModesReason::NonFinite });
    }
    Ok((DMatrix::from_row_slice(nq, nq, &m), DMatrix::from_row_slice(nq, nq, &g)))
}

/// The modes of the solved equilibrium `eq` ([`Error::NoModes`] when the
/// model has no kinetic terms or the reduction fails, with the reason).
pub fn modes<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    eq: &Equilibrium<NZ, NP>,
) -> Result<Modes> {
    let (m, g) = kinetic_matrices(model, &eq.z, &eq.b, eq.omega)?;
    let j = DMatrix::from_fn(NZ, NZ, |r, c| eq.jacobian()[r][c]);
    let verdict = classify(eq.jacobian(), M::INFO.nq()).verdict;
    modes_of(&m, &g, &j, M::INFO.nq(), eq.omega, verdict, M::INFO)
}

/// The complete verdict at (z, b, Ω) from the stiffness's `verdict`: an
/// even non-zero number of negative directions decided by the modes; left
/// as it is without kinetic terms or where the modes cannot be computed
/// (then it stays [`Stability::Undecided`], which says so).
pub fn decide_at<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    omega: f64,
    verdict: Stability,
) -> Stability {
    if !matches!(verdict, Stability::Undecided { .. } | Stability::Critical) || !M::KINETIC {
        return verdict;
    }
    modes_at(model, z, b, omega).map_or(verdict, |md| md.verdict)
}

/// The modes at a state (z, Ω) that is not a solved [`Equilibrium`] (a
/// branch point): J computed there.
pub fn modes_at<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    omega: f64,
) -> Result<Modes> {
    let (m, g) = kinetic_matrices(model, z, b, omega)?;
    let mut jac = Box::new([[0.0; NZ]; NZ]);
    model.jacobian(z, b, omega, &mut jac);
    let verdict = classify(&jac, M::INFO.nq()).verdict;
    let j = DMatrix::from_fn(NZ, NZ, |r, c| jac[r][c]);
    modes_of(&m, &g, &j, M::INFO.nq(), omega, verdict, M::INFO)
}

/// The size-erased core of [`modes`]: M, G (nq × nq), the KKT matrix J
/// (nz × nz) and the stiffness's verdict.
pub fn modes_of(
    m: &DMatrix<f64>,
    g: &DMatrix<f64>,
    j: &DMatrix<f64>,
    nq: usize,
    omega: f64,
    stiffness_verdict: Stability,
    info: ModelInfo,
) -> Result<Modes> {
    let fail = |reason| Error::NoModes { omega, reason };
    if j.iter().chain(m.iter()).chain(g.iter()).any(|x| !x.is_finite()) {
        return Err(fail(NoModesReason::NonFinite));
    }
    let k = symmetric(&j.view((0, 0), (nq, nq)).into_owned());
    let a = j.view((nq, 0), (j.nrows() - nq, nq)).into_owned();
    let n = null_space(&a, nq);
    let basis = condensed_basis(&n, m, g, &k).map_err(fail)?;
    let condensed = n.ncols() - basis.ncols();
    let (mr, gr, kr) = (
        symmetric(&(basis.transpose() * m * &basis)),
        skew(&(basis.transpose() * g * &basis)),
        symmetric(&(basis.transpose() * &k * &basis)),
    );
    let dim = mr.nrows();
    if dim == 0 {
        return Ok(Modes { omega, modes: Vec::new(), verdict: stiffness_verdict, gyroscopic: false, condensed, info });
    }
    let l = mr.clone().cholesky().ok_or(fail(NoModesReason::Massless))?.l();
    let linv = l.clone().try_inverse().ok_or(fail(NoModesReason::Massless))?;
    let kh = symmetric(&(&linv * &kr * linv.transpose()));
    let gh = skew(&(&linv * &gr * linv.transpose()));
    let scale = kh.iter().fold(0.0_f64, |s, x| s.max(x.abs())).sqrt();
    let gmax = gh.iter().fold(0.0_f64, |s, x| s.max(x.abs()));
    let gyroscopic = gmax > 1e-10 * scale.max(f64::MIN_POSITIVE);
    // x = basis · L⁻ᵀ y.
    let back = &basis * linv.transpose();
    let eigen = if gyroscopic { gyroscopic_eigen(&kh, &gh, omega)? } else { symmetric_eigen(&kh) };
    if eigen.iter().any(|(s, y)| {
        !(s.re.is_finite() && s.im.is_finite()) || y.iter().any(|c| !(c.re.is_finite() && c.im.is_finite()))
    }) {
        return Err(fail(NoModesReason::NonFinite));
    }
    let mut out: Vec<Mode> = eigen.into_iter().map(|(s, y)| mode(s, &(&back.map(C64::from) * y), scale)).collect();
    if gyroscopic && omega != 0.0 {
        let (mc, gc) = (m.map(C64::from), g.map(C64::from));
        for md in out.iter_mut().filter(|md| md.kind == ModeKind::Oscillation) {
            let x = DVector::from_vec(md.shape.clone());
            let (xg, xm) = ((x.adjoint() * &gc * &x)[0], (x.adjoint() * &mc * &x)[0]);
            md.whirl_ratio = xg.im / (2.0 * omega.abs() * xm.re);
            md.whirl = if md.whirl_ratio >= 0.9 {
                Some(Whirl::Forward)
            } else if md.whirl_ratio <= -0.9 {
                Some(Whirl::Backward)
            } else {
                None
            };
        }
    }
    crate::linalg::sort_by_f64(&mut out, |md| if md.kind == ModeKind::Divergence { -md.growth } else { md.frequency });
    mark_repeated(&mut out, scale);
    let verdict = decide(stiffness_verdict, &out);
    Ok(Modes { omega, modes: out, verdict, gyroscopic, condensed, info })
}

/// The verdict: the stiffness's where it decides, the eigenvalues' for an
/// even non-zero number of negative directions.
fn decide(stiffness: Stability, modes: &[Mode]) -> Stability {
    let divergent = modes.iter().filter(|m| m.kind == ModeKind::Divergence).count();
    match stiffness {
        // A zero-stiffness direction beside a divergent one: unstable
        // whatever the zero direction does.
        Stability::Critical if divergent > 0 => Stability::Unstable { negative: divergent },
        Stability::Critical if modes.iter().any(|m| m.kind == ModeKind::Flutter) => Stability::Flutter { negative: 0 },
        Stability::Undecided { negative } => {
            if modes.iter().any(|m| m.kind == ModeKind::Divergence) {
                Stability::Unstable { negative }
            } else if modes.iter().any(|m| m.kind == ModeKind::Flutter) {
                Stability::Flutter { negative }
            } else if modes.iter().any(|m| m.kind == ModeKind::Neutral) {
                // A zero mode: the linearization does not decide.
                Stability::Critical
            } else {
                Stability::GyroscopicallyStabilized { negative }
            }
        }
        other => other,
    }
}

/// The basis of the directions that carry mass (nq × r): N itself when
/// every direction does; else, with the massless directions V_o of NᵀMN
/// condensed statically (x_o = −K_oo⁻¹ K_om x_m, which needs them free of
/// gyroscopic coupling and stiff), N (V_m − V_o K_oo⁻¹ K_om).
fn condensed_basis(
    n: &DMatrix<f64>,
    m: &DMatrix<f64>,
    g: &DMatrix<f64>,
    k: &DMatrix<f64>,
) -> std::result::Result<DMatrix<f64>, NoModesReason> {
    if n.ncols() == 0 {
        return Ok(n.clone());
    }
    let mr = symmetric(&(n.transpose() * m * n));
    let eig = SymmetricEigen::new(mr);
    let top = eig.eigenvalues.iter().fold(0.0_f64, |s, x| s.max(*x));
    if !(top > 0.0) {
        return Err(NoModesReason::Massless);
    }
    let light: Vec<usize> = (0..eig.eigenvalues.len()).filter(|&i| eig.eigenvalues[i] <= 1e-10 * top).collect();
    if light.is_empty() {
        return Ok(n.clone());
    }
    let heavy: Vec<usize> = (0..eig.eigenvalues.len()).filter(|i| !light.contains(i)).collect();
    let pick = |idx: &[usize]| n * eig.eigenvectors.select_columns(idx);
    let (vm, vo) = (pick(&heavy), pick(&light));
    let gscale = g.iter().fold(0.0_f64, |s, x| s.max(x.abs()));
    let coupling = g * &vo;
    if coupling.iter().any(|x| x.abs() > 1e-10 * gscale.max(f64::MIN_POSITIVE)) && gscale > 0.0 {
        return Err(NoModesReason::MasslessGyroscopic);
    }
    let koo = symmetric(&(vo.transpose() * k * &vo));
    let kom = vo.transpose() * k * &vm;
    let kscale = k.iter().fold(0.0_f64, |s, x| s.max(x.abs()));
    // A massless direction must be held by positive stiffness: with none
    // it is undetermined, with a negative one it runs away at once (no
    // mass to oscillate), which the reduced modes would not show.
    let smallest = SymmetricEigen::new(koo.clone()).eigenvalues.iter().fold(f64::INFINITY, |s, x| s.min(*x));
    if !(smallest > 1e-10 * kscale) {
        return Err(NoModesReason::MasslessUnstiff);
    }
    let c = koo.lu().solve(&kom).ok_or(NoModesReason::MasslessUnstiff)?;
    Ok(vm - vo * c)
}

/// Without gyroscopic coupling: s² = −λ for each eigenvalue λ of K̂.
fn symmetric_eigen(kh: &DMatrix<f64>) -> Vec<(C64, DVector<C64>)> {
    let eig = SymmetricEigen::new(kh.clone());
    (0..eig.eigenvalues.len())
        .map(|i| {
            let lam = eig.eigenvalues[i];
            let s = if lam >= 0.0 { C64::new(0.0, lam.sqrt()) } else { C64::new((-lam).sqrt(), 0.0) };
            (s, eig.eigenvectors.column(i).map(C64::from))
        })
        .collect()
}

/// With gyroscopic coupling: the eigenvalues of [0 I; −K̂ −Ĝ] with Im s > 0,
/// or real and positive, or growing (one per pair or quadruple), each
/// refined by Newton on det(s² I + s Ĝ + K̂) with the pencil's smallest
/// singular vectors.
fn gyroscopic_eigen(kh: &DMatrix<f64>, gh: &DMatrix<f64>, omega: f64) -> Result<Vec<(C64, DVector<C64>)>> {
    let n = kh.nrows();
    let mut a = DMatrix::zeros(2 * n, 2 * n);
    a.view_mut((0, n), (n, n)).fill_with_identity();
    a.view_mut((n, 0), (n, n)).copy_from(&(-kh));
    a.view_mut((n, n), (n, n)).copy_from(&(-gh));
    // nalgebra's Schur iteration with a bound (its unbounded form can loop
    // on companion-like matrices).
    let all = nalgebra::linalg::Schur::try_new(a, f64::EPSILON, 10_000)
        .ok_or(Error::NoModes { omega, reason: NoModesReason::Unsettled { frequency: f64::NAN } })?
        .complex_eigenvalues();
    let big = all.iter().fold(0.0_f64, |s, x| s.max(x.norm())).max(f64::MIN_POSITIVE);
    let tol = 1e-9 * big;
    let picked: Vec<C64> = all
        .iter()
        .copied()
        .filter(|s| {
            let (re, im) = (s.re, s.im);
            if im.abs() <= tol {
                re >= -tol && !(re.abs() <= tol && im < 0.0)
            } else if re.abs() <= tol {
                im > 0.0
            } else {
                re > 0.0 && im > 0.0
            }
        })
        .collect();
    let (kc, gc) = (kh.map(C64::from), gh.map(C64::from));
    picked
        .into_iter()
        .map(|s0| {
            let mut s = s0;
            for _ in 0..8 {
                let p = pencil(&kc, &gc, s);
                let (u, v) = smallest_singular(&p);
                let dp = &gc + DMatrix::<C64>::identity(n, n) * (s * 2.0);
                let num = (u.adjoint() * &p * &v)[0];
                let den = (u.adjoint() * dp * &v)[0];
                if den.norm() == 0.0 || !den.norm().is_finite() {
                    break;
                }
                let step = num / den;
                s -= step;
                if step.norm() <= 1e-15 * big {
                    break;
                }
            }
            if (s - s0).norm() > 1e-6 * big {
                return Err(Error::NoModes { omega, reason: NoModesReason::Unsettled { frequency: s0.im } });
            }
            let (_, v) = smallest_singular(&pencil(&kc, &gc, s));
            // A root on an axis stays there (round-off moves it off).
            let s = if s0.re.abs() <= tol {
                C64::new(0.0, s.im)
            } else if s0.im.abs() <= tol {
                C64::new(s.re, 0.0)
            } else {
                s
            };
            Ok((s, v))
        })
        .collect()
}

/// s² I + s Ĝ + K̂.
fn pencil(k: &DMatrix<C64>, g: &DMatrix<C64>, s: C64) -> DMatrix<C64> {
    let n = k.nrows();
    DMatrix::<C64>::identity(n, n) * (s * s) + g * s + k
}

/// The left and right singular vectors of the smallest singular value.
pub(crate) fn smallest_singular(p: &DMatrix<C64>) -> (DVector<C64>, DVector<C64>) {
    let svd = p.clone().svd(true, true);
    let i = (0..svd.singular_values.len())
        .fold(0, |b, i| if svd.singular_values[i] < svd.singular_values[b] { i } else { b });
    let u = svd.u.as_ref().map(|u| u.column(i).into_owned()).unwrap_or_else(|| DVector::zeros(p.nrows()));
    let v = svd.v_t.as_ref().map(|vt| vt.row(i).adjoint()).unwrap_or_else(|| DVector::zeros(p.ncols()));
    (u, v)
}

/// A mode from its eigenvalue and its shape in q.
fn mode(s: C64, x: &DVector<C64>, scale: f64) -> Mode {
    let big = (0..x.len()).fold(0, |b, i| if x[i].norm() > x[b].norm() { i } else { b });
    let shape: Vec<C64> = if x.is_empty() || x[big].norm() == 0.0 {
        x.iter().copied().collect()
    } else {
        x.iter().map(|c| c / x[big]).collect()
    };
    // |s|² below 10⁻¹⁰ of the stiffness scale: the zero of the constrained
    // Hessian's test (kinds::Stability), in frequency.
    let tiny = 1e-5 * scale.max(f64::MIN_POSITIVE);
    let kind = if s.norm() <= tiny {
        ModeKind::Neutral
    } else if s.im.abs() <= 1e-9 * s.norm() && s.re > 0.0 {
        ModeKind::Divergence
    } else if s.im.abs() <= 1e-9 * s.norm() {
        // Real and not positive: a decaying direction, zero to the
        // refinement's accuracy in a conservative system.
        ModeKind::Neutral
    } else if s.re.abs() <= 1e-9 * s.norm() {
        ModeKind::Oscillation
    } else {
        ModeKind::Flutter
    };
    Mode { s, frequency: s.im.abs(), growth: s.re, kind, shape, repeated: false, whirl_ratio: 0.0, whirl: None }
}

/// Marks modes whose eigenvalues agree to 10⁻⁸ relative.
fn mark_repeated(modes: &mut [Mode], scale: f64) {
    let n = modes.len();
    for i in 0..n {
        for j in i + 1..n {
            let size = modes[i].s.norm().max(modes[j].s.norm()).max(1e-6 * scale);
            if (modes[i].s - modes[j].s).norm() <= 1e-8 * size {
                modes[i].repeated = true;
                modes[j].repeated = true;
            }
        }
    }
}

fn symmetric(a: &DMatrix<f64>) -> DMatrix<f64> {
    (a + a.transpose()) * 0.5
}

fn skew(a: &DMatrix<f64>) -> DMatrix<f64> {
    (a - a.transpose()) * 0.5
}
