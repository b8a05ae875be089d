//! Exact sensitivities of an equilibrium, by direct differentiation of
//! F(z(b), b) = 0 (the implicit function theorem, valid where the KKT matrix
//! J = ∂F/∂z is regular), reusing the LU of J from the solve:
//!
//! ```text
//! first order:   J z_i  = −F_{b_i}                      (z_i = dz/db_i; b_i may be Ω)
//! second order:  J z_ij = −(F_{b_i b_j} + F_{z b_i} z_j + F_{z b_j} z_i + F_zz[z_i, z_j])
//! third order:   along a direction v, by Taylor arithmetic ([`third_along`])
//! ```
//!
//! where subscripts are partial derivatives (F_{z b_i} z_j is the matrix
//! ∂²F/∂z∂b_i applied to z_j, F_zz[u, v] the second derivative in z
//! contracted with u and v).
//!
//! All derivative data come from the generated functions; nothing here is a
//! finite difference.

use crate::error::Result;
use crate::model::{Model, ModelInfo, Response, ScalarResidual};
use crate::scalar::{Dual, Jet};
use crate::solve::Equilibrium;

/// First-order sensitivities of every entry of z to every parameter and to Ω.
#[derive(Debug, Clone)]
pub struct Sensitivities<const NZ: usize, const NP: usize> {
    /// `dz_db[r][k] = ∂z_r/∂b_k`.
    pub dz_db: [[f64; NP]; NZ],
    /// `dz_domega[r] = ∂z_r/∂Ω`.
    pub dz_domega: [f64; NZ],
    /// The names of the model's z and b (read by [`Sensitivities::d`]).
    pub info: ModelInfo,
    /// Which parameters' columns were computed (all by [`sensitivities`],
    /// the requested ones by [`sensitivities_to`]; the others are zero).
    pub computed: [bool; NP],
    /// `dy_db[k][l] = dY_k/db_l`, the total derivatives of the model's
    /// outputs along the equilibrium: Y_b + Y_z z_b (SPEC §8).
    pub dy_db: Vec<[f64; NP]>,
    /// `dy_domega[k] = dY_k/dΩ` = Y_Ω + Y_z z_Ω.
    pub dy_domega: Vec<f64>,
    /// The spin rate of the equilibrium, rad/s.
    pub omega: f64,
}

impl<const NZ: usize, const NP: usize> Sensitivities<NZ, NP> {
    /// ∂z/∂b of one output (a coordinate or multiplier) with respect to one
    /// parameter, by name: `s.d("theta", "L")`.
    pub fn d(&self, output: &str, param: &str) -> Result<f64> {
        let k = self.info.param_index(param)?;
        if !self.computed[k] {
            return Err(crate::error::Error::InvalidInput(format!(
                "the sensitivity to `{param}` was not computed, expected one of the parameters asked for"
            )));
        }
        match self.info.response(output)? {
            Response::Z(r) => Ok(self.dz_db[r][k]),
            Response::Output(y) => finite_output(self.dy_db[y][k], &self.info, y, self.omega),
        }
    }

    /// ∂z/∂Ω of one output, by name.
    pub fn d_omega(&self, output: &str) -> Result<f64> {
        match self.info.response(output)? {
            Response::Z(r) => Ok(self.dz_domega[r]),
            Response::Output(y) => finite_output(self.dy_domega[y], &self.info, y, self.omega),
        }
    }

    /// dY/db of a response (an entry of z or an output) over every parameter.
    pub fn gradient(&self, r: Response) -> &[f64; NP] {
        match r {
            Response::Z(i) => &self.dz_db[i],
            Response::Output(y) => &self.dy_db[y],
        }
    }
}

/// An output's derivative, or [`crate::Error::NonFinite`] where it does not
/// exist (a radius at zero).
fn finite_output(v: f64, info: &ModelInfo, y: usize, omega: f64) -> Result<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(crate::error::Error::NonFinite {
            what: "derivative of an output",
            at: crate::error::NonFiniteAt::Output(info.outputs[y].name),
            omega,
        })
    }
}

