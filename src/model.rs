//! The trait every generated model implements, and the static data it
//! carries. Everything downstream (solver, sensitivities, statistics, sweeps)
//! is generic over [`Model`].
//!
//! Sizes are const generics: `NZ = NQ + NM` is the size of z = [q; λ] and of
//! the residual, `NP` the number of design parameters. Generated functions
//! write into fixed-size arrays and never allocate. A generated model
//! module also names its sizes for users (`governor::Study`,
//! `governor::Equilibrium`, ...), so code outside spintol rarely writes them.

use crate::error::{Error, Result};

/// What kind of quantity a coordinate is (angles get step limiting in Newton).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoordKind {
    /// radians
    Angle,
    /// metres
    Length,
}

impl CoordKind {
    /// The SI unit of such a coordinate: `rad` or `m`.
    pub fn unit(self) -> &'static str {
        match self {
            CoordKind::Angle => "rad",
            CoordKind::Length => "m",
        }
    }
}

/// A free coordinate q_i of a model: one joint coordinate that is not
/// driven at Ω.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coordinate {
    /// The joint's name in the model file.
    pub name: &'static str,
    /// Angle (revolute joint, rad) or length (prismatic joint, m).
    pub kind: CoordKind,
    /// Initial guess from the model file, in the coordinate's unit.
    pub initial: f64,
}

/// How a toleranced parameter is distributed (default: normal with ±T
/// covering 99.73 % of the parts, T = 3σ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ToleranceDistribution {
    /// Normal, with ±T covering `reliability` of the parts (0.9973 ⇒ T = 3σ).
    Normal {
        /// Fraction of the parts within ±T, in [0.01, 1): σ = T / k with
        /// k = Φ⁻¹((1 + reliability)/2), and k = 3 exactly at 0.9973.
        reliability: f64,
    },
    /// Uniform on [b̄ − T, b̄ + T].
    Uniform,
}

impl Default for ToleranceDistribution {
    fn default() -> Self {
        ToleranceDistribution::Normal { reliability: 0.9973 }
    }
}

/// A tolerance as a model file states it: half-width `amount`, absolute or
/// in percent of nominal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToleranceSpec {
    /// The half-width T as written: in the parameter's unit, or in percent
    /// of the nominal value if `percent`.
    pub amount: f64,
    /// Whether `amount` is in percent of the nominal value.
    pub percent: bool,
    /// How the parameter is distributed within and around ±T.
    pub distribution: ToleranceDistribution,
}

impl ToleranceSpec {
    /// Absolute half-width for a parameter with the given nominal value.
    pub fn half_width(&self, nominal: f64) -> f64 {
        if self.percent {
            self.amount / 100.0 * nominal.abs()
        } else {
            self.amount
        }
    }
}

/// A design parameter b_k as the model file declares it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parameter {
    /// Its name in the model file's formulas.
    pub name: &'static str,
    /// Nominal value b̄_k, in `unit`.
    pub nominal: f64,
    /// Unit as the model file states it (`m`, `kg`, `N/m`; empty if none).
    pub unit: &'static str,
    /// Description from the model file (empty if none).
    pub description: &'static str,
    /// Default tolerance from the model file, if it gives one.
    pub tolerance: Option<ToleranceSpec>,
}

/// A condition on the parameters that the model file implies (a mass or a
/// link length positive, a stiffness or a moment of inertia not negative)
/// and that some parameter values violate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DomainViolation {
    /// What must hold, in words: "mass of body `pendulum2` > 0".
    pub condition: &'static str,
    /// The value of the guarded quantity at the offending parameters.
    pub value: f64,
}

// One definition for the generator and the runtime: the generator counts
// with it, generated code fills `Model::OPS` with it.
#[path = "../codegen/src/opcount.rs"]
mod opcount;
pub use opcount::OpCount;

