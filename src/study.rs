//! A few-lines front door: a model, a spin rate, parameter values and
//! tolerances; then the equilibrium, its sensitivities, the statistics or a
//! Monte Carlo comparison.

use crate::error::{Error, Result};
use crate::model::{param_index, Model};
use crate::sensitivity::{sensitivities, Sensitivities};
use crate::solve::{solve, Equilibrium, Settings};
use crate::stats::monte_carlo::{monte_carlo, McResult, McSettings, Progress};
use crate::stats::propagate::{propagate, Propagation};
use crate::stats::{Tolerance, Tolerances};

/// One operating point of one model with its tolerances.
#[derive(Debug, Clone)]
pub struct Study<M: Model<NZ, NP>, const NZ: usize, const NP: usize> {
    pub model: M,
    pub omega: f64,
    pub params: [f64; NP],
    pub guess: [f64; NZ],
    pub tolerances: Tolerances<NP>,
    pub settings: Settings,
}

impl<M: Model<NZ, NP>, const NZ: usize, const NP: usize> Study<M, NZ, NP> {
    /// Nominal parameters, the model's initial guess, and no tolerances (use
    /// [`Study::model_tolerances`] for the model file's defaults).
    pub fn new(model: M, omega: f64) -> Self {
        Study {
            model,
            omega,
            params: M::NOMINAL,
            guess: M::INITIAL_GUESS,
            tolerances: Tolerances::none(),
            settings: Settings::default(),
        }
    }

    /// The tolerances stated in the model file.
    pub fn model_tolerances(mut self) -> Self {
        self.tolerances = Tolerances::from_model::<M, NZ>();
        self
    }

    fn index(name: &str) -> Result<usize> {
        param_index::<M, NZ, NP>(name).ok_or_else(|| {
            let names: Vec<&str> = M::PARAMETERS.iter().map(|p| p.name).collect();
            Error::InvalidInput(format!(
                "model `{}` has no parameter `{name}`; expected one of {}",
                M::NAME,
                names.join(", ")
            ))
        })
    }

    /// Sets a parameter value by name.
    pub fn set(mut self, name: &str, value: f64) -> Result<Self> {
        let k = Self::index(name)?;
        self.params[k] = value;
        Ok(self)
    }

    /// Sets (or replaces) the tolerance of a parameter by name.
    pub fn tolerance(mut self, name: &str, tol: Tolerance) -> Result<Self> {
        let k = Self::index(name)?;
        self.tolerances.entries[k] = Some(tol);
        Ok(self)
    }

    /// Correlates two toleranced parameters.
    pub fn correlate(mut self, a: &str, b: &str, rho: f64) -> Result<Self> {
        let (i, j) = (Self::index(a)?, Self::index(b)?);
        self.tolerances.correlate(i, j, rho).map_err(|_| {
            Error::InvalidInput(format!(
                "correlation {rho} of `{a}` and `{b}`: expected two different parameters and −1 < ρ < 1"
            ))
        })?;
        Ok(self)
    }

    pub fn equilibrium(&self) -> Result<Equilibrium<NZ, NP>> {
        solve(&self.model, self.omega, &self.params, &self.guess, &self.settings)
    }

    pub fn sensitivities(&self) -> Result<Sensitivities<NZ, NP>> {
        Ok(sensitivities(&self.model, &self.equilibrium()?))
    }

    pub fn propagate(&self) -> Result<Propagation<NZ, NP>> {
        propagate(&self.model, &self.equilibrium()?, &self.tolerances)
    }

    pub fn monte_carlo(&self, mc: &McSettings) -> Result<McResult> {
        self.monte_carlo_with_progress(mc, None)
    }

    pub fn monte_carlo_with_progress(&self, mc: &McSettings, progress: Option<Progress>) -> Result<McResult> {
        let eq = self.equilibrium()?;
        let s = sensitivities(&self.model, &eq);
        monte_carlo(&self.model, &eq, &s, &self.tolerances, mc, progress)
    }
}