/// Second-order sensitivities for a chosen set of parameters.
#[derive(Debug, Clone)]
pub struct SecondOrder<const NZ: usize, const NP: usize> {
    /// Parameters for which `d2z_db2` is filled (others are zero).
    pub params: Vec<usize>,
    /// `d2z_db2[r][k][l] = ∂²z_r/∂b_k∂b_l`.
    pub d2z_db2: Box<[[[f64; NP]; NP]; NZ]>,
    /// `d2z_db_domega[r][k] = ∂²z_r/∂b_k∂Ω` for the same parameters.
    pub d2z_db_domega: [[f64; NP]; NZ],
    /// `d2z_domega2[r] = ∂²z_r/∂Ω²`.
    pub d2z_domega2: [f64; NZ],
    /// The names of the model's z and b (read by [`SecondOrder::d2`]).
    pub info: ModelInfo,
    /// `d2y_db2[k][i][j] = d²Y_k/db_i db_j` of the outputs (the same
    /// parameters): Y_bb + Y_zb z + Y_zz[z_i, z_j] + Y_z z_ij (SPEC §8).
    pub d2y_db2: Vec<[[f64; NP]; NP]>,
    /// `d2y_db_domega[k][i] = d²Y_k/db_i dΩ`.
    pub d2y_db_domega: Vec<[f64; NP]>,
    /// `d2y_domega2[k] = d²Y_k/dΩ²`.
    pub d2y_domega2: Vec<f64>,
    /// Ω of the equilibrium, rad/s.
    pub omega: f64,
}

impl<const NZ: usize, const NP: usize> SecondOrder<NZ, NP> {
    fn computed(&self, param: &str) -> Result<usize> {
        let k = self.info.param_index(param)?;
        if !self.params.contains(&k) {
            return Err(crate::error::Error::InvalidInput(format!(
                "second-order sensitivities to `{param}` were not computed, expected one of the parameters asked for: {}",
                self.params.iter().map(|&i| self.info.parameters[i].name).collect::<Vec<_>>().join(", ")
            )));
        }
        Ok(k)
    }

    /// ∂²z/∂b_a∂b_b of one output by name: `so.d2("theta", "L", "L")`; an
    /// error for a parameter whose second order was not computed.
    pub fn d2(&self, output: &str, a: &str, b: &str) -> Result<f64> {
        let r = self.info.response(output)?;
        let (a, b) = (self.computed(a)?, self.computed(b)?);
        self.checked(r, self.hessian(r)[a][b])
    }

    /// ∂²z/∂b∂Ω of one output by name.
    pub fn d2_domega(&self, output: &str, param: &str) -> Result<f64> {
        let k = self.computed(param)?;
        let r = self.info.response(output)?;
        self.checked(r, self.cross_omega(r)[k])
    }

    /// ∂²z/∂Ω² of one output by name.
    pub fn d2_omega2(&self, output: &str) -> Result<f64> {
        let r = self.info.response(output)?;
        let v = match r {
            Response::Z(i) => self.d2z_domega2[i],
            Response::Output(y) => self.d2y_domega2[y],
        };
        self.checked(r, v)
    }

    /// d²Y/db dΩ of a response (an entry of z or an output).
    pub fn cross_omega(&self, r: Response) -> &[f64; NP] {
        match r {
            Response::Z(i) => &self.d2z_db_domega[i],
            Response::Output(y) => &self.d2y_db_domega[y],
        }
    }

    /// `v`, or the error of an output's derivative that does not exist here.
    fn checked(&self, r: Response, v: f64) -> Result<f64> {
        match r {
            Response::Z(_) => Ok(v),
            Response::Output(y) => finite_output(v, &self.info, y, self.omega),
        }
    }

    /// d²Y/db² of a response (an entry of z or an output).
    pub fn hessian(&self, r: Response) -> &[[f64; NP]; NP] {
        match r {
            Response::Z(i) => &self.d2z_db2[i],
            Response::Output(y) => &self.d2y_db2[y],
        }
    }
}