/// A named output of a model (the model file's `outputs:`): a response
/// Y(z; b, Ω) such as a running radius, a spring force or a joint
/// reaction, with exact derivatives like the coordinates'.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Output {
    /// Its name in the model file.
    pub name: &'static str,
    /// Unit as the model file states it (empty if none).
    pub unit: &'static str,
    /// Description from the model file (empty if none).
    pub description: &'static str,
    /// Its spec from the model file, if it has one.
    pub spec: Option<OutputSpec>,
}

/// An output's spec (the model file's `spec:` and `reliability:`): the
/// output within ±`half_width` of its nominal value for a fraction
/// `reliability` of the parts. `allocate` and `sweep --spec` use it when
/// no spec is given on the command line; `tolerance` reports the yield.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputSpec {
    /// T, in the output's unit.
    pub half_width: f64,
    /// The fraction of parts within ±T (0.9973: T = 3σ for a normal Y).
    pub reliability: f64,
}

/// What a result needs to know of its model to be read by name: the
/// model's name, the names of z = [q; λ] and of the parameters b. Every
/// [`Model`] has one ([`Model::INFO`]); equilibria, sensitivities and
/// statistics carry it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelInfo {
    /// The model's name (its file stem).
    pub name: &'static str,
    /// The free coordinates q, in z order.
    pub coordinates: &'static [Coordinate],
    /// One name per constraint equation; the multiplier of `c` is `lambda_c`.
    pub multipliers: &'static [&'static str],
    /// The design parameters b, in order.
    pub parameters: &'static [Parameter],
    /// The model's outputs, in order (empty for a model without any).
    pub outputs: &'static [Output],
}

impl ModelInfo {
    /// Number of free coordinates q (z[..nq] is q, z[nq..] is λ).
    pub fn nq(&self) -> usize {
        self.coordinates.len()
    }

    /// Index of a parameter by name, or [`Error::UnknownName`] listing the
    /// model's parameters.
    pub fn param_index(&self, name: &str) -> Result<usize> {
        self.parameters.iter().position(|p| p.name == name).ok_or_else(|| Error::UnknownName {
            model: self.name,
            kind: "parameter",
            name: name.to_string(),
            expected: self.parameters.iter().map(|p| p.name).collect::<Vec<_>>().join(", "),
        })
    }

    /// Index in z of a coordinate or of a multiplier (`lambda_c` or `c`),
    /// or [`Error::UnknownName`] listing the names of z.
    pub fn z_index(&self, name: &str) -> Result<usize> {
        let nq = self.nq();
        self.coordinates
            .iter()
            .position(|c| c.name == name)
            .or_else(|| {
                let m = name.strip_prefix("lambda_").unwrap_or(name);
                self.multipliers.iter().position(|x| *x == m).map(|k| nq + k)
            })
            .ok_or_else(|| {
                let mut expected = self.z_names().join(", ");
                if self.output_index(name).is_some() {
                    // Sweeps, zero-sensitivity searches, placement and
                    // allocation read entries of z only so far.
                    expected.push_str(&format!(" (`{name}` is an output, which this analysis does not take yet)"));
                }
                Error::UnknownName {
                    model: self.name,
                    kind: "coordinate or multiplier",
                    name: name.to_string(),
                    expected,
                }
            })
    }

    /// Index of an output by name, if there is one.
    pub fn output_index(&self, name: &str) -> Option<usize> {
        self.outputs.iter().position(|o| o.name == name)
    }

    /// A response by name: an entry of z (coordinate or multiplier) or an
    /// output, or [`Error::UnknownName`] listing all of them.
    pub fn response(&self, name: &str) -> Result<Response> {
        if let Some(k) = self.output_index(name) {
            return Ok(Response::Output(k));
        }
        self.z_index(name).map(Response::Z).map_err(|_| Error::UnknownName {
            model: self.name,
            kind: "coordinate, multiplier or output",
            name: name.to_string(),
            expected: self.response_names().join(", "),
        })
    }

