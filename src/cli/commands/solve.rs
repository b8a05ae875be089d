//! `spintol solve`: one dynamic equilibrium with its stability.

use crate::cli::args::SolveArgs;
use crate::cli::common::{emit, solve_error, study, CliResult};
use crate::cli::json::{OutputJson, SettlesJson, SolveJson, StabilityJson, ValueJson};
use crate::cli::table::{num, plain, table};
use spintol::Stability;
use spintol::{ModelInfo, ScalarResidual};

/// Runs `spintol solve` on model `m`.
pub fn run<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &SolveArgs) -> CliResult {
    let st = study(m, &a.model, a.omega)?;
    let eq = st.equilibrium().map_err(|e| solve_error(M::NAME, a.omega, &e))?;
    let stab = eq.stability();
    // The complete verdict (the modes decide where the stiffness cannot);
    // a model without kinetic terms keeps the stiffness's.
    let verdict = st.stability_at(&eq).unwrap_or(stab.verdict);
    // Where the mechanism settles when this state is unstable.
    let unstable =
        matches!(verdict, Stability::Unstable { .. } | Stability::Flutter { .. } | Stability::Undecided { .. });
    let settles = unstable.then(|| st.stable_equilibrium().map(|s| s.z.to_vec()));
    let solved = Solved {
        z: eq.z.to_vec(),
        params: st.params().to_vec(),
        iterations: eq.iterations,
        residual: eq.residual,
        max_abs_residual: eq.max_abs_residual,
        condition: eq.condition(),
        verdict: verdict.label(),
        eigenvalues: stab.eigenvalues.clone(),
        settles,
        outputs: M::OUTPUTS.iter().map(|o| eq.value(o.name)).collect(),
    };
    report(&M::INFO, a, &solved)
}

/// A solved equilibrium with the sizes erased, for the report below
/// (compiled once for every model).
struct Solved {
    z: Vec<f64>,
    params: Vec<f64>,
    iterations: usize,
    residual: f64,
    max_abs_residual: f64,
    condition: f64,
    verdict: &'static str,
    eigenvalues: Vec<f64>,
    /// Where it settles if it is not stable: z there, or why not found.
    settles: Option<Result<Vec<f64>, spintol::Error>>,
    /// The model's outputs, in order.
    outputs: Vec<Result<f64, spintol::Error>>,
}

fn report(info: &ModelInfo, a: &SolveArgs, eq: &Solved) -> CliResult {
    let nz = eq.z.len();
    let nq = info.nq();
    let names = info.z_names();
    let value = |r: usize| ValueJson { name: names[r].clone(), value: eq.z[r], unit: info.z_unit(r) };
    let settles_json = eq.settles.as_ref().map(|r| match r {
        Ok(s) => SettlesJson {
            values: (0..nz).map(|i| ValueJson { name: names[i].clone(), value: s[i], unit: info.z_unit(i) }).collect(),
            error: None,
        },
        Err(e) => SettlesJson { values: Vec::new(), error: Some(e.to_string()) },
    });
    let doc = SolveJson {
        model: info.name,
        omega_rad_s: a.omega,
        parameters: info.parameters.iter().zip(&eq.params).map(|(p, v)| (p.name.to_string(), *v)).collect(),
        coordinates: (0..nq).map(value).collect(),
        multipliers: (nq..nz).map(value).collect(),
        outputs: info
            .outputs
            .iter()
            .zip(&eq.outputs)
            .map(|(o, v)| OutputJson {
                name: o.name,
                value: v.as_ref().ok().copied(),
                unit: o.unit,
                description: o.description,
                error: v.as_ref().err().map(ToString::to_string),
            })
            .collect(),
        iterations: eq.iterations,
        scaled_residual: eq.residual,
        max_abs_residual: eq.max_abs_residual,
        condition_number: eq.condition,
        stability: StabilityJson { verdict: eq.verdict, constrained_hessian_eigenvalues: eq.eigenvalues.clone() },
        settles_at: settles_json,
    };
    let rows: Vec<Vec<String>> =
        (0..nz).map(|r| vec![names[r].clone(), num(eq.z[r], 9), info.z_unit(r).to_string()]).collect();
    let outputs = if info.outputs.is_empty() {
        String::new()
    } else {
        let rows: Vec<Vec<String>> = info
            .outputs
            .iter()
            .zip(&eq.outputs)
            .map(|(o, v)| {
                let value = v.as_ref().map_or_else(|e| format!("({e})"), |v| num(*v, 9));
                vec![o.name.to_string(), value, o.unit.to_string(), o.description.to_string()]
            })
            .collect();
        format!("\n{}", table(&["output", "value", "unit", ""], &rows))
    };
    let text = format!(
        "{} at Ω = {} rad/s\n\n{}{outputs}\nNewton: {} iterations, scaled residual {:.1e}, max |F| {:.1e}, condition number {:.2e}\nstability: {} (constrained Hessian eigenvalues {})\n",
        info.name,
        plain(a.omega),
        table(&["", "value", "unit"], &rows),
        eq.iterations,
        eq.residual,
        eq.max_abs_residual,
        eq.condition,
        eq.verdict,
        eq.eigenvalues.iter().map(|e| num(*e, 4)).collect::<Vec<_>>().join(", ")
    );
    let mut text = text;
    match &eq.settles {
        Some(Ok(s)) => text.push_str(&format!(
            "this state is not a minimum of the amended potential: descending along its negative modes the mechanism settles at the stable equilibrium {}\n",
            (0..nz).map(|i| format!("{} = {}", names[i], num(s[i], 9))).collect::<Vec<_>>().join(", ")
        )),
        Some(Err(e)) => text.push_str(&format!("this state is not a minimum of the amended potential: {e}\n")),
        None => {}
    }
    emit(a.model.json, &doc, text)
}