/// First-order sensitivities: one right-hand side per parameter and one for
/// Ω, solved with the equilibrium's LU: J · ∂z/∂b_k = −∂F/∂b_k and
/// J · ∂z/∂Ω = −∂F/∂Ω.
pub fn sensitivities<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    eq: &Equilibrium<NZ, NP>,
) -> Sensitivities<NZ, NP> {
    sensitivities_where(model, eq, |_| true)
}

/// [`sensitivities`] for the parameters in `params` only (the columns of
/// the others are zero, and [`Sensitivities::d`] refuses them): what a
/// tolerance study needs, one solve per toleranced parameter (and one for
/// Ω) instead of one per parameter.
pub fn sensitivities_to<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    eq: &Equilibrium<NZ, NP>,
    params: &[usize],
) -> Sensitivities<NZ, NP> {
    sensitivities_where(model, eq, |k| params.contains(&k))
}

/// ∂z/∂Ω alone: J ∂z/∂Ω = −∂F/∂Ω (a natural sweep's tangent predictor).
pub fn dz_domega<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(model: &M, eq: &Equilibrium<NZ, NP>) -> [f64; NZ] {
    let mut fw = [0.0; NZ];
    model.d_omega(&eq.z, &eq.b, eq.omega, &mut fw);
    eq.lu.solve(&std::array::from_fn(|i| -fw[i]))
}

/// First-order sensitivities by forward-mode automatic differentiation:
/// Newton's iteration z ← z − J⁻¹ F(z; b, Ω) run in [`Dual`] numbers from
/// the solved equilibrium, with b seeded as NP dual variables (and, in a
/// second pass, Ω as one), until the derivative parts stop changing
/// (twice at a converged equilibrium: the first iteration is exact, the
/// second confirms it to rounding). It differentiates only the generic
/// residual, with none of the generated derivative functions (∂F/∂b, ∂F/∂Ω);
/// the equilibrium's factorization of the generated Jacobian serves as the
/// iteration matrix, which sets how fast it converges, not where: an
/// independent computation of what [`sensitivities`] returns, at a few
/// residual evaluations in NP + 1 directions. An error if the derivative
/// parts have not settled after 4 iterations (a wrong or ill-conditioned
/// iteration matrix).
///
/// ```
/// use spintol::models::governor::Governor;
/// use spintol::sensitivity::{by_dual_numbers, sensitivities};
/// let eq = Governor::study(4.0).equilibrium()?;
/// let (ad, exact) = (by_dual_numbers(&Governor, &eq)?, sensitivities(&Governor, &eq));
/// let (a, e) = (ad.d("d", "k")?, exact.d("d", "k")?);
/// // Both exact; they differ by rounding amplified by J's condition number
/// // (κ₁ ≈ 3.6·10⁴ here): about 10⁻¹² relative.
/// assert!((a - e).abs() <= 1e-10 * e.abs());
/// # Ok::<(), spintol::Error>(())
/// ```
pub fn by_dual_numbers<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    eq: &Equilibrium<NZ, NP>,
) -> Result<Sensitivities<NZ, NP>> {
    let b: [Dual<NP>; NP] = std::array::from_fn(|k| Dual::variable(eq.b[k], k));
    let dz_db = dual_newton(model, eq, &b, Dual::constant(eq.omega))?;
    let b1: [Dual<1>; NP] = std::array::from_fn(|k| Dual::constant(eq.b[k]));
    let dw = dual_newton(model, eq, &b1, Dual::variable(eq.omega, 0))?;
    // The outputs' total derivatives through the generic outputs alone.
    let ny = M::OUTPUTS.len();
    let zd: [Dual<NP>; NZ] = std::array::from_fn(|i| Dual { re: eq.z[i], eps: dz_db[i] });
    let mut y = vec![Dual::constant(0.0); ny];
    model.outputs_generic(&zd, &b, Dual::constant(eq.omega), &mut y);
    let zw: [Dual<1>; NZ] = std::array::from_fn(|i| Dual { re: eq.z[i], eps: dw[i] });
    let mut yw = vec![Dual::constant(0.0); ny];
    model.outputs_generic(&zw, &b1, Dual::variable(eq.omega, 0), &mut yw);
    Ok(Sensitivities {
        dz_db,
        dz_domega: std::array::from_fn(|i| dw[i][0]),
        info: eq.info,
        computed: [true; NP],
        dy_db: y.iter().map(|d| d.eps).collect(),
        dy_domega: yw.iter().map(|d| d.eps[0]).collect(),
        omega: eq.omega,
    })
}