    /// Names of z = [q; λ] then of the outputs, in order.
    pub fn response_names(&self) -> Vec<String> {
        let mut n = self.z_names();
        n.extend(self.outputs.iter().map(|o| o.name.to_string()));
        n
    }

    /// Names of the parameters b in order.
    pub fn param_names(&self) -> Vec<&'static str> {
        self.parameters.iter().map(|p| p.name).collect()
    }

    /// Names of z = [q; λ] in order (multipliers as `lambda_c`).
    pub fn z_names(&self) -> Vec<String> {
        self.coordinates
            .iter()
            .map(|c| c.name.to_string())
            .chain(self.multipliers.iter().map(|m| format!("lambda_{m}")))
            .collect()
    }

    /// Unit of entry `i` of z: the coordinate's (`rad` or `m`), or `N` for a
    /// multiplier (of a length constraint).
    pub fn z_unit(&self, i: usize) -> &'static str {
        self.coordinates.get(i).map_or("N", |c| c.kind.unit())
    }

    /// A response's name (`d`, `lambda_link2`, `r_ball`).
    pub fn response_name(&self, r: Response) -> String {
        match r {
            Response::Z(i) => self.z_names()[i].clone(),
            Response::Output(k) => self.outputs[k].name.to_string(),
        }
    }

    /// A response's unit (an output's as its model file states it).
    pub fn response_unit(&self, r: Response) -> &'static str {
        match r {
            Response::Z(i) => self.z_unit(i),
            Response::Output(k) => self.outputs[k].unit,
        }
    }

    /// A response's index among Monte Carlo's responses (z, then the
    /// outputs): the index of a [`crate::stats::monte_carlo::SpecLimit`].
    pub fn mc_index(&self, r: Response) -> usize {
        match r {
            Response::Z(i) => i,
            Response::Output(k) => self.coordinates.len() + self.multipliers.len() + k,
        }
    }

    /// The natural size of entry `i` of z whose typical value is `y`: 1 rad
    /// for an angle, |y| for a length or a force. Sensitivities of z_i are
    /// judged against it over |b| (zero-σ speeds, placement, allocation).
    pub fn natural_size(&self, i: usize, y: f64) -> f64 {
        match self.coordinates.get(i) {
            Some(c) if c.kind == CoordKind::Angle => 1.0,
            _ => y.abs(),
        }
    }
}

/// A response of a model: entry `i` of z = [q; λ], or output `k`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Response {
    /// A coordinate or multiplier, by its index in z.
    Z(usize),
    /// An output, by its index in [`ModelInfo::outputs`].
    Output(usize),
}

