//! Rare defect rates of a mechanism: the probability that a response
//! (a coordinate, multiplier or output) passes a spec limit under the
//! tolerances, by FORM, SORM and importance sampling
//! ([`crate::stats::reliability`]) on the limit state g(u) = ±(Y(b(u)) −
//! limit)/σ₁, u the toleranced parameters in standard-normal space.
//!
//! Every evaluation is an equilibrium re-solved at b(u) with its exact
//! sensitivities (∇g) or second-order sensitivities (∇²g at the design
//! point); each re-solve starts from the first-order predictor of the last
//! one and must stay on the nominal branch (same sign of det J, no jump
//! from the predictor), else the defect lies across a fold or bifurcation
//! and the estimate is refused.

use crate::error::{DesignPointFailure, Error, Result};
use crate::model::{Model, Response};
use crate::sensitivity::{second_order, sensitivities, Sensitivities};
use crate::solve::{solve, Equilibrium, Settings};
use crate::stats::reliability::{
    design_point, importance_sampling, normal_upper, sorm, DesignPoint, ImportanceSampling, LimitState, Sorm,
};
use crate::stats::tolerances::{Standardized, Tolerances};

/// A spec limit on one side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Limit {
    /// A defect is Y > limit.
    Above(f64),
    /// A defect is Y < limit.
    Below(f64),
}

impl Limit {
    /// The limit's value.
    pub fn value(self) -> f64 {
        match self {
            Limit::Above(v) | Limit::Below(v) => v,
        }
    }
}

/// One toleranced parameter at the design point.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignParameter {
    /// Index in the model's parameters.
    pub index: usize,
    /// Its name.
    pub name: &'static str,
    /// Its value at the design point (the most probable defect).
    pub value: f64,
    /// Its standard-normal coordinate u (for a normal tolerance, the
    /// number of σ from nominal before correlation).
    pub u: f64,
}

/// The probability that a response passes one spec limit.
#[derive(Debug, Clone, PartialEq)]
pub struct DefectRate {
    /// The response's name.
    pub response: String,
    /// The limit.
    pub limit: Limit,
    /// Y at the nominal design.
    pub nominal: f64,
    /// The first-order normal estimate (mean Y at nominal, σ₁): what the
    /// linear propagation says.
    pub first_order: f64,
    /// The design point and β.
    pub design: DesignPoint,
    /// The toleranced parameters at the design point.
    pub parameters: Vec<DesignParameter>,
    /// FORM: Φ(−β).
    pub form: f64,
    /// SORM from the curvatures at the design point.
    pub sorm: Sorm,
    /// Importance sampling about the design point, if asked for.
    pub importance: Option<ImportanceSampling>,
    /// Equilibrium solves in all (FORM, SORM and importance sampling).
    pub solves: usize,
}

/// The defect rate of response `r` of the equilibrium `nominal` at one
/// limit under `tol`: FORM and SORM, and importance sampling with
/// `samples` re-solves (0 for none) from `seed`.
pub fn defect_rate<M: crate::model::ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    nominal: &Equilibrium<NZ, NP>,
    tol: &Tolerances<NP>,
    settings: &Settings,
    r: Response,
    limit: Limit,
    samples: usize,
    seed: u64,
) -> Result<DefectRate> {
    let info = &nominal.info;
    tol.validate(&info.param_names())?;
    let name = info.response_name(r);
    if !limit.value().is_finite() {
        return Err(Error::InvalidInput(format!("spec limit {} of `{name}`: expected a finite value", limit.value())));
    }
    let map = Standardized::new(tol)?;
    if map.active.is_empty() {
        return Err(Error::InvalidInput(format!("no toleranced parameter: `{name}` cannot vary")));
    }
    map.check_normal_space()?;
    let y0 = nominal.response_value(r)?;
    // σ₁ and the resolution of Y from the propagation (which also holds the
    // sensitivities the first re-solve predicts from).
    let p = crate::stats::propagate::propagate(model, nominal, tol)?;
    let stats = p.stats(r)?;
    let sigma1 = stats.sigma_first_order;
    if !(sigma1 > 0.0 && sigma1.is_finite()) {
        return Err(Error::InvalidInput(format!(
            "σ of `{name}` is {sigma1:e} to first order here: expected a response the tolerances move"
        )));
    }
    // A σ below the resolution of the value is round-off: no limit state
    // to follow.
    if stats.below_resolution() {
        return Err(Error::InvalidInput(format!(
            "σ of `{name}` ({sigma1:e}) is below the resolution of its value: round-off, not spread, has no defect rate"
        )));
    }
    let first_order = match limit {
        Limit::Above(hi) => normal_upper((hi - y0) / sigma1),
        Limit::Below(lo) => normal_upper((y0 - lo) / sigma1),
    };
    let mut ls = MechanismLimit {
        model,
        map: &map,
        b0: nominal.b,
        settings,
        r,
        limit,
        scale: sigma1,
        det0: nominal.lu.determinant_sign(),
        last: (nominal.clone(), p.first),
        pending: None,
        solves: 0,
    };
    let design = design_point(&mut ls).map_err(|reason| Error::NoDesignPoint {
        response: name.clone(),
        limit: limit.value(),
        reason,
    })?;
    let hessian = ls.hessian(&design.u)?;
    let sorm = sorm(&design, &hessian);
    let b_star = map.from_normal(&nominal.b, &design.u).b;
    let parameters = map
        .active
        .iter()
        .zip(&design.u)
        .map(|(&k, &u)| DesignParameter { index: k, name: info.parameters[k].name, value: b_star[k], u })
        .collect();
    let importance = (samples > 0).then(|| importance_sampling(&mut ls, &design.u, samples, seed)).transpose()?;
    Ok(DefectRate {
        response: name,
        limit,
        nominal: y0,
        first_order,
        form: design.form(),
        design,
        parameters,
        sorm,
        importance,
        solves: ls.solves,
    })
}

