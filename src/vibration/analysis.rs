//! A modal analysis as the front door gives it: the modes of an
//! equilibrium, the exact derivatives of their frequencies, and the
//! first-order σ of each frequency under the tolerances.

use super::derivatives::{mode_sensitivities, ModeSensitivity};
use super::modes::{modes, Modes};
use crate::error::{Error, Result};
use crate::model::ScalarResidual;
use crate::sensitivity::sensitivities;
use crate::solve::Equilibrium;
use crate::stats::propagate::first_order_sigma;
use crate::stats::Tolerances;

/// The modes of one equilibrium with what tolerances do to them.
#[derive(Debug, Clone)]
pub struct ModalAnalysis {
    /// The modes and the stability verdict.
    pub modes: Modes,
    /// Each mode's exact frequency derivatives, or why it has none (a
    /// repeated or neutral mode), in [`Modes::modes`] order.
    pub derivatives: Vec<std::result::Result<ModeSensitivity, Error>>,
    /// First-order σ of each mode's frequency (rad/s; of its growth rate
    /// for a divergent mode) under the tolerances: None without a
    /// derivative or where it overflows.
    pub sigma: Vec<Option<f64>>,
}

impl ModalAnalysis {
    /// dω/db of mode `mode` (index into [`Modes::modes`]) with respect to a
    /// parameter by name, or "omega" for dω/dΩ.
    pub fn d(&self, mode: usize, param: &str) -> Result<f64> {
        let d = self.derivative(mode)?;
        if param == "omega" {
            return Ok(d.d_domega);
        }
        Ok(d.d_db[self.modes.info.param_index(param)?])
    }

    /// The derivatives of mode `mode`, or why it has none.
    pub fn derivative(&self, mode: usize) -> Result<&ModeSensitivity> {
        match self.derivatives.get(mode) {
            Some(Ok(d)) => Ok(d),
            Some(Err(e)) => Err(e.clone()),
            None => Err(Error::InvalidInput(format!(
                "mode {mode} of {}: expected an index below {}",
                self.modes.modes.len(),
                self.modes.modes.len()
            ))),
        }
    }
}

/// The modal analysis of the solved equilibrium `eq` under `tolerances`.
pub fn analyse<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    eq: &Equilibrium<NZ, NP>,
    tolerances: &Tolerances<NP>,
) -> Result<ModalAnalysis> {
    let md = modes(model, eq)?;
    let sens = sensitivities(model, eq);
    let derivatives = mode_sensitivities(model, eq, &sens, &md)?;
    let cov = tolerances.covariance();
    let sigma = derivatives
        .iter()
        .map(|d| {
            d.as_ref()
                .ok()
                .map(|d| {
                    let g: [[f64; NP]; 1] = [std::array::from_fn(|k| d.d_db[k])];
                    first_order_sigma(&g, &cov)[0]
                })
                .filter(|s| s.is_finite())
        })
        .collect();
    Ok(ModalAnalysis { modes: md, derivatives, sigma })
}