/// A generated mechanism: the residual F(z; b, Ω) = [Π; Φᶜ] of its dynamic
/// equilibrium and the derivatives the runtime needs, all exact.
///
/// With z = [q; λ] (free coordinates q, one Lagrange multiplier per
/// constraint equation), the equilibrium in the frame spinning at Ω is
///
/// ```text
/// Π(q, λ; b, Ω) = ∂V_eff/∂q + Φᶜ_qᵀ λ = 0,   V_eff = V − T₀,
/// Φᶜ(q; b)      = 0,
/// ```
///
/// where V is the potential energy (gravity and springs), T₀ the kinetic
/// energy at q̇ = 0 with the driven coordinates turning at Ω, Φᶜ the
/// closure constraints and Φᶜ_q = ∂Φᶜ/∂q. The Jacobian J = ∂F/∂z is the
/// symmetric KKT matrix `[H, Φᶜ_qᵀ; Φᶜ_q, 0]`, H the Hessian of
/// V_eff + λ·Φᶜ in q.
///
/// Argument conventions: `z = [q; λ]`, `b` the design parameters in
/// [`Model::PARAMETERS`] order, `omega` the spin rate in rad/s.
pub trait Model<const NZ: usize, const NP: usize>: Copy + Send + Sync + 'static {
    /// The model's name: its file stem (`governor`).
    const NAME: &'static str;
    /// The model file it was generated from.
    const FILE: &'static str;
    /// The model file's description.
    const DESCRIPTION: &'static str;
    /// Number of free coordinates; z[..NQ] is q, z[NQ..] is λ.
    const NQ: usize;
    /// The free coordinates q, in z order.
    const COORDINATES: &'static [Coordinate];
    /// One name per constraint equation.
    const MULTIPLIERS: &'static [&'static str];
    /// The design parameters b, in order.
    const PARAMETERS: &'static [Parameter];
    /// The nominal parameter values b̄, in [`Model::PARAMETERS`] order.
    const NOMINAL: [f64; NP];
    /// Initial guess of z (λ = 0).
    const INITIAL_GUESS: [f64; NZ];
    /// Operation count of every generated function.
    const OPS: &'static [(&'static str, OpCount)];
    /// The model's outputs (the model file's `outputs:`; none by default).
    /// The output functions below write one row per output; a model without
    /// outputs keeps their defaults, which write nothing.
    const OUTPUTS: &'static [Output] = &[];
    /// The names of the model, of z, of b and of the outputs, for results
    /// read by name.
    const INFO: ModelInfo = ModelInfo {
        name: Self::NAME,
        coordinates: Self::COORDINATES,
        multipliers: Self::MULTIPLIERS,
        parameters: Self::PARAMETERS,
        outputs: Self::OUTPUTS,
    };

    /// The first of the model's parameter conditions that `b` violates, if
    /// any (conditions on constants were checked when the model was built).
    fn parameter_domain(&self, b: &[f64; NP]) -> Option<DomainViolation>;
    /// The first condition on (b, Ω) that the model's rate formulas need
    /// and that is violated (`rate: "sqrt(omega)"` needs Ω ≥ 0), if any;
    /// models whose rates are defined at every speed have none.
    fn speed_domain(&self, _b: &[f64; NP], _omega: f64) -> Option<DomainViolation> {
        None
    }
    /// Amended potential V_eff = V − T₀ in J (T₀ the kinetic energy of the
    /// steady rotation at Ω); depends on q only.
    fn v_eff(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64) -> f64;
    /// F = [Π; Φᶜ]: `out[..NQ]` is Π = ∂V_eff/∂q + Φᶜ_qᵀ λ (generalized
    /// forces, N for a length coordinate, N·m for an angle), `out[NQ..]` is
    /// Φᶜ (the constraint equations, in m).
    fn residual(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64, out: &mut [f64; NZ]);
    /// `out[i][j] = ∂F_i/∂z_j`.
    fn jacobian(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64, out: &mut [[f64; NZ]; NZ]);
    /// F and ∂F/∂z at one point, sharing their common terms (generated
    /// models override this default, which calls the two separately).
    fn residual_jacobian(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64, f: &mut [f64; NZ], j: &mut [[f64; NZ]; NZ]) {
        self.residual(z, b, omega, f);
        self.jacobian(z, b, omega, j);
    }
    /// Magnitude of the terms summed in each Jacobian entry (sums over
    /// absolute values); the scale against which a pivot counts as zero.
    fn jacobian_magnitude(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64, out: &mut [[f64; NZ]; NZ]);
    /// `out[i][k] = ∂F_i/∂b_k`.
    fn d_params(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64, out: &mut [[f64; NP]; NZ]);
    /// `out[i] = ∂F_i/∂Ω`.
    fn d_omega(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64, out: &mut [f64; NZ]);
    /// `out[i] = Σ_jk ∂²F_i/∂z_j∂z_k u_j v_k`.
    fn d2_zz(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64, u: &[f64; NZ], v: &[f64; NZ], out: &mut [f64; NZ]);
    /// `out[i][j] = Σ_k ∂²F_i/∂z_j∂z_k v_k`: column j is `d2_zz(e_j, v)`.
    ///
    /// Not generated (nothing in the runtime needs it, and for a large model
    /// it would be one of the largest functions): computed exactly from NZ
    /// calls of [`Model::d2_zz`], O(NZ · size of F).
    fn jacobian_dir(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64, v: &[f64; NZ], out: &mut [[f64; NZ]; NZ]) {
        let mut col = [0.0; NZ];
        for j in 0..NZ {
            let mut e = [0.0; NZ];
            e[j] = 1.0;
            self.d2_zz(z, b, omega, &e, v, &mut col);
            for i in 0..NZ {
                out[i][j] = col[i];
            }
        }
    }
    /// `out[i][k] = Σ_j ∂²F_i/∂z_j∂b_k v_j`.
    fn d2_zp(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64, v: &[f64; NZ], out: &mut [[f64; NP]; NZ]);
    /// `out[i][k][l] = ∂²F_i/∂b_k∂b_l`.
    fn d2_pp(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64, out: &mut [[[f64; NP]; NP]; NZ]);
    /// `out[i] = Σ_j ∂²F_i/∂z_j∂Ω v_j`.
    fn d2_zw(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64, v: &[f64; NZ], out: &mut [f64; NZ]);
    /// `out[i][k] = ∂²F_i/∂b_k∂Ω`.
    fn d2_pw(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64, out: &mut [[f64; NP]; NZ]);
    /// `out[i] = ∂²F_i/∂Ω²`.
    fn d2_ww(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64, out: &mut [f64; NZ]);
    /// The outputs Y(z; b, Ω): `out[k]` for output k (`out` holds at least
    /// `OUTPUTS.len()` entries, here and in every output function).
    fn outputs(&self, _z: &[f64; NZ], _b: &[f64; NP], _omega: f64, _out: &mut [f64]) {}
    /// Each output's natural size: the size of the terms it is computed
    /// from ([`crate::scalar::Magnitude`]), against which its round-off is
    /// judged (`verify`). Generated models give it; the default leaves `out`
    /// as it is.
    fn output_magnitudes(&self, _z: &[f64; NZ], _b: &[f64; NP], _omega: f64, _out: &mut [f64]) {}
    /// `out[k][j] = ∂Y_k/∂z_j`.
    fn outputs_z(&self, _z: &[f64; NZ], _b: &[f64; NP], _omega: f64, _out: &mut [[f64; NZ]]) {}
    /// `out[k][l] = ∂Y_k/∂b_l`.
    fn outputs_b(&self, _z: &[f64; NZ], _b: &[f64; NP], _omega: f64, _out: &mut [[f64; NP]]) {}
    /// `out[k] = ∂Y_k/∂Ω`.
    fn outputs_w(&self, _z: &[f64; NZ], _b: &[f64; NP], _omega: f64, _out: &mut [f64]) {}
    /// `out[k] = Σ_ij ∂²Y_k/∂z_i∂z_j u_i v_j`.
    fn outputs_zz(
        &self,
        _z: &[f64; NZ],
        _b: &[f64; NP],
        _omega: f64,
        _u: &[f64; NZ],
        _v: &[f64; NZ],
        _out: &mut [f64],
    ) {
    }
    /// `out[k][l] = Σ_j ∂²Y_k/∂z_j∂b_l v_j`.
    fn outputs_zb(&self, _z: &[f64; NZ], _b: &[f64; NP], _omega: f64, _v: &[f64; NZ], _out: &mut [[f64; NP]]) {}
    /// `out[k][l][m] = ∂²Y_k/∂b_l∂b_m`.
    fn outputs_bb(&self, _z: &[f64; NZ], _b: &[f64; NP], _omega: f64, _out: &mut [[[f64; NP]; NP]]) {}
    /// `out[k] = Σ_j ∂²Y_k/∂z_j∂Ω v_j`.
    fn outputs_zw(&self, _z: &[f64; NZ], _b: &[f64; NP], _omega: f64, _v: &[f64; NZ], _out: &mut [f64]) {}
    /// `out[k][l] = ∂²Y_k/∂b_l∂Ω`.
    fn outputs_bw(&self, _z: &[f64; NZ], _b: &[f64; NP], _omega: f64, _out: &mut [[f64; NP]]) {}
    /// `out[k] = ∂²Y_k/∂Ω²`.
    fn outputs_ww(&self, _z: &[f64; NZ], _b: &[f64; NP], _omega: f64, _out: &mut [f64]) {}
    /// `out[i][j] = ∂²F_i/∂z_j∂Ω`: column j is `d2_zw(e_j)`.
    ///
    /// Not generated (the critical-speed analysis calls it once): computed
    /// exactly from NZ calls of [`Model::d2_zw`].
    fn jacobian_dw(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64, out: &mut [[f64; NZ]; NZ]) {
        let mut col = [0.0; NZ];
        for j in 0..NZ {
            let mut e = [0.0; NZ];
            e[j] = 1.0;
            self.d2_zw(z, b, omega, &e, &mut col);
            for i in 0..NZ {
                out[i][j] = col[i];
            }
        }
    }
}