/// g(u) = ±(Y(b(u)) − limit)/σ₁ (positive inside the spec) of a mechanism.
struct MechanismLimit<'a, M: Model<NZ, NP>, const NZ: usize, const NP: usize> {
    model: &'a M,
    map: &'a Standardized,
    /// The nominal parameters (u = 0).
    b0: [f64; NP],
    settings: &'a Settings,
    r: Response,
    limit: Limit,
    scale: f64,
    det0: f64,
    /// The last accepted iterate's equilibrium and sensitivities: the next
    /// solve's predictor (and the importance samples', at the design point).
    last: (Equilibrium<NZ, NP>, Sensitivities<NZ, NP>),
    /// The last one [`LimitState::gradient`] solved, until accepted.
    pending: Option<(Equilibrium<NZ, NP>, Sensitivities<NZ, NP>)>,
    solves: usize,
}

impl<M: Model<NZ, NP>, const NZ: usize, const NP: usize> MechanismLimit<'_, M, NZ, NP> {
    /// The equilibrium at u on the nominal branch, from the last one's
    /// first-order predictor.
    fn equilibrium(&mut self, u: &[f64]) -> Result<Equilibrium<NZ, NP>> {
        let b = self.map.from_normal(&self.b0, u).b;
        let (base, sens) = &self.last;
        let linear: [f64; NZ] =
            std::array::from_fn(|i| (0..NP).map(|k| sens.dz_db[i][k] * (b[k] - base.b[k])).sum::<f64>());
        let pred: [f64; NZ] = std::array::from_fn(|i| base.z[i] + linear[i]);
        self.solves += 1;
        let eq = solve(self.model, &pred, &b, base.omega, self.settings)?;
        let jumped = crate::stats::monte_carlo::jumped::<M, NZ, NP>(base, &linear, &eq.z, None, 0.0);
        // A departure from the predictor may be a smooth second-order
        // change: followed in steps from the base, the same branch arrives
        // at the same equilibrium with the same sign of det J throughout.
        let followed = jumped && self.follows(base, &b, &eq);
        if eq.lu.determinant_sign() != self.det0 || (jumped && !followed) {
            return Err(Error::NoDesignPoint {
                response: base.info.response_name(self.r),
                limit: self.limit.value(),
                reason: DesignPointFailure::LeftBranch { at: u.iter().map(|x| x * x).sum::<f64>().sqrt() },
            });
        }
        Ok(eq)
    }

    /// Whether `eq` (at parameters `b`) is where the branch through `base`
    /// arrives when followed in 8 steps of b, each solved from the last
    /// and keeping the sign of det J.
    fn follows(&self, base: &Equilibrium<NZ, NP>, b: &[f64; NP], eq: &Equilibrium<NZ, NP>) -> bool {
        let mut z = base.z;
        for step in 1..=8 {
            let t = step as f64 / 8.0;
            let bt: [f64; NP] = std::array::from_fn(|k| base.b[k] + t * (b[k] - base.b[k]));
            match solve(self.model, &z, &bt, base.omega, self.settings) {
                Ok(e) if e.lu.determinant_sign() == self.det0 => z = e.z,
                _ => return false,
            }
        }
        (0..NZ).all(|i| (z[i] - eq.z[i]).abs() <= 1e-8 * (eq.z[i].abs() + 1.0))
    }

    /// ±1: g = sign·(Y − limit)/σ₁.
    fn sign(&self) -> f64 {
        match self.limit {
            Limit::Above(_) => -1.0,
            Limit::Below(_) => 1.0,
        }
    }

    fn g_of(&self, y: f64) -> f64 {
        self.sign() * (y - self.limit.value()) / self.scale
    }
}

