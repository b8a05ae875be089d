//! Raw parse tree → validated [`Model`]. Every check that can be made without
//! the mechanics lives here, and each error points at the node it is about.
//! Errors are collected, not returned at the first one, so one build shows
//! them all.
//!
//! One function per section of the file reads it over a shared context
//! ([`context::Ctx`]: the expression pool, the names in scope, the nominal
//! parameters, the conditions and the diagnostics), in the order in which
//! later sections refer to earlier ones.

mod bodies;
mod constraints;
mod context;
mod displacements;
mod forces;
mod joints;
mod outputs;
mod parameters;
mod points;

use crate::diag::Diagnostic;
use crate::schema::load::load;
use crate::schema::model::Model;
use context::{Ctx, Scope};

/// Reads, parses and checks one model file. `name` becomes the module name.
pub fn validate(file: &str, source: &str, name: &str) -> Result<Model, Vec<Diagnostic>> {
    let (raw, index) = load(file, source).map_err(|mut d| {
        d.attach_source(source);
        vec![d]
    })?;
    let mut cx = Ctx::new(file, source, index);
    let Some(params) = parameters::parameters(&mut cx, &raw) else {
        return Err(crate::diag::finish(cx.diags, source));
    };
    let bodies = bodies::bodies(&mut cx, &raw);
    let Some(mut coords) = joints::coordinates(&mut cx, &raw) else {
        return Err(crate::diag::finish(cx.diags, source));
    };
    let omega = joints::rates(&mut cx, &raw, &mut coords);
    let (joints, parent_of) = joints::joints(&mut cx, &raw, &bodies, &coords);
    displacements::check_displacements(&mut cx, &joints, &coords);
    joints::tree(&mut cx, &raw, &bodies, &coords, &parent_of);
    let ordered = joints::parent_first(&joints, bodies.len());
    let points = points::points(&mut cx, &raw, &bodies);
    let constraints = constraints::constraints(&mut cx, &raw, &coords, &bodies, &points);
    let (forces, force_paths) = forces::forces(&mut cx, &raw, &ordered, &points, &bodies);
    let force_names: Vec<Option<String>> = raw.forces.iter().map(|f| f.name.clone()).collect();
    let scope = outputs::Scope {
        coords: &coords,
        bodies: &bodies,
        joints: &ordered,
        points: &points,
        constraints: &constraints,
        forces: &forces,
        force_names: &force_names,
    };
    let (outputs, quantities) = outputs::outputs(&mut cx, &raw, &scope);
    let gravity_path = if raw.gravity.is_some() { "gravity".to_string() } else { String::new() };
    let gravity = cx.vec3(&raw.gravity, "gravity", [0.0; 3], Scope::Params);

    if !cx.diags.is_empty() {
        return Err(crate::diag::finish(cx.diags, source));
    }
    let gravity = gravity.expect("no diagnostics means gravity parsed");
    Ok(Model {
        name: name.to_string(),
        file: file.to_string(),
        description: raw.description.unwrap_or_default(),
        pool: cx.pool,
        params,
        coords,
        omega,
        bodies,
        joints: ordered,
        points,
        constraints,
        forces,
        force_paths,
        force_names,
        outputs,
        quantities,
        conditions: cx.conditions,
        largest_value: cx.largest,
        gravity,
        gravity_path,
        index: cx.index,
        source: source.to_string(),
    })
}