/// The derivative parts of z after Newton's iteration in dual numbers from
/// `eq` (at most 4 iterations; each solves with the equilibrium's LU).
fn dual_newton<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize, const N: usize>(
    model: &M,
    eq: &Equilibrium<NZ, NP>,
    b: &[Dual<N>; NP],
    omega: Dual<N>,
) -> Result<[[f64; N]; NZ]> {
    let mut z: [Dual<N>; NZ] = std::array::from_fn(|i| Dual::constant(eq.z[i]));
    let mut f = [Dual::constant(0.0); NZ];
    let mut last_change = (0.0, 0.0);
    for _ in 0..4 {
        model.residual_generic(&z, b, omega, &mut f);
        let dre = eq.lu.solve(&std::array::from_fn(|i| f[i].re));
        let mut change = 0.0f64;
        let mut size = 0.0f64;
        for k in 0..N {
            let d = eq.lu.solve(&std::array::from_fn(|i| f[i].eps[k]));
            for i in 0..NZ {
                z[i].eps[k] -= d[i];
                change = change.max(d[i].abs());
                size = size.max(z[i].eps[k].abs());
            }
        }
        for i in 0..NZ {
            z[i].re -= dre[i];
        }
        if change <= 1e-13 * size || size == 0.0 {
            return Ok(std::array::from_fn(|i| z[i].eps));
        }
        last_change = (change, size);
    }
    Err(crate::error::Error::NoDerivative {
        reason: crate::error::NoDerivativeReason::DualUnsettled {
            iterations: 4,
            change: last_change.0,
            scale: last_change.1,
        },
    })
}

fn sensitivities_where<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    eq: &Equilibrium<NZ, NP>,
    wanted: impl Fn(usize) -> bool,
) -> Sensitivities<NZ, NP> {
    let mut fb = [[0.0; NP]; NZ];
    model.d_params(&eq.z, &eq.b, eq.omega, &mut fb);
    let mut dz_db = [[0.0; NP]; NZ];
    for k in 0..NP {
        if !wanted(k) {
            continue;
        }
        let rhs: [f64; NZ] = std::array::from_fn(|i| -fb[i][k]);
        if rhs.iter().all(|&x| x == 0.0) {
            continue;
        }
        let col = eq.lu.solve(&rhs);
        for i in 0..NZ {
            dz_db[i][k] = col[i];
        }
    }
    let dz_domega = dz_domega(model, eq);
    let (mut dy_db, dy_domega) = output_first(model, eq, &dz_db, &dz_domega);
    // Only the computed columns (as dz_db's): the others would hold the
    // partial ∂Y/∂b alone, not the total derivative.
    for row in &mut dy_db {
        for (k, x) in row.iter_mut().enumerate() {
            if !wanted(k) {
                *x = 0.0;
            }
        }
    }
    Sensitivities {
        dz_db,
        dz_domega,
        info: eq.info,
        computed: std::array::from_fn(wanted),
        dy_db,
        dy_domega,
        omega: eq.omega,
    }
}

/// The outputs' total first derivatives: dY/db = Y_b + Y_z z_b, dY/dΩ =
/// Y_Ω + Y_z z_Ω.
fn output_first<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    eq: &Equilibrium<NZ, NP>,
    dz_db: &[[f64; NP]; NZ],
    dz_domega: &[f64; NZ],
) -> (Vec<[f64; NP]>, Vec<f64>) {
    let ny = M::OUTPUTS.len();
    if ny == 0 {
        return (Vec::new(), Vec::new());
    }
    let (z, b, w) = (&eq.z, &eq.b, eq.omega);
    let mut yz = vec![[0.0; NZ]; ny];
    let mut yb = vec![[0.0; NP]; ny];
    let mut yw = vec![0.0; ny];
    model.outputs_z(z, b, w, &mut yz);
    model.outputs_b(z, b, w, &mut yb);
    model.outputs_w(z, b, w, &mut yw);
    for k in 0..ny {
        for l in 0..NP {
            yb[k][l] += (0..NZ).map(|j| yz[k][j] * dz_db[j][l]).sum::<f64>();
        }
        yw[k] += (0..NZ).map(|j| yz[k][j] * dz_domega[j]).sum::<f64>();
    }
    (yb, yw)
}