impl<M: Model<NZ, NP>, const NZ: usize, const NP: usize> LimitState for MechanismLimit<'_, M, NZ, NP> {
    fn dim(&self) -> usize {
        self.map.active.len()
    }

    fn gradient(&mut self, u: &[f64]) -> Result<(f64, Vec<f64>)> {
        let eq = self.equilibrium(u)?;
        let y = eq.response_value(self.r)?;
        let sens = sensitivities(self.model, &eq);
        let m = self.map.from_normal(&self.b0, u);
        let gb = sens.gradient(self.r);
        let k = self.sign() / self.scale;
        let d = self.dim();
        let grad: Vec<f64> =
            (0..d).map(|c| k * (0..d).map(|a| gb[self.map.active[a]] * m.db_du[a * d + c]).sum::<f64>()).collect();
        let g = self.g_of(y);
        self.pending = Some((eq, sens));
        Ok((g, grad))
    }

    fn hessian(&mut self, u: &[f64]) -> Result<Vec<f64>> {
        let eq = self.equilibrium(u)?;
        let sens = sensitivities(self.model, &eq);
        let so = second_order(self.model, &eq, &sens, &self.map.active);
        let (gb, hb) = (sens.gradient(self.r), so.hessian(self.r));
        let m = self.map.from_normal(&self.b0, u);
        let act = &self.map.active;
        let d = act.len();
        let k = self.sign() / self.scale;
        let mut h = vec![0.0; d * d];
        for c in 0..d {
            for e in 0..d {
                let mut acc = 0.0;
                for a in 0..d {
                    for a2 in 0..d {
                        acc += m.db_du[a * d + c] * hb[act[a]][act[a2]] * m.db_du[a2 * d + e];
                    }
                }
                if c == e {
                    acc += gb[act[c]] * m.d2b_du2[c];
                }
                h[c * d + e] = k * acc;
            }
        }
        if h.iter().any(|x| !x.is_finite()) {
            return Err(Error::NonFinite {
                what: "second derivative of the response",
                at: crate::error::NonFiniteAt::Whole,
                omega: eq.omega,
            });
        }
        Ok(h)
    }

    fn accept(&mut self) {
        if let Some(p) = self.pending.take() {
            self.last = p;
        }
    }

    fn value(&mut self, u: &[f64]) -> Result<f64> {
        // Importance samples all start from the design point's predictor.
        let eq = self.equilibrium(u)?;
        Ok(self.g_of(eq.response_value(self.r)?))
    }
}

/// The defect rates of both sides of a spec ([`crate::Study::spec_defects`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SpecDefects {
    /// Below the lower limit, if there is one.
    pub lower: Option<DefectRate>,
    /// Above the upper limit, if there is one.
    pub upper: Option<DefectRate>,
    /// The limits farther than [`crate::stats::reliability::MAX_BETA`]
    /// standard deviations from the nominal design (no design point; not in
    /// `lower`, `upper` or the sums), with their rate: 0 or 1 to within
    /// 5·10⁻³⁰⁸.
    pub beyond_reach: Vec<(Limit, f64)>,
}

impl SpecDefects {
    fn sides(&self) -> impl Iterator<Item = &DefectRate> {
        self.lower.iter().chain(self.upper.iter())
    }

    /// The rate of the limits beyond reach (0 or 1 each).
    fn beyond(&self) -> f64 {
        self.beyond_reach.iter().map(|b| b.1).sum()
    }

    /// The first-order normal estimate of the fraction outside (of the
    /// limits with a design point).
    pub fn first_order(&self) -> f64 {
        self.sides().map(|d| d.first_order).sum()
    }

    /// FORM: the sum of both sides' Φ(−β) (and the limits beyond reach).
    pub fn form(&self) -> f64 {
        self.sides().map(|d| d.form).sum::<f64>() + self.beyond()
    }

    /// SORM (Hohenbichler–Rackwitz) of both sides, where it applies to
    /// each.
    pub fn sorm(&self) -> Option<f64> {
        self.sides().map(|d| d.sorm.hohenbichler).sum::<Option<f64>>().map(|p| p + self.beyond())
    }

    /// Importance sampling of both sides and its standard error, where
    /// each side was sampled and has defects among its samples.
    pub fn importance(&self) -> Option<(f64, f64)> {
        self.sides().next()?;
        let mut p = 0.0;
        let mut var = 0.0;
        for d in self.sides() {
            let is = d.importance.as_ref().filter(|i| i.defects > 0)?;
            p += is.probability;
            var += is.standard_error.powi(2);
        }
        Some((p + self.beyond(), var.sqrt()))
    }
}
