//! The rustdoc of a generated model: what the model is, the names of z and
//! b with units, nominal values and tolerances, and how to read them by
//! name; the `Study` alias with links to the methods.

use crate::mechanics::Equations;
use crate::schema::{CoordKind, Distribution, Model, Param};

/// The path to write in doc links to the runtime: `crate` inside spintol,
/// `spintol` (no leading `::`) from another crate.
fn link_root(runtime_path: &str) -> &str {
    runtime_path.trim_start_matches("::")
}

/// `x` for a table cell: `|` escaped, line breaks flattened.
fn cell(x: &str) -> String {
    x.replace('|', "\\|").replace(['\n', '\r'], " ")
}

/// A percentage without round-off digits: 99.73, not 99.72999999999999.
fn percent(fraction: f64) -> String {
    let s = format!("{:.10}", 100.0 * fraction);
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// A parameter's tolerance as the model file gives it.
fn tolerance(p: &Param) -> String {
    match &p.tolerance {
        None => "—".into(),
        Some(t) => {
            let amount = if t.percent { format!("±{} %", t.amount) } else { format!("±{}", t.amount) };
            match t.distribution {
                Distribution::Normal => format!("{amount} (normal, ±T at {} %)", percent(t.reliability)),
                Distribution::Uniform => format!("{amount} (uniform)"),
            }
        }
    }
}

/// The doc of the model's unit struct.
pub fn model_doc(model: &Model, eqs: &Equations, struct_name: &str, runtime_path: &str) -> String {
    let rt = link_root(runtime_path);
    let mut d = format!("The `{}` model from `{}`. {}\n\n", model.name, model.file, model.description.trim());
    d.push_str(
        "# Coordinates and multipliers: z = [q; λ]\n\n| index | name | unit | initial guess |\n|---|---|---|---|\n",
    );
    for (i, &c) in eqs.q_coords.iter().enumerate() {
        let c = &model.coords[c];
        let unit = match c.kind {
            CoordKind::Angle => "rad",
            CoordKind::Length => "m",
        };
        d.push_str(&format!("| {i} | `{}` | {unit} | {} |\n", c.name, c.initial));
    }
    for (k, n) in eqs.lambda_names.iter().enumerate() {
        d.push_str(&format!(
            "| {} | `lambda_{n}` | force or moment of constraint equation `{n}` | solved |\n",
            eqs.q_coords.len() + k
        ));
    }
    d.push_str(
        "\n# Parameters: b\n\n| index | name | unit | nominal | tolerance | description |\n|---|---|---|---|---|---|\n",
    );
    for (k, p) in model.params.iter().enumerate() {
        d.push_str(&format!(
            "| {k} | `{}` | {} | {} | {} | {} |\n",
            p.name,
            cell(p.unit.as_deref().unwrap_or("")),
            p.nominal,
            tolerance(p),
            cell(p.description.as_deref().unwrap_or(""))
        ));
    }
    let (q0, p0) = (
        eqs.q_coords.first().map_or("theta", |&c| model.coords[c].name.as_str()),
        model.params.first().map_or("k", |p| p.name.as_str()),
    );
    d.push_str(&format!(
        "\n# By name\n\nEvery result reads these names: \
         `{struct_name}::study(4.0).set(\"{p0}\", x)?.equilibrium()?.value(\"{q0}\")?`, \
         [`Sensitivities::d`]({rt}::Sensitivities::d)`(\"{q0}\", \"{p0}\")`, \
         [`Propagation::response`]({rt}::Propagation::response)`(\"{q0}\")`; \
         [`ModelInfo`]({rt}::ModelInfo) (`{struct_name}::INFO`) lists them at run time."
    ));
    d
}

/// The doc of the model's `Study` alias, with links to the methods.
pub fn study_alias_doc(struct_name: &str, runtime_path: &str) -> String {
    let rt = link_root(runtime_path);
    let methods = [
        ("set", "a parameter by name"),
        ("guess", "a coordinate's initial guess"),
        ("tolerance", "a tolerance"),
        ("equilibrium", "the equilibrium at the study's Ω"),
        ("sensitivities", "its exact sensitivities"),
        ("propagate", "first- and second-order statistics"),
        ("monte_carlo", "a Monte Carlo check"),
        ("sweep", "the branch over Ω"),
        ("critical_speeds", "critical speeds in a range"),
        ("zero_sensitivity_speeds", "speeds where a sensitivity vanishes"),
        ("place", "a design where it vanishes"),
        ("allocate", "tolerances that meet a spec"),
    ];
    let list: Vec<String> = methods.iter().map(|(m, what)| format!("[`{m}`]({rt}::Study::{m}) ({what})")).collect();
    format!(
        "A study of this model: the runtime's [`Study`]({rt}::Study) with this model's sizes, made by \
         [`{struct_name}::study`]. Its methods include {}.",
        list.join(", ")
    )
}
