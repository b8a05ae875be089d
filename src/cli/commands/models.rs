//! `spintol models`: the compiled-in models, their coordinates, parameters,
//! default tolerances and operation counts.

use crate::cli::json::{CoordinateJson, ModelJson, ModelOutputJson, Named, OpsJson, ParameterJson};
use crate::cli::table::{num, table};
use spintol::Tolerances;
use spintol::{ModelInfo, ScalarResidual, ToleranceDistribution};

/// One model as JSON.
pub fn json<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: &M) -> ModelJson {
    let tol = Tolerances::from_model(m);
    ModelJson {
        name: M::NAME,
        file: M::FILE,
        description: M::DESCRIPTION,
        coordinates: M::COORDINATES
            .iter()
            .map(|c| CoordinateJson { name: c.name, unit: c.kind.unit(), initial_guess: c.initial })
            .collect(),
        multipliers: M::MULTIPLIERS.iter().map(|m| Named { name: format!("lambda_{m}"), unit: "N" }).collect(),
        parameters: M::PARAMETERS
            .iter()
            .enumerate()
            .map(|(k, p)| ParameterJson {
                name: p.name,
                nominal: p.nominal,
                unit: p.unit,
                description: p.description,
                default_tolerance: tol.get(k).as_ref().map(Into::into),
            })
            .collect(),
        outputs: M::OUTPUTS
            .iter()
            .map(|o| ModelOutputJson {
                name: o.name,
                unit: o.unit,
                description: o.description,
                spec_half_width: o.spec.map(|s| s.half_width),
                spec_reliability: o.spec.map(|s| s.reliability),
            })
            .collect(),
        operation_counts: M::OPS
            .iter()
            .map(|(n, c)| OpsJson {
                function: n,
                total: c.total(),
                add: c.add,
                mul: c.mul,
                div: c.div,
                sqrt: c.sqrt,
                trig: c.trig,
            })
            .collect(),
    }
}

/// One model as text.
pub fn text<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>() -> String {
    text_of(&M::INFO, M::FILE, M::DESCRIPTION)
}

/// A model as text from its description (compiled once for every model).
fn text_of(info: &ModelInfo, file: &str, description: &str) -> String {
    let mut s = format!("{} ({file})\n  {description}\n", info.name);
    let coords: Vec<String> = info.coordinates.iter().map(|c| format!("{} [{}]", c.name, c.kind.unit())).collect();
    s.push_str(&format!("  coordinates: {}\n", coords.join(", ")));
    if !info.multipliers.is_empty() {
        let m: Vec<String> = info.multipliers.iter().map(|m| format!("lambda_{m} [N]")).collect();
        s.push_str(&format!("  multipliers: {}\n", m.join(", ")));
    }
    let rows: Vec<Vec<String>> = info
        .parameters
        .iter()
        .map(|p| {
            let tol = p.tolerance.map_or("-".to_string(), |t| {
                let amount = if t.percent { format!("±{}%", t.amount) } else { format!("±{}", t.amount) };
                match t.distribution {
                    ToleranceDistribution::Normal { reliability } => {
                        format!("{amount} normal ({} %)", num(reliability * 100.0, 4))
                    }
                    ToleranceDistribution::Uniform => format!("{amount} uniform"),
                }
            });
            vec![format!("  {}", p.name), num(p.nominal, 6), p.unit.to_string(), tol, p.description.to_string()]
        })
        .collect();
    s.push_str(&table(&["  parameter", "nominal", "unit", "default tolerance", "description"], &rows));
    if !info.outputs.is_empty() {
        let rows: Vec<Vec<String>> = info
            .outputs
            .iter()
            .map(|o| {
                let spec =
                    o.spec.map_or("-".to_string(), |x| format!("±{} at {}", num(x.half_width, 4), x.reliability));
                vec![format!("  {}", o.name), o.unit.to_string(), spec, o.description.to_string()]
            })
            .collect();
        s.push_str(&table(&["  output", "unit", "spec", ""], &rows));
    }
    s.push('\n');
    s
}
