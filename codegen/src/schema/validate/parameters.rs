//! The `parameters:` section: names, nominal values and tolerances.

use super::context::{short, Ctx, MAX_PARAMETERS, MAX_VALUE};
use crate::schema::model::{Param, Tolerance};
use crate::schema::raw::{Distribution, RawModel, RawParam, RawValue};

/// The parameters, declared first so that their symbols have the smallest
/// ids; `None` (with an error) for more than [`MAX_PARAMETERS`].
pub(super) fn parameters(cx: &mut Ctx, raw: &RawModel) -> Option<Vec<Param>> {
    if raw.parameters.0.len() > MAX_PARAMETERS {
        cx.err_key("parameters", format!("{} parameters, expected at most {MAX_PARAMETERS}", raw.parameters.0.len()));
        return None;
    }
    let mut params = Vec::new();
    for (pname, p) in &raw.parameters.0 {
        let path = format!("parameters.{pname}");
        if !cx.check_name(pname, &path, "parameter", true) {
            continue;
        }
        if !p.value.is_finite() {
            cx.err(&format!("{path}.value"), "parameter value is not finite, expected a finite number");
        } else if p.value.abs() > MAX_VALUE {
            cx.err(&format!("{path}.value"), format!("parameter value {} is beyond {MAX_VALUE:e} in size, expected a value of a physical size (the equations multiply values together, and overflow f64)", short(p.value)));
        }
        cx.note_size(&format!("{path}.value"), p.value);
        let (sym, e) = cx.pool.symbol(pname);
        cx.params.push((pname.clone(), e));
        cx.param_map.insert(pname.clone(), e);
        cx.param_nominals.push((sym, p.value));
        cx.names.insert(pname.clone(), path.clone());
        let tolerance = p.tolerance.as_ref().and_then(|t| parse_tolerance(cx, t, p, &format!("{path}.tolerance")));
        if tolerance.is_none() && (p.distribution.is_some() || p.reliability.is_some()) && p.tolerance.is_none() {
            cx.err(&path, "`distribution` and `reliability` need a `tolerance`");
        }
        params.push(Param {
            name: pname.clone(),
            nominal: p.value,
            tolerance,
            unit: p.unit.clone(),
            description: p.description.clone(),
            sym,
        });
    }
    Some(params)
}

fn parse_tolerance(cx: &mut Ctx, t: &RawValue, p: &RawParam, path: &str) -> Option<Tolerance> {
    let (amount, percent) = match t {
        RawValue::Num(x) => (*x, false),
        RawValue::Text(s) => {
            let s = s.trim();
            let (num, percent) = match s.strip_suffix('%') {
                Some(n) => (n.trim(), true),
                None => (s, false),
            };
            match num.parse::<f64>() {
                Ok(v) => (v, percent),
                Err(_) => {
                    cx.err(path, format!("malformed tolerance `{s}`, expected a number (absolute half-width) or a percentage such as `0.3%`"));
                    return None;
                }
            }
        }
    };
    if !(amount >= 0.0 && amount.is_finite()) {
        cx.err(path, format!("tolerance {amount} is negative or not finite, expected a half-width ≥ 0"));
        return None;
    }
    if percent && p.value == 0.0 && amount > 0.0 {
        cx.err(path, format!("a tolerance of {amount}% of a nominal value of 0 is zero, expected an absolute half-width (a number in the parameter's unit)"));
        return None;
    }
    if p.distribution == Some(Distribution::Uniform) && p.reliability.is_some() {
        cx.err(
            &path.replace(".tolerance", ".reliability"),
            "`reliability` applies to a normal tolerance only (a uniform one covers all parts within ±T), expected no `reliability` or `distribution: normal`",
        );
        return None;
    }
    let reliability = p.reliability.unwrap_or(0.9973);
    if !(0.01..1.0).contains(&reliability) {
        cx.err(
            &path.replace(".tolerance", ".reliability"),
            format!("reliability {reliability} is outside [0.01, 1), expected a probability such as 0.9973"),
        );
        return None;
    }
    Some(Tolerance { amount, percent, distribution: p.distribution.unwrap_or(Distribution::Normal), reliability })
}
