//! Classifications that results and errors share: the stability verdict of
//! an equilibrium, the kind of a critical point, and the class of state a
//! branch is made of. A leaf module, so that [`crate::Error`] can name them.

use std::fmt;

/// The stability verdict from the eigenvalues of the constrained Hessian
/// Zᵀ Π_q Z; an eigenvalue counts as zero when |e| ≤ 10⁻¹⁰ max|Π_q,ij|.
/// An even, non-zero number of negative eigenvalues is decided by the
/// vibration modes (SPEC §9: [`crate::Study::modes`], which
/// [`crate::Study::stability_at`] and the sweeps use): gyroscopically
/// stabilised, divergent ([`Stability::Unstable`]) or flutter. Only the
/// stiffness alone ([`crate::Equilibrium::stability`], or a model whose
/// kinetic terms were not generated) leaves it [`Stability::Undecided`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stability {
    /// All eigenvalues positive: a strict minimum of V_eff on the
    /// constraint manifold.
    Stable,
    /// Odd number of negative eigenvalues of the constrained Hessian.
    Unstable {
        /// Number of negative eigenvalues.
        negative: usize,
    },
    /// Even, non-zero number, judged from the stiffness alone: gyroscopic
    /// stabilization possible; undecided until the modes are computed.
    Undecided {
        /// Number of negative eigenvalues.
        negative: usize,
    },
    /// Even, non-zero number, and every eigenvalue of the linearized motion
    /// on the imaginary axis: held by gyroscopic coupling (Kelvin–Tait–
    /// Chetaev: lost with any damping).
    GyroscopicallyStabilized {
        /// Number of negative eigenvalues of the constrained Hessian.
        negative: usize,
    },
    /// Even, non-zero number, and a complex pair of eigenvalues with a
    /// positive real part: an oscillation that grows.
    Flutter {
        /// Number of negative eigenvalues of the constrained Hessian.
        negative: usize,
    },
    /// A zero eigenvalue to working precision: at a bifurcation or fold.
    Critical,
}

impl Stability {
    /// The number of negative eigenvalues of the constrained Hessian (0 for
    /// stable and critical states).
    pub fn negative(&self) -> usize {
        match *self {
            Stability::Unstable { negative }
            | Stability::Undecided { negative }
            | Stability::GyroscopicallyStabilized { negative }
            | Stability::Flutter { negative } => negative,
            Stability::Stable | Stability::Critical => 0,
        }
    }

    /// Whether the state is stable to small motions without damping
    /// (stable or gyroscopically stabilized).
    pub fn is_stable(&self) -> bool {
        matches!(self, Stability::Stable | Stability::GyroscopicallyStabilized { .. })
    }

    /// The verdict in words, for reports.
    pub fn label(&self) -> &'static str {
        match self {
            Stability::Stable => "stable",
            Stability::Unstable { .. } => "unstable (divergent)",
            Stability::Undecided { .. } => {
                "undecided (even number of negative modes; gyroscopic stabilization possible)"
            }
            Stability::GyroscopicallyStabilized { .. } => {
                "gyroscopically stabilized (not a minimum of V_eff; lost with any damping)"
            }
            Stability::Flutter { .. } => "unstable (flutter)",
            Stability::Critical => "critical (zero mode)",
        }
    }
}

/// What kind of critical point (J = ∂F/∂z singular, null vectors φ right
/// and ψ left) a point on a branch is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BifurcationKind {
    /// Turning point of the branch in Ω: ψᵀ F_Ω ≠ 0. No other branch passes
    /// through it.
    Fold,
    /// Symmetry-breaking pitchfork: ψᵀ F_Ω = 0 and ψᵀ F_zz[φ, φ] = 0; a
    /// second branch is born here.
    Pitchfork,
    /// Transcritical point: ψᵀ F_Ω = 0 and ψᵀ F_zz[φ, φ] ≠ 0; two branches
    /// cross here.
    Transcritical,
    /// Φᶜ_q loses rank (a linkage straightening out or folding): not a
    /// bifurcation of the equilibrium equations but the end of the branch.
    SingularConfiguration,
}

impl BifurcationKind {
    /// The kind in words: "fold", "pitchfork", "transcritical",
    /// "singular configuration".
    pub fn label(&self) -> &'static str {
        match self {
            BifurcationKind::Fold => "fold",
            BifurcationKind::Pitchfork => "pitchfork",
            BifurcationKind::Transcritical => "transcritical",
            BifurcationKind::SingularConfiguration => "singular configuration",
        }
    }
}

impl fmt::Display for BifurcationKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.label())
    }
}

/// The class of state a branch is made of: its stability verdict, and
/// whether it is at rest (an equilibrium at every speed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StateClass {
    /// The stability verdict.
    pub stability: Stability,
    /// Whether the state is an equilibrium at every speed (F(z; b, Ω′) = 0
    /// also at Ω′ = 0 and 2Ω).
    pub at_rest: bool,
}

impl fmt::Display for StateClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.stability.label())?;
        if self.at_rest {
            f.write_str(", at rest (an equilibrium at every speed)")?;
        }
        Ok(())
    }
}
