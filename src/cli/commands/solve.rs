//! `spintol solve`: one dynamic equilibrium with its stability.

use crate::cli::args::SolveArgs;
use crate::cli::common::{emit, solve_error, study, unit_of, CliResult};
use crate::cli::json::{SettlesJson, SolveJson, StabilityJson, ValueJson};
use crate::cli::table::{num, plain, table};
use spintol::ScalarResidual;
use spintol::Stability;

/// Runs `spintol solve` on model `m`.
pub fn run<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &SolveArgs) -> CliResult {
    let st = study(m, &a.model, a.omega)?;
    let eq = st.equilibrium().map_err(|e| solve_error(M::NAME, a.omega, &e))?;
    let stab = eq.stability();
    let names = M::INFO.z_names();
    let value = |r: usize| ValueJson { name: names[r].clone(), value: eq.z[r], unit: unit_of::<M, NZ, NP>(r) };
    // Where the mechanism settles when this state is unstable.
    let unstable = matches!(stab.verdict, Stability::Unstable { .. } | Stability::Undecided { .. });
    let settles = unstable.then(|| st.stable_equilibrium());
    let settles_json = settles.as_ref().map(|r| match r {
        Ok(s) => SettlesJson {
            values: (0..NZ)
                .map(|i| ValueJson { name: names[i].clone(), value: s.z[i], unit: unit_of::<M, NZ, NP>(i) })
                .collect(),
            error: None,
        },
        Err(e) => SettlesJson { values: Vec::new(), error: Some(e.to_string()) },
    });
    let doc = SolveJson {
        model: M::NAME,
        omega_rad_s: a.omega,
        parameters: M::PARAMETERS.iter().zip(st.params()).map(|(p, v)| (p.name.to_string(), *v)).collect(),
        coordinates: (0..M::NQ).map(value).collect(),
        multipliers: (M::NQ..NZ).map(value).collect(),
        iterations: eq.iterations,
        scaled_residual: eq.residual,
        max_abs_residual: eq.max_abs_residual,
        condition_number: eq.condition(),
        stability: StabilityJson {
            verdict: stab.verdict.label(),
            constrained_hessian_eigenvalues: stab.eigenvalues.clone(),
        },
        settles_at: settles_json,
    };
    let rows: Vec<Vec<String>> =
        (0..NZ).map(|r| vec![names[r].clone(), num(eq.z[r], 9), unit_of::<M, NZ, NP>(r).to_string()]).collect();
    let text = format!(
        "{} at Ω = {} rad/s\n\n{}\nNewton: {} iterations, scaled residual {:.1e}, max |F| {:.1e}, condition number {:.2e}\nstability: {} (constrained Hessian eigenvalues {})\n",
        M::NAME,
        plain(a.omega),
        table(&["", "value", "unit"], &rows),
        eq.iterations,
        eq.residual,
        eq.max_abs_residual,
        eq.condition(),
        stab.verdict.label(),
        stab.eigenvalues.iter().map(|e| num(*e, 4)).collect::<Vec<_>>().join(", ")
    );
    let mut text = text;
    match &settles {
        Some(Ok(s)) => text.push_str(&format!(
            "this state is not a minimum of the amended potential: descending along its negative modes the mechanism settles at the stable equilibrium {}\n",
            (0..NZ).map(|i| format!("{} = {}", names[i], num(s.z[i], 9))).collect::<Vec<_>>().join(", ")
        )),
        Some(Err(e)) => text.push_str(&format!("this state is not a minimum of the amended potential: {e}\n")),
        None => {}
    }
    emit(a.model.json, &doc, text)
}