fn column<const NZ: usize, const NP: usize>(m: &[[f64; NP]; NZ], k: usize) -> [f64; NZ] {
    std::array::from_fn(|i| m[i][k])
}

/// The third derivative D³z[v, v, v] of the equilibrium along the
/// parameter direction `v` (Ω fixed), exactly, by Taylor arithmetic through
/// the generic residual: along b(t) = b + t v the equilibrium is
/// z(t) = z + z₁ t + z₂ t² + z₃ t³ + …, with z₁ = ∂z/∂b·v and
/// z₂ = ½ ∂²z/∂b²[v, v] known from the exact first and second order
/// (`second` must hold every parameter where v ≠ 0). Then F(z + z₁ t + z₂ t²,
/// b(t)) = F₃ t³ + O(t⁴) and J z₃ = −F₃: one residual evaluation in
/// [`Jet`]s and one solve with the equilibrium's LU. D³z[v, v, v] = 6 z₃.
pub fn third_along<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    eq: &Equilibrium<NZ, NP>,
    first: &Sensitivities<NZ, NP>,
    second: &SecondOrder<NZ, NP>,
    v: &[f64; NP],
) -> [f64; NZ] {
    third_along_all(model, eq, first, second, v, false).0
}

/// [`third_along`] and, with `outputs`, the outputs' D³Y[v, v, v] along
/// the same path: Y(z + z₁ t + z₂ t² + z₃ t³, b + t v) in [`Jet`]s.
pub fn third_along_all<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    eq: &Equilibrium<NZ, NP>,
    first: &Sensitivities<NZ, NP>,
    second: &SecondOrder<NZ, NP>,
    v: &[f64; NP],
    outputs: bool,
) -> ([f64; NZ], Vec<f64>) {
    let on: Vec<usize> = (0..NP).filter(|&k| v[k] != 0.0).collect();
    let mut z: [Jet<4>; NZ] = std::array::from_fn(|r| {
        let z1: f64 = on.iter().map(|&k| first.dz_db[r][k] * v[k]).sum();
        let z2: f64 = 0.5
            * on.iter().map(|&k| on.iter().map(|&l| second.d2z_db2[r][k][l] * v[k] * v[l]).sum::<f64>()).sum::<f64>();
        Jet { c: [eq.z[r], z1, z2, 0.0] }
    });
    let b: [Jet<4>; NP] = std::array::from_fn(|k| Jet { c: [eq.b[k], v[k], 0.0, 0.0] });
    let mut f = [Jet::constant(0.0); NZ];
    model.residual_generic(&z, &b, Jet::constant(eq.omega), &mut f);
    let z3 = eq.lu.solve(&std::array::from_fn(|i| -f[i].c[3]));
    let ny = if outputs { M::OUTPUTS.len() } else { 0 };
    let mut y = vec![Jet::constant(0.0); ny];
    if ny > 0 {
        for r in 0..NZ {
            z[r].c[3] = z3[r];
        }
        model.outputs_generic(&z, &b, Jet::constant(eq.omega), &mut y);
    }
    (std::array::from_fn(|r| 6.0 * z3[r]), y.iter().map(|j| 6.0 * j.c[3]).collect())
}