/// The residual of a [`Model`] in any [`Scalar`](crate::scalar::Scalar)
/// number type. Generated models implement it (their f64
/// [`Model::residual`] is this function at `T = f64`, the same machine
/// code); with [`Dual`](crate::scalar::Dual) numbers it carries exact
/// derivatives through the residual and the solver
/// ([`sensitivity::by_dual_numbers`](crate::sensitivity::by_dual_numbers)),
/// an independent check of the generated derivative functions.
pub trait ScalarResidual<const NZ: usize, const NP: usize>: Model<NZ, NP> {
    /// F = [Π; Φᶜ] at (z, b, Ω), as [`Model::residual`], in the number type `T`.
    fn residual_generic<T: crate::scalar::Scalar>(&self, z: &[T; NZ], b: &[T; NP], omega: T, out: &mut [T; NZ]);
    /// The outputs Y as [`Model::outputs`], in the number type `T` (Taylor
    /// arithmetic gives their third derivatives along the equilibrium).
    fn outputs_generic<T: crate::scalar::Scalar>(&self, _z: &[T; NZ], _b: &[T; NP], _omega: T, _out: &mut [T]) {}
    /// Whether the generator wrote [`ScalarResidual::kinetic_generic`]
    /// (every model with at most 40 free coordinates whose kinetic terms
    /// are not larger than its `tape_above`): without it a model has no
    /// modal analysis.
    const KINETIC: bool = false;
    /// The kinetic terms of small vibrations (SPEC §9) at (z, b, Ω), in
    /// the number type `T`: `m[i·NQ + j]` = M_ij, the mass matrix of the
    /// free coordinates, and `g[i·NQ + j]` = G_ij = ∂g_i/∂q_j − ∂g_j/∂q_i,
    /// the gyroscopic matrix (T = ½ q̇ᵀ M q̇ + q̇ᵀ g + T₀). Both slices hold
    /// at least NQ² entries. Dual numbers give their exact derivatives.
    fn kinetic_generic<T: crate::scalar::Scalar>(
        &self,
        _z: &[T; NZ],
        _b: &[T; NP],
        _omega: T,
        _m: &mut [T],
        _g: &mut [T],
    ) {
    }
    /// The kinetic energy T(q, q̇) at (z, b, Ω) with the free coordinates
    /// moving at `qdot` (NQ entries) and the driven joints at their rates:
    /// what [`crate::verify`] checks [`ScalarResidual::kinetic_generic`]
    /// against (0 where the kinetic terms were not generated).
    fn kinetic_energy_generic<T: crate::scalar::Scalar>(
        &self,
        _z: &[T; NZ],
        _qdot: &[T],
        _b: &[T; NP],
        _omega: T,
    ) -> T {
        T::c(0.0)
    }
}
