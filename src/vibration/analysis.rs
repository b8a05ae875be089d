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
    // Without the derivatives (a non-finite dual number, say) the modes
    // still stand: every mode then carries the reason.
    let derivatives = match mode_sensitivities(model, eq, &sens, &md) {
        Ok(d) => d,
        Err(e) => md.modes.iter().map(|_| Err(e.clone())).collect(),
    };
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

/// A Monte Carlo of recomputed frequencies: the check of the first-order
/// σ(ω) of [`ModalAnalysis::sigma`] (each sample re-solved from the nominal
/// equilibrium and its modes recomputed). Its entries are the oscillating
/// and fluttering modes by rank (the order of [`Modes::modes`] without its
/// divergent and neutral modes, which come first there).
#[derive(Debug, Clone, PartialEq)]
pub struct FrequencyMonteCarlo {
    /// Samples drawn.
    pub samples: usize,
    /// Samples whose solve or modes failed, or whose number of oscillating
    /// modes differs from the nominal one (left out of the statistics).
    pub excluded: usize,
    /// Sample mean of each oscillating mode's frequency (by rank), rad/s.
    pub mean: Vec<f64>,
    /// Sample standard deviation of each, rad/s.
    pub sigma: Vec<f64>,
}

/// Most samples of [`frequency_monte_carlo`].
pub const MAX_FREQUENCY_SAMPLES: usize = 1_000_000;

/// `n` plain Monte Carlo samples of the tolerances (seeded; the same
/// numbers on every run), each re-solved from `eq` and its oscillating
/// frequencies recomputed.
pub fn frequency_monte_carlo<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    eq: &Equilibrium<NZ, NP>,
    tolerances: &Tolerances<NP>,
    n: usize,
    seed: u64,
    settings: &crate::solve::Settings,
) -> Result<FrequencyMonteCarlo> {
    use rand::SeedableRng;
    if !(2..=MAX_FREQUENCY_SAMPLES).contains(&n) {
        return Err(Error::InvalidInput(format!("{n} frequency samples: expected 2 to {MAX_FREQUENCY_SAMPLES}")));
    }
    let std = crate::stats::tolerances::Standardized::new(tolerances)?;
    if std.active.is_empty() {
        return Err(Error::InvalidInput("a Monte Carlo of frequencies needs at least one toleranced parameter".into()));
    }
    let oscillating =
        |md: &Modes| -> Vec<f64> { md.oscillating().into_iter().map(|i| md.modes[i].frequency).collect() };
    let nominal = oscillating(&modes(model, eq)?);
    let k = nominal.len();
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut xi = vec![0.0; std.active.len()];
    // Welford's running mean and sum of squares, about the nominal value.
    let (mut count, mut mean, mut m2) = (0usize, vec![0.0; k], vec![0.0; k]);
    for _ in 0..n {
        std.draw(&mut rng, &mut xi);
        let b = std.params(&eq.b, &xi);
        let Ok(e) = crate::solve::solve(model, &eq.z, &b, eq.omega, settings) else { continue };
        let Ok(md) = modes(model, &e) else { continue };
        let f = oscillating(&md);
        if f.len() != k {
            continue;
        }
        count += 1;
        for i in 0..k {
            let d = f[i] - nominal[i] - mean[i];
            mean[i] += d / count as f64;
            m2[i] += d * (f[i] - nominal[i] - mean[i]);
        }
    }
    if count < 2 {
        return Err(Error::InvalidInput(format!("{count} of {n} frequency samples were valid: expected at least 2")));
    }
    Ok(FrequencyMonteCarlo {
        samples: n,
        excluded: n - count,
        mean: mean.iter().zip(&nominal).map(|(m, f)| m + f).collect(),
        sigma: m2.iter().map(|s| (s / (count - 1) as f64).sqrt()).collect(),
    })
}