/// Exact second-order sensitivities for the parameters in `params` (all
/// pairs among them), their mixed derivatives with Ω, and ∂²z/∂Ω².
pub fn second_order<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    eq: &Equilibrium<NZ, NP>,
    first: &Sensitivities<NZ, NP>,
    params: &[usize],
) -> SecondOrder<NZ, NP> {
    let (z, b, w) = (&eq.z, &eq.b, eq.omega);
    let mut fbb = crate::linalg::zeroed_box::<[[[f64; NP]; NP]; NZ]>();
    model.d2_pp(z, b, w, &mut fbb);
    // F_zb[z_j] for every chosen j: zb[j][i][k] = Σ_m ∂²F_i/∂z_m∂b_k (z_j)_m.
    let zj: Vec<[f64; NZ]> = (0..NP).map(|k| column(&first.dz_db, k)).collect();
    let mut zb: Vec<[[f64; NP]; NZ]> = vec![[[0.0; NP]; NZ]; NP];
    for &j in params {
        model.d2_zp(z, b, w, &zj[j], &mut zb[j]);
    }
    let mut d2 = crate::linalg::zeroed_box::<[[[f64; NP]; NP]; NZ]>();
    let mut zz = [0.0; NZ];
    for (a, &i) in params.iter().enumerate() {
        for &j in &params[a..] {
            model.d2_zz(z, b, w, &zj[i], &zj[j], &mut zz);
            let rhs: [f64; NZ] = std::array::from_fn(|r| -(fbb[r][i][j] + zb[j][r][i] + zb[i][r][j] + zz[r]));
            let x = eq.lu.solve(&rhs);
            for r in 0..NZ {
                d2[r][i][j] = x[r];
                d2[r][j][i] = x[r];
            }
        }
    }
    // Mixed with Ω: J z_iΩ = −(F_{b_i Ω} + F_{z b_i} z_Ω + F_{zΩ} z_i + F_zz[z_i, z_Ω]).
    let zw = first.dz_domega;
    let mut fbw = [[0.0; NP]; NZ];
    model.d2_pw(z, b, w, &mut fbw);
    let mut zb_w = [[0.0; NP]; NZ];
    model.d2_zp(z, b, w, &zw, &mut zb_w);
    let mut d2w = [[0.0; NP]; NZ];
    let mut fzw = [0.0; NZ];
    for &i in params {
        model.d2_zw(z, b, w, &zj[i], &mut fzw);
        model.d2_zz(z, b, w, &zj[i], &zw, &mut zz);
        let rhs: [f64; NZ] = std::array::from_fn(|r| -(fbw[r][i] + zb_w[r][i] + fzw[r] + zz[r]));
        let x = eq.lu.solve(&rhs);
        for r in 0..NZ {
            d2w[r][i] = x[r];
        }
    }
    let mut fww = [0.0; NZ];
    model.d2_ww(z, b, w, &mut fww);
    model.d2_zw(z, b, w, &zw, &mut fzw);
    model.d2_zz(z, b, w, &zw, &zw, &mut zz);
    let rhs: [f64; NZ] = std::array::from_fn(|r| -(fww[r] + 2.0 * fzw[r] + zz[r]));
    let d2z_domega2 = eq.lu.solve(&rhs);
    let mut so = SecondOrder {
        params: params.to_vec(),
        d2z_db2: d2,
        d2z_db_domega: d2w,
        d2z_domega2,
        info: eq.info,
        d2y_db2: Vec::new(),
        d2y_db_domega: Vec::new(),
        d2y_domega2: Vec::new(),
        omega: eq.omega,
    };
    output_second(model, eq, first, &mut so);
    so
}

/// The outputs' total second derivatives (SPEC §8):
/// d²Y/db_i db_j = Y_bibj + Y_zbi z_j + Y_zbj z_i + Y_zz[z_i, z_j] + Y_z z_ij,
/// the same with b_j = Ω, and d²Y/dΩ² = Y_ΩΩ + 2 Y_zΩ z_Ω + Y_zz[z_Ω, z_Ω] + Y_z z_ΩΩ.
fn output_second<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    eq: &Equilibrium<NZ, NP>,
    first: &Sensitivities<NZ, NP>,
    so: &mut SecondOrder<NZ, NP>,
) {
    let ny = M::OUTPUTS.len();
    if ny == 0 {
        return;
    }
    let (z, b, w) = (&eq.z, &eq.b, eq.omega);
    let params = so.params.clone();
    let mut yz = vec![[0.0; NZ]; ny];
    model.outputs_z(z, b, w, &mut yz);
    let yz_dot = |k: usize, v: &dyn Fn(usize) -> f64| -> f64 { (0..NZ).map(|j| yz[k][j] * v(j)).sum() };
    let zj: Vec<[f64; NZ]> = (0..NP).map(|k| column(&first.dz_db, k)).collect();
    let zw = first.dz_domega;
    let mut ybb = vec![[[0.0; NP]; NP]; ny];
    model.outputs_bb(z, b, w, &mut ybb);
    let mut zb: Vec<Vec<[f64; NP]>> = vec![Vec::new(); NP];
    for &j in &params {
        zb[j] = vec![[0.0; NP]; ny];
        model.outputs_zb(z, b, w, &zj[j], &mut zb[j]);
    }
    let mut zz = vec![0.0; ny];
    let mut d2 = vec![[[0.0; NP]; NP]; ny];
    for (a, &i) in params.iter().enumerate() {
        for &j in &params[a..] {
            model.outputs_zz(z, b, w, &zj[i], &zj[j], &mut zz);
            for k in 0..ny {
                let v = ybb[k][i][j] + zb[j][k][i] + zb[i][k][j] + zz[k] + yz_dot(k, &|m| so.d2z_db2[m][i][j]);
                d2[k][i][j] = v;
                d2[k][j][i] = v;
            }
        }
    }
    let mut ybw = vec![[0.0; NP]; ny];
    model.outputs_bw(z, b, w, &mut ybw);
    let mut zb_w = vec![[0.0; NP]; ny];
    model.outputs_zb(z, b, w, &zw, &mut zb_w);
    let mut yzw = vec![0.0; ny];
    let mut d2w = vec![[0.0; NP]; ny];
    for &i in &params {
        model.outputs_zw(z, b, w, &zj[i], &mut yzw);
        model.outputs_zz(z, b, w, &zj[i], &zw, &mut zz);
        for k in 0..ny {
            d2w[k][i] = ybw[k][i] + zb_w[k][i] + yzw[k] + zz[k] + yz_dot(k, &|m| so.d2z_db_domega[m][i]);
        }
    }
    let mut yww = vec![0.0; ny];
    model.outputs_ww(z, b, w, &mut yww);
    model.outputs_zw(z, b, w, &zw, &mut yzw);
    model.outputs_zz(z, b, w, &zw, &zw, &mut zz);
    let d2ww: Vec<f64> = (0..ny).map(|k| yww[k] + 2.0 * yzw[k] + zz[k] + yz_dot(k, &|m| so.d2z_domega2[m])).collect();
    so.d2y_db2 = d2;
    so.d2y_db_domega = d2w;
    so.d2y_domega2 = d2ww;
}

/// The value of the response `r` at (z, b, Ω): an entry of z, or the
/// output evaluated there (NaN where it is not finite; callers filter).
pub(crate) fn response_value_at<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    r: Response,
    z: &[f64; NZ],
    b: &[f64; NP],
    omega: f64,
) -> f64 {
    match r {
        Response::Z(i) => z[i],
        Response::Output(k) => {
            let mut y = vec![0.0; M::OUTPUTS.len()];
            m.outputs(z, b, omega, &mut y);
            y[k]
        }
    }
}

/// The natural size of the response `r` at (z, b, Ω): |z_i|, or the size
/// of the output's terms ([`Model::output_magnitudes`]; its |value| where
/// the model gives none).
pub(crate) fn response_size_at<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    r: Response,
    z: &[f64; NZ],
    b: &[f64; NP],
    omega: f64,
) -> f64 {
    let value = response_value_at(m, r, z, b, omega).abs();
    match r {
        Response::Z(_) => value,
        Response::Output(k) => {
            let mut size = vec![0.0; M::OUTPUTS.len()];
            m.output_magnitudes(z, b, omega, &mut size);
            if size[k].is_finite() {
                size[k].max(value)
            } else {
                value
            }
        }
    }
}
