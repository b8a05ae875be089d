//! Emission: one Rust module per model (quote! → syn → prettyplease) and an
//! index file that declares them all.
//!
//! Each module holds a unit struct implementing the runtime's `Model` trait
//! with allocation-free functions on fixed-size arrays. Generated files begin
//! with an `@generated` line and are deterministic: the same model gives the
//! same bytes.

pub mod code;
mod docs;
mod tape;

use crate::diag::Diagnostic;
use crate::expr::{ExprId, ExprPool, SymId};
use crate::input::camel;
use crate::mechanics::Equations;
use crate::opcount::OpCount;
use crate::options::EmitOptions;
use crate::schema::{CoordKind, Distribution, Model, Relation};
use code::Input;
use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};
use std::collections::HashMap;

/// One generated module.
pub struct GeneratedModule {
    /// Module name: the model file's stem (`governor`).
    pub name: String,
    /// Name of the generated unit struct, the stem in CamelCase (`Governor`).
    pub struct_name: String,
    /// The model file as named in diagnostics and in the generated header.
    pub file: String,
    /// The model's `description`, trimmed.
    pub description: String,
    /// The generated Rust source, beginning with its `// @generated` line.
    pub source: String,
    /// Operation count of every generated function, by function name.
    pub ops: Vec<(String, OpCount)>,
    /// Expression nodes the generation built (both derivations, when the
    /// alternative forms were derived).
    pub nodes: usize,
    /// Simplification steps the generation took (terms and factors handled
    /// by the expression constructors), a measure of generation time.
    pub work: u64,
    /// Wall time of each generation stage, in order (`validate`,
    /// `equations`, `derivatives`, `code`, `format`).
    pub timings: Vec<(&'static str, std::time::Duration)>,
}

fn lit(v: f64) -> TokenStream {
    if !v.is_finite() {
        return code::non_finite(v);
    }
    let l = Literal::f64_unsuffixed(v.abs());
    if v < 0.0 {
        quote! { -#l }
    } else {
        quote! { #l }
    }
}

struct Symbols {
    z: Vec<SymId>,
    b: Vec<SymId>,
    omega: SymId,
    u: Vec<SymId>,
    v: Vec<SymId>,
    inputs: HashMap<SymId, Input>,
}

/// One function to generate: its name, doc, extra parameters, output type and
/// the (lvalue, expression) pairs it writes.
struct Func {
    name: &'static str,
    doc: String,
    extra: TokenStream,
    out_ty: TokenStream,
    /// Non-zero outputs only.
    outputs: Vec<(TokenStream, ExprId)>,
    /// Number of entries of the output.
    total: usize,
    /// The pool the outputs live in (0: the model's, 1: the alternative's).
    pool: usize,
}

/// Most entries of the full second-derivative tensor ∂²F/∂b² (NZ · NP²)
/// a model may have: its array is allocated by the runtime and every entry
/// differentiated here.
pub const MAX_TENSOR_ENTRIES: usize = 25_000_000;

/// Generated locals carry a prefix per kind (`p_` parameters, `q_`
/// coordinates, `l_` multipliers), so that no user name can clash with
/// another kind's, with a temporary (`tN`), an argument or a Rust keyword.
fn local(prefix: &str, name: &str) -> Ident {
    Ident::new(&format!("{prefix}{name}"), Span::call_site())
}

/// The generated module of one model, or a diagnostic if the model's
/// equations grew past the pool's node limit or hold a non-finite constant.
///
/// `alt` is the same model derived in forward mode with full flattening
/// (Π = ∂L/∂q, L = V_eff + λ·Φᶜ, as one derivative per coordinate instead
/// of one reverse sweep), when it was small enough to build: each function
/// is emitted from whichever of the two gives fewer operations.
pub fn module(
    model: &mut Model,
    eqs: &Equations,
    mut alt: Option<(Model, Equations)>,
    opts: &EmitOptions,
) -> Result<GeneratedModule, Diagnostic> {
    let rt = opts.runtime_tokens()?;
    check_tensor_size(model, eqs)?;
    let mut syms = symbols(model, eqs);
    let mut alt_syms = alt.as_mut().map(|(m, e)| symbols(m, e));
    let clock = std::time::Instant::now();
    let funcs = {
        let alt = match (alt.as_mut(), alt_syms.as_mut()) {
            (Some((m, e)), Some(sy)) => Some(Pipeline { model: m, eqs: e, syms: sy }),
            _ => None,
        };
        functions(Pipeline { model, eqs, syms: &syms }, alt)
    };
    let mut funcs = funcs?;
    let kinetic = if opts.kinetic { kinetic_functions(model, eqs, opts.tape_above) } else { None };
    if let Some((kinetic, energy, qdot)) = kinetic {
        for (i, &s) in qdot.iter().enumerate() {
            let i = Literal::usize_unsuffixed(i);
            syms.inputs.insert(s, Input::Inline(quote! { qdot[#i] }));
        }
        funcs.push(kinetic);
        funcs.push(energy);
    }
    let mut timings = vec![("derivatives", clock.elapsed())];
    let clock = std::time::Instant::now();
    if model.pool.exceeded() {
        return Err(model.too_large());
    }
    let alt_model = alt.as_ref().map(|(m, _)| m);
    check_outputs(model, alt_model, &funcs)?;
    let sname = format_ident!("{}", camel(&model.name));
    let mut emitted = Emitted { methods: vec![domain_method(model, &syms.inputs, &rt)?], ..Emitted::default() };
    for f in &funcs {
        let (pool, inputs) = match (alt_model, &alt_syms) {
            (Some(m), Some(sy)) if f.pool == 1 => (&m.pool, &sy.inputs),
            _ => (&model.pool, &syms.inputs),
        };
        let sizes = Sizes { nz: eqs.residual.len(), np: model.params.len(), tape_above: opts.tape_above };
        emitted.add(model, pool, inputs, f, &rt, &sname, sizes)?;
    }
    let tokens = module_tokens(model, eqs, opts, &rt, &sname, &emitted);
    timings.push(("code", clock.elapsed()));
    let clock = std::time::Instant::now();
    let file_ast: syn::File = syn::parse2(tokens).map_err(|e| {
        model.diag_at("", format!("internal error: the generated code does not parse ({e}); please report this model"))
    })?;
    let header = format!("// @generated by spintol-codegen from {}. Do not edit.\n", model.file);
    let source = header + &prettyplease::unparse(&file_ast);
    timings.push(("format", clock.elapsed()));
    Ok(GeneratedModule {
        name: model.name.clone(),
        struct_name: sname.to_string(),
        file: model.file.clone(),
        description: model.description.trim().to_string(),
        source,
        ops: emitted.ops,
        nodes: model.pool.len() + alt.as_ref().map_or(0, |(m, _)| m.pool.len()),
        work: model.pool.work() + alt.as_ref().map_or(0, |(m, _)| m.pool.work()),
        timings,
    })
}

/// Refuses a model whose full ∂²F/∂b² would pass [`MAX_TENSOR_ENTRIES`].
fn check_tensor_size(model: &Model, eqs: &Equations) -> Result<(), Diagnostic> {
    let entries = (eqs.q.len() + eqs.lambda.len()).saturating_mul(eqs.params.len().saturating_mul(eqs.params.len()));
    if entries > MAX_TENSOR_ENTRIES {
        return Err(model.diag_at(
            "parameters",
            format!(
                "{} parameters with {} unknowns make {entries} entries of ∂²F/∂b², expected at most {MAX_TENSOR_ENTRIES} (fewer parameters)",
                eqs.params.len(),
                eqs.q.len() + eqs.lambda.len()
            ),
        ));
    }
    Ok(())
}

/// Every non-zero output is a line of code: past [`MAX_OUTPUTS`] the source
/// (and the memory to format it) grows beyond what rustc compiles in
/// reasonable time, whatever the operations per entry.
fn check_outputs(model: &Model, alt: Option<&Model>, funcs: &[Func]) -> Result<(), Diagnostic> {
    for f in funcs {
        let pool = match (alt, f.pool) {
            (Some(m), 1) => &m.pool,
            _ => &model.pool,
        };
        let written = f.outputs.iter().filter(|o| !pool.is_zero(o.1)).count();
        if written > MAX_OUTPUTS {
            return Err(model.diag_at(
                "",
                format!(
                    "the generated `{}` has {written} non-zero entries, expected at most {MAX_OUTPUTS} (each is a line of code): fewer parameters acting on the same terms",
                    f.name
                ),
            ));
        }
    }
    Ok(())
}

/// The sizes a function's code depends on, and the size past which it is
/// written as a tape.
#[derive(Clone, Copy)]
struct Sizes {
    nz: usize,
    np: usize,
    tape_above: Option<usize>,
}

/// The methods of the generated `Model` impl, the generic residual's impl
/// and the operation count of each function, as they are emitted.
#[derive(Default)]
struct Emitted {
    methods: Vec<TokenStream>,
    generic_residual: TokenStream,
    /// `outputs_generic`, inside the generic residual's impl (models with
    /// outputs only).
    generic_outputs: TokenStream,
    /// `KINETIC` and `kinetic_generic`, inside the generic residual's impl
    /// (models whose kinetic terms were generated).
    generic_kinetic: TokenStream,
    ops: Vec<(String, OpCount)>,
}

impl Emitted {
    /// Emits function `f` from `pool` as a method (the residual also as the
    /// body of the generic residual), with its operation count in its doc.
    #[allow(clippy::too_many_arguments)]
    fn add(
        &mut self,
        model: &Model,
        pool: &ExprPool,
        inputs: &HashMap<SymId, Input>,
        f: &Func,
        rt: &TokenStream,
        sname: &Ident,
        sizes: Sizes,
    ) -> Result<(), Diagnostic> {
        let nz = sizes.nz;
        let numbers = if matches!(f.name, "residual" | "outputs" | "kinetic" | "kinetic_energy") {
            code::Numbers::Generic
        } else {
            code::Numbers::F64
        };
        if numbers == code::Numbers::F64 && f.name != "v_eff" && !f.name.starts_with("outputs") {
            let roots: Vec<ExprId> = f.outputs.iter().map(|o| o.1).collect();
            if sizes.tape_above.is_some_and(|t| code::size(pool, &roots) > t) {
                return self.add_taped(model, pool, inputs, f, rt, sizes);
            }
        }
        let emitted = code::emit_in(pool, inputs, &f.outputs, numbers);
        if emitted.non_finite {
            return Err(non_finite(model, f.name));
        }
        let c = emitted.ops;
        let doc = format!(
            "{}\n\nGenerated: {} non-zero outputs of {}; {} operations ({} add, {} mul, {} div, {} sqrt, {} sin/cos).",
            f.doc,
            emitted.written,
            f.total,
            c.total(),
            c.add,
            c.mul,
            c.div,
            c.sqrt,
            c.trig
        );
        self.ops.push((f.name.to_string(), c));
        let body = emitted.body;
        let partial = emitted.written < f.total;
        if f.name == "kinetic" {
            self.generic_kinetic.extend(kinetic_method(rt, &doc, &body));
            return Ok(());
        }
        if f.name == "kinetic_energy" {
            self.generic_kinetic.extend(kinetic_energy_method(rt, &doc, &body));
            return Ok(());
        }
        let method = match f.name {
            "residual_jacobian" => residual_jacobian_method(f, &doc, &body, nz),
            "outputs" => {
                let fill = if partial {
                    quote! { for x in out.iter_mut() { *x = T::c(0.0); } }
                } else {
                    quote! {}
                };
                let gdoc = format!(
                    "{doc}\n\nIn any [`Scalar`]({}::scalar::Scalar) type: `out` holds at least NY entries.",
                    rt.to_string().replace(' ', "")
                );
                self.generic_outputs = quote! {
                    #[doc = #gdoc]
                    #[inline]
                    fn outputs_generic<T: #rt::scalar::Scalar>(&self, z: &[T; NZ], b: &[T; NP], omega: T, out: &mut [T]) {
                        #fill
                        #body
                    }
                };
                quote! {
                    #[doc = #doc]
                    #[inline]
                    fn outputs(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64, out: &mut [f64]) {
                        #rt::ScalarResidual::outputs_generic(self, z, b, omega, out)
                    }
                    #[inline(never)]
                    fn output_magnitudes(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64, out: &mut [f64]) {
                        #rt::scalar::output_magnitudes(self, z, b, omega, out)
                    }
                }
            }
            "residual" => {
                self.generic_residual = generic_residual(rt, sname, &body, partial);
                quote! {
                    #[doc = #doc]
                    #[inline]
                    fn residual(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64, out: &mut [f64; NZ]) {
                        #rt::ScalarResidual::residual_generic(self, z, b, omega, out)
                    }
                }
            }
            "v_eff" => quote! {
                #[doc = #doc]
                #[inline]
                fn v_eff(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64) -> f64 {
                    let out: f64;
                    #body
                    out
                }
            },
            _ => {
                let name = format_ident!("{}", f.name);
                let (extra, out_ty) = (&f.extra, &f.out_ty);
                let zero_fill = if partial {
                    zero_fill(out_ty)
                } else {
                    quote! {}
                };
                quote! {
                    #[doc = #doc]
                    #[inline]
                    fn #name(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64, #extra out: &mut #out_ty) {
                        #zero_fill
                        #body
                    }
                }
            }
        };
        self.methods.push(method);
        Ok(())
    }

    /// Emits `f` as a tape ([`tape`]) the runtime interprets: for functions
    /// past [`EmitOptions::tape_above`], whose straight-line code would
    /// take rustc minutes.
    fn add_taped(
        &mut self,
        model: &Model,
        pool: &ExprPool,
        inputs: &HashMap<SymId, Input>,
        f: &Func,
        rt: &TokenStream,
        sizes: Sizes,
    ) -> Result<(), Diagnostic> {
        let (nz, np) = (sizes.nz, sizes.np);
        let mut arrays: Vec<tape::Array> = vec![("z", nz), ("b", np), ("omega", 1)];
        let extra = argument_names(&f.extra);
        arrays.extend(extra.iter().map(|n| (n.as_str(), nz)));
        let out_arrays: Vec<tape::OutArray> = if f.name == "residual_jacobian" {
            vec![("f", vec![nz]), ("j", vec![nz, nz])]
        } else {
            vec![("out", dims(&f.out_ty, nz, np))]
        };
        let code = code::emit(pool, inputs, &f.outputs);
        if code.non_finite {
            return Err(non_finite(model, f.name));
        }
        let t = tape::compile(&code.body, &arrays, &out_arrays).map_err(|e| {
            model.diag_at(
                "",
                format!("internal error: `{}` cannot be written as a tape ({e}); please report this model", f.name),
            )
        })?;
        let c = code.ops;
        let doc = format!(
            "{}\n\nGenerated: {} non-zero outputs of {}; {} operations ({} add, {} mul, {} div, {} sqrt, {} sin/cos), evaluated from a tape of {} instructions over {} slots (the function is larger than the generator's `tape_above`).",
            f.doc, code.written, f.total, c.total(), c.add, c.mul, c.div, c.sqrt, c.trig, t.instructions, t.slots
        );
        self.ops.push((f.name.to_string(), c));
        let (digits, slots, n_in) = (&t.digits, t.slots, t.inputs);
        let consts = t.consts.iter().map(|&v| lit(v));
        let extra_inputs = extra.iter().map(|n| {
            let n = format_ident!("{}", n);
            quote! { &#n[..], }
        });
        let outs: Vec<TokenStream> =
            out_arrays.iter().map(|(name, d)| flattened(&format_ident!("{}", name), d.len())).collect();
        let tape = quote! {
            static TAPE: #rt::tape::Tape = #rt::tape::Tape::new(#digits, &[#(#consts),*], #slots, #n_in);
            TAPE.run(&[&z[..], &b[..], &[omega], #(#extra_inputs)*], &mut [#(#outs),*]);
        };
        let method = if f.name == "residual_jacobian" {
            residual_jacobian_method(f, &doc, &tape, nz)
        } else {
            let name = format_ident!("{}", f.name);
            let (extra, out_ty) = (&f.extra, &f.out_ty);
            let fill = if code.written < f.total {
                zero_fill(out_ty)
            } else {
                quote! {}
            };
            quote! {
                #[doc = #doc]
                fn #name(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64, #extra out: &mut #out_ty) {
                    #fill
                    #tape
                }
            }
        };
        self.methods.push(method);
        Ok(())
    }
}

/// The error for a generated function that needs a non-finite constant.
fn non_finite(model: &Model, function: &str) -> Diagnostic {
    model.diag_at("", format!("the generated `{function}` holds a non-finite constant (a division by zero or a root of a negative number in the model's formulas), expected finite equations"))
}

/// The names of a function's extra arguments (`u: &[f64; NZ], v: …`).
fn argument_names(extra: &TokenStream) -> Vec<String> {
    let tokens: Vec<proc_macro2::TokenTree> = extra.clone().into_iter().collect();
    tokens
        .windows(2)
        .filter_map(|w| match (&w[0], &w[1]) {
            (proc_macro2::TokenTree::Ident(i), proc_macro2::TokenTree::Punct(p)) if p.as_char() == ':' => {
                Some(i.to_string())
            }
            _ => None,
        })
        .collect()
}

/// The dimensions of an output type such as `[[f64; NP]; NZ]`, outermost
/// first.
fn dims(ty: &TokenStream, nz: usize, np: usize) -> Vec<usize> {
    let mut tokens: Vec<proc_macro2::TokenTree> = ty.clone().into_iter().collect();
    let mut out = Vec::new();
    while let [proc_macro2::TokenTree::Group(g)] = tokens.as_slice() {
        let inner: Vec<proc_macro2::TokenTree> = g.stream().into_iter().collect();
        let Some(semi) =
            inner.iter().rposition(|t| matches!(t, proc_macro2::TokenTree::Punct(p) if p.as_char() == ';'))
        else {
            break;
        };
        let n = match inner[semi + 1..].iter().map(|t| t.to_string()).collect::<String>().as_str() {
            "NZ" => nz,
            "NP" => np,
            other => other.parse().unwrap_or(0),
        };
        out.push(n);
        tokens = inner[..semi].to_vec();
    }
    out
}

/// An output array as the flat slice a tape writes: `&mut out[..]`,
/// `out.as_flattened_mut()`, …
fn flattened(name: &Ident, depth: usize) -> TokenStream {
    match depth {
        0 | 1 => quote! { &mut #name[..] },
        _ => {
            let flattens = (1..depth - 1).map(|_| quote! { .as_flattened_mut() });
            quote! { #name.as_flattened_mut() #(#flattens)* }
        }
    }
}

/// `residual_jacobian`: outputs `f[i]` then `j[i][k]`, each zero-filled
/// where it is not written in full.
fn residual_jacobian_method(f: &Func, doc: &str, body: &TokenStream, nz: usize) -> TokenStream {
    let is_f =
        |l: &TokenStream| matches!(l.clone().into_iter().next(), Some(proc_macro2::TokenTree::Ident(i)) if i == "f");
    let written_f = f.outputs.iter().filter(|(l, _)| is_f(l)).count();
    let written_j = f.outputs.len() - written_f;
    let fill_f = if written_f < nz {
        quote! { f.fill(0.0); }
    } else {
        quote! {}
    };
    let fill_j = if written_j < nz * nz {
        quote! { for x in j.iter_mut().flatten() { *x = 0.0; } }
    } else {
        quote! {}
    };
    quote! {
        #[doc = #doc]
        #[inline]
        fn residual_jacobian(&self, z: &[f64; NZ], b: &[f64; NP], omega: f64, f: &mut [f64; NZ], j: &mut [[f64; NZ]; NZ]) {
            #fill_f
            #fill_j
            #body
        }
    }
}

/// The residual in any number type: f64 calls it with T = f64 (the same
/// machine code), dual numbers and SIMD lanes with theirs.
fn generic_residual(rt: &TokenStream, sname: &Ident, body: &TokenStream, partial: bool) -> TokenStream {
    let fill = if partial {
        quote! { for x in out.iter_mut() { *x = T::c(0.0); } }
    } else {
        quote! {}
    };
    let gdoc = "The residual F = [Π; Φᶜ] in any [`Scalar`](".to_string() + &rt.to_string().replace(' ', "") + "::scalar::Scalar) type: dual numbers carry derivatives through it, SIMD lanes evaluate several samples at once.";
    quote! {
        #[allow(unused_variables, unused_mut, non_snake_case, clippy::all)]
        impl #rt::ScalarResidual<NZ, NP> for #sname {
            #[doc = #gdoc]
            #[inline]
            fn residual_generic<T: #rt::scalar::Scalar>(&self, z: &[T; NZ], b: &[T; NP], omega: T, out: &mut [T; NZ]) {
                #fill
                #body
            }
        }
    }
}

/// `KINETIC` and `kinetic_generic` (mass matrix M and gyroscopic matrix G,
/// NQ × NQ row-major each, zero-filled first).
fn kinetic_method(rt: &TokenStream, doc: &str, body: &TokenStream) -> TokenStream {
    let gdoc = format!(
        "{doc}\n\nIn any [`Scalar`]({}::scalar::Scalar) type: `m` and `g` hold at least NQ² entries each.",
        rt.to_string().replace(' ', "")
    );
    quote! {
        const KINETIC: bool = true;
        #[doc = #gdoc]
        #[inline]
        fn kinetic_generic<T: #rt::scalar::Scalar>(&self, z: &[T; NZ], b: &[T; NP], omega: T, m: &mut [T], g: &mut [T]) {
            for x in m.iter_mut() { *x = T::c(0.0); }
            for x in g.iter_mut() { *x = T::c(0.0); }
            #body
        }
    }
}

/// `kinetic_energy_generic`: T(q, q̇) with the driven joints at their rates.
fn kinetic_energy_method(rt: &TokenStream, doc: &str, body: &TokenStream) -> TokenStream {
    let gdoc = format!(
        "{doc}\n\nIn any [`Scalar`]({}::scalar::Scalar) type: `qdot` holds at least NQ entries.",
        rt.to_string().replace(' ', "")
    );
    quote! {
        #[doc = #gdoc]
        #[inline]
        #[allow(unused_assignments)]
        fn kinetic_energy_generic<T: #rt::scalar::Scalar>(&self, z: &[T; NZ], qdot: &[T], b: &[T; NP], omega: T) -> T {
            let mut out = T::c(0.0);
            #body
            out
        }
    }
}

/// Most free coordinates for which the kinetic terms of small vibrations
/// (M and G, NQ² entries each) are generated; past it, and past the
/// options' `tape_above` in size, a model has no modal analysis (the
/// runtime says so) and its build costs what the equilibrium needs.
pub const MAX_KINETIC_COORDINATES: usize = 40;

/// The kinetic terms of small vibrations (SPEC §9) as one function writing
/// `m[i·NQ + j]` = M_ij and `g[i·NQ + j]` = G_ij, the kinetic energy T(q, q̇)
/// as another (what `verify` checks them against), and the velocity
/// symbols T is written in; None past [`MAX_KINETIC_COORDINATES`] or
/// `tape_above`.
fn kinetic_functions(
    model: &mut Model,
    eqs: &Equations,
    tape_above: Option<usize>,
) -> Option<(Func, Func, Vec<SymId>)> {
    let nq = eqs.q.len();
    if nq == 0 || nq > MAX_KINETIC_COORDINATES {
        return None;
    }
    let k = crate::mechanics::kinetic(model, eqs);
    if model.pool.exceeded() {
        return None;
    }
    let pool = &model.pool;
    let mut outputs = Vec::new();
    for (name, rows) in [("m", &k.mass), ("g", &k.gyro)] {
        let name = format_ident!("{}", name);
        for (i, row) in rows.iter().enumerate() {
            for (j, &e) in row.iter().enumerate() {
                if !pool.is_zero(e) {
                    let idx = Literal::usize_unsuffixed(i * nq + j);
                    outputs.push((quote! { #name[#idx] }, e));
                }
            }
        }
    }
    let mut roots: Vec<ExprId> = outputs.iter().map(|o| o.1).collect();
    roots.push(k.energy);
    if tape_above.is_some_and(|t| code::size(pool, &roots) > t) {
        return None;
    }
    let kinetic = Func {
        name: "kinetic",
        doc: "The kinetic terms of small vibrations about a steady state: `m[i·NQ + j]` = M_ij, the mass matrix of the free coordinates (T = ½ q̇ᵀ M q̇ + q̇ᵀ g + T₀), and `g[i·NQ + j]` = G_ij = ∂g_i/∂q_j − ∂g_j/∂q_i, the gyroscopic (Coriolis) matrix.".to_string(),
        extra: TokenStream::new(),
        out_ty: TokenStream::new(),
        outputs,
        total: 2 * nq * nq,
        pool: 0,
    };
    let energy = Func {
        name: "kinetic_energy",
        doc: "The kinetic energy T(q, q̇) with the free coordinates moving at `qdot` and the driven joints at their rates (what `verify` checks `kinetic_generic` against).".to_string(),
        extra: TokenStream::new(),
        out_ty: TokenStream::new(),
        outputs: vec![(quote! { out }, k.energy)],
        total: 1,
        pool: 0,
    };
    Some((kinetic, energy, k.qdot))
}

/// The generic residual's impl with `outputs_generic` added to its items.
fn with_generic_outputs(imp: &TokenStream, outputs: &TokenStream) -> TokenStream {
    let mut tokens: Vec<proc_macro2::TokenTree> = imp.clone().into_iter().collect();
    if let Some(proc_macro2::TokenTree::Group(g)) = tokens.last().cloned() {
        let mut inner = g.stream();
        inner.extend(outputs.clone());
        let last = tokens.len() - 1;
        tokens[last] = proc_macro2::TokenTree::Group(proc_macro2::Group::new(g.delimiter(), inner));
    }
    tokens.into_iter().collect()
}

/// The runtime's description of the model's coordinates, multipliers,
/// parameters (with tolerances) and operation counts, as the constants of
/// its `Model` impl.
fn model_constants(model: &Model, eqs: &Equations, rt: &TokenStream, ops: &[(String, OpCount)]) -> TokenStream {
    let nm = eqs.lambda.len();
    let coords = eqs.q_coords.iter().map(|&i| {
        let c = &model.coords[i];
        let name = &c.name;
        let kind = match c.kind {
            CoordKind::Angle => quote! { #rt::CoordKind::Angle },
            CoordKind::Length => quote! { #rt::CoordKind::Length },
        };
        let init = lit(c.initial);
        quote! { #rt::Coordinate { name: #name, kind: #kind, initial: #init } }
    });
    let mult_names = eqs.lambda_names.iter();
    let params = model.params.iter().map(|p| {
        let name = &p.name;
        let nominal = lit(p.nominal);
        let unit = p.unit.clone().unwrap_or_default();
        let description = p.description.clone().unwrap_or_default();
        let tol = match &p.tolerance {
            None => quote! { ::core::option::Option::None },
            Some(t) => {
                let amount = lit(t.amount);
                let percent = t.percent;
                let dist = match t.distribution {
                    Distribution::Normal => {
                        let r = lit(t.reliability);
                        quote! { #rt::ToleranceDistribution::Normal { reliability: #r } }
                    }
                    Distribution::Uniform => quote! { #rt::ToleranceDistribution::Uniform },
                };
                quote! { ::core::option::Option::Some(#rt::ToleranceSpec { amount: #amount, percent: #percent, distribution: #dist }) }
            }
        };
        quote! { #rt::Parameter { name: #name, nominal: #nominal, unit: #unit, description: #description, tolerance: #tol } }
    });
    let nominal = model.params.iter().map(|p| lit(p.nominal));
    let initial = eqs.q_coords.iter().map(|&i| lit(model.coords[i].initial)).chain((0..nm).map(|_| lit(0.0)));
    let op_entries = ops.iter().map(|(n, c)| {
        let (a, m, d, s, t) = (c.add, c.mul, c.div, c.sqrt, c.trig);
        quote! { (#n, #rt::OpCount { add: #a, mul: #m, div: #d, sqrt: #s, trig: #t }) }
    });
    let (mname, file, description) = (&model.name, &model.file, model.description.trim());
    let outputs = if model.outputs.is_empty() {
        quote! {}
    } else {
        let items = model.outputs.iter().map(|o| {
            let (name, unit, description) = (&o.name, &o.unit, &o.description);
            let spec = match o.spec {
                Some((t, r)) => quote! { Some(#rt::OutputSpec { half_width: #t, reliability: #r }) },
                None => quote! { None },
            };
            quote! { #rt::Output { name: #name, unit: #unit, description: #description, spec: #spec } }
        });
        quote! { const OUTPUTS: &'static [#rt::Output] = &[#(#items),*]; }
    };
    quote! {
        #outputs
        const NAME: &'static str = #mname;
        const FILE: &'static str = #file;
        const DESCRIPTION: &'static str = #description;
        const NQ: usize = NQ;
        const COORDINATES: &'static [#rt::Coordinate] = &[#(#coords),*];
        const MULTIPLIERS: &'static [&'static str] = &[#(#mult_names),*];
        const PARAMETERS: &'static [#rt::Parameter] = &[#(#params),*];
        const NOMINAL: [f64; NP] = [#(#nominal),*];
        const INITIAL_GUESS: [f64; NZ] = [#(#initial),*];
        const OPS: &'static [(&'static str, #rt::OpCount)] = &[#(#op_entries),*];
    }
}

/// The whole module: the unit struct, the sizes, the type aliases, the
/// `study` constructor and the `Model` impl with its methods.
fn module_tokens(
    model: &Model,
    eqs: &Equations,
    opts: &EmitOptions,
    rt: &TokenStream,
    sname: &Ident,
    emitted: &Emitted,
) -> TokenStream {
    let (nq, nm, np) = (eqs.q.len(), eqs.lambda.len(), eqs.params.len());
    let nz = nq + nm;
    let ny = if eqs.outputs.is_empty() {
        quote! {}
    } else {
        let n = eqs.outputs.len();
        quote! {
            /// Number of outputs Y (the model file's `outputs:`).
            pub const NY: usize = #n;
        }
    };
    let struct_name = sname.to_string();
    let mname = &model.name;
    let constants = model_constants(model, eqs, rt, &emitted.ops);
    let methods = &emitted.methods;
    let mut extra = emitted.generic_outputs.clone();
    extra.extend(emitted.generic_kinetic.clone());
    let generic_residual = if extra.is_empty() {
        emitted.generic_residual.clone()
    } else {
        with_generic_outputs(&emitted.generic_residual, &extra)
    };
    let struct_doc = docs::model_doc(model, eqs, &struct_name, &opts.runtime_path);
    let study_doc = format!(
        "A study of `{mname}` at spin rate `omega` (rad/s): nominal parameters, the model file's initial guess, no tolerances."
    );
    let study_alias_doc = docs::study_alias_doc(&struct_name, &opts.runtime_path);
    quote! {
        #[doc = #struct_doc]
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
        pub struct #sname;

        /// Number of free coordinates q.
        pub const NQ: usize = #nq;
        /// Number of Lagrange multipliers λ (constraint equations).
        pub const NM: usize = #nm;
        /// Size of z = [q; λ] and of the residual.
        pub const NZ: usize = #nz;
        /// Number of design parameters b.
        pub const NP: usize = #np;
        #ny

        #[doc = #study_alias_doc]
        pub type Study = #rt::Study<#sname, NZ, NP>;
        /// An equilibrium of this model.
        pub type Equilibrium = #rt::Equilibrium<NZ, NP>;
        /// First-order sensitivities of this model's equilibrium.
        pub type Sensitivities = #rt::Sensitivities<NZ, NP>;
        /// Tolerances on this model's parameters.
        pub type Tolerances = #rt::Tolerances<NP>;
        /// Statistics of this model's equilibrium under tolerances.
        pub type Propagation = #rt::Propagation<NZ, NP>;
        /// A branch of this model's equilibria traced over Ω.
        pub type Branch = #rt::Branch<NZ>;
        /// A sweep of this model over Ω (what `Study::sweep` returns).
        pub type Sweep = #rt::Sweep<NZ>;
        /// Second-order sensitivities of this model's equilibrium.
        pub type SecondOrder = #rt::SecondOrder<NZ, NP>;
        /// The critical speeds of this model found in a range.
        pub type CriticalSearch = #rt::CriticalSearch<NZ>;
        /// The zero-sensitivity speeds of this model found in a range.
        pub type ZeroSearch = #rt::ZeroSearch<NZ>;

        impl #sname {
            #[doc = #study_doc]
            pub fn study(omega: f64) -> Study {
                #rt::Study::new(#sname, omega)
            }
        }

        // Generated functions take every argument whether they use it or not,
        // and keep the model's own (mathematical) names for locals.
        #[allow(unused_variables, unused_mut, non_snake_case, clippy::all)]
        impl #rt::Model<NZ, NP> for #sname {
            #constants
            #(#methods)*
        }

        #generic_residual
    }
}

/// The direction symbols u, v of one model's pool and how every symbol
/// reaches the generated code.
fn symbols(model: &mut Model, eqs: &Equations) -> Symbols {
    let nq = eqs.q.len();
    let nz = nq + eqs.lambda.len();
    let u: Vec<SymId> = (0..nz).map(|i| model.pool.symbol(&format!("u{i}")).0).collect();
    let v: Vec<SymId> = (0..nz).map(|i| model.pool.symbol(&format!("v{i}")).0).collect();
    let mut inputs: HashMap<SymId, Input> = HashMap::new();
    for (i, &s) in eqs.q.iter().enumerate() {
        let name = local("q_", &model.coords[eqs.q_coords[i]].name);
        let i = Literal::usize_unsuffixed(i);
        inputs.insert(s, Input::Local { name, source: quote! { z[#i] } });
    }
    for (k, &s) in eqs.lambda.iter().enumerate() {
        let i = Literal::usize_unsuffixed(nq + k);
        let name = local("l_", &eqs.lambda_names[k]);
        inputs.insert(s, Input::Local { name, source: quote! { z[#i] } });
    }
    for (k, p) in model.params.iter().enumerate() {
        let name = local("p_", &p.name);
        let k = Literal::usize_unsuffixed(k);
        inputs.insert(p.sym, Input::Local { name, source: quote! { b[#k] } });
    }
    inputs.insert(eqs.omega, Input::Inline(quote! { omega }));
    for i in 0..nz {
        let l = Literal::usize_unsuffixed(i);
        inputs.insert(u[i], Input::Inline(quote! { u[#l] }));
        inputs.insert(v[i], Input::Inline(quote! { v[#l] }));
    }
    Symbols { z: eqs.z(), b: eqs.params.clone(), omega: eqs.omega, u, v, inputs }
}

/// One derivation of the model: its pool, equations and symbols.
struct Pipeline<'a> {
    model: &'a mut Model,
    eqs: &'a Equations,
    syms: &'a Symbols,
}

/// `parameter_domain`: the first of the model's parameter conditions (masses
/// and link lengths positive, stiffnesses and moments of inertia not
/// negative, written formulas defined, ...) that `b` violates; and, for a
/// model whose rates are defined only at some speeds (`sqrt(omega)`),
/// `speed_domain`, the first condition on (b, Ω) violated. Conditions on
/// constants were checked at build time and are not emitted.
fn domain_method(model: &Model, inputs: &HashMap<SymId, Input>, rt: &TokenStream) -> Result<TokenStream, Diagnostic> {
    let params = domain_checks(model, inputs, rt, false);
    let n = params.1;
    let body = params.0;
    let doc = format!(
        "The first parameter condition of the model that `b` violates ({n} condition{} on parameters).",
        if n == 1 { "" } else { "s" }
    );
    let mut out = quote! {
        #[doc = #doc]
        fn parameter_domain(&self, b: &[f64; NP]) -> ::core::option::Option<#rt::DomainViolation> {
            #body
        }
    };
    let (body, n) = domain_checks(model, inputs, rt, true);
    if n > 0 {
        let doc = format!(
            "The first condition on (b, Ω) of the model's rates that is violated ({n} condition{}).",
            if n == 1 { "" } else { "s" }
        );
        out.extend(quote! {
            #[doc = #doc]
            fn speed_domain(&self, b: &[f64; NP], omega: f64) -> ::core::option::Option<#rt::DomainViolation> {
                #body
            }
        });
    }
    Ok(out)
}

/// The body of a domain method: the conditions that involve Ω (`speed`) or
/// not, each evaluated and tested; with their number.
fn domain_checks(model: &Model, inputs: &HashMap<SymId, Input>, rt: &TokenStream, speed: bool) -> (TokenStream, usize) {
    let mut seen = std::collections::HashSet::new();
    let conds: Vec<_> = model
        .conditions
        .iter()
        .filter(|c| c.speed == speed && model.pool.as_const(c.expr).is_none() && seen.insert((c.expr, c.relation)))
        .collect();
    let n = conds.len();
    let outputs: Vec<(TokenStream, ExprId)> = conds
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let i = Literal::usize_unsuffixed(i);
            (quote! { g[#i] }, c.expr)
        })
        .collect();
    let emitted = code::emit(&model.pool, inputs, &outputs);
    let body = emitted.body;
    let checks = conds.iter().enumerate().map(|(i, c)| {
        let i = Literal::usize_unsuffixed(i);
        let what = &c.what;
        // Written so that NaN fails each test.
        let test = match c.relation {
            Relation::Positive => quote! { g[#i] > 0.0 },
            Relation::NonNegative => quote! { g[#i] >= 0.0 },
            Relation::NonZero => quote! { g[#i].abs() > 0.0 },
        };
        quote! {
            if !(#test) {
                return ::core::option::Option::Some(#rt::DomainViolation { condition: #what, value: g[#i] });
            }
        }
    });
    let body = quote! {
        let mut g = [0.0_f64; #n];
        #body
        #(#checks)*
        ::core::option::Option::None
    };
    (body, n)
}

/// Statement that zeroes `*out` in place: `out.fill(0.0)` for a vector and
/// nested `flatten`s for matrices and tensors, never a temporary array on
/// the stack (a [[[f64; NP]; NP]; NZ] temporary overflows it for large NP).
fn zero_fill(ty: &TokenStream) -> TokenStream {
    let depth = ty.to_string().matches('[').count();
    if depth <= 1 {
        return quote! { out.fill(0.0); };
    }
    let flattens = (0..depth - 1).map(|_| quote! { .flatten() });
    quote! {
        for x in out.iter_mut() #(#flattens)* {
            *x = 0.0;
        }
    }
}

/// The outputs of one function: lvalues and expressions of the non-zero
/// entries only (the function zero-fills the rest), and the entry count.
struct Outputs {
    entries: Vec<(TokenStream, ExprId)>,
    total: usize,
}

/// `out[i]` for each non-zero entry.
fn vec_out(pool: &ExprPool, items: &[ExprId]) -> Outputs {
    vec_named(pool, items, &format_ident!("out"))
}

/// `name[i]` for each non-zero entry.
fn vec_named(pool: &ExprPool, items: &[ExprId], name: &Ident) -> Outputs {
    let entries = items
        .iter()
        .enumerate()
        .filter(|&(_, &e)| !pool.is_zero(e))
        .map(|(i, &e)| {
            let i = Literal::usize_unsuffixed(i);
            (quote! { #name[#i] }, e)
        })
        .collect();
    Outputs { entries, total: items.len() }
}

/// `out[i][j]` for each non-zero entry of a row-major matrix.
fn mat_out(pool: &ExprPool, rows: &[Vec<ExprId>]) -> Outputs {
    mat_named(pool, rows, &format_ident!("out"))
}

/// `name[i][j]` for each non-zero entry of a row-major matrix.
fn mat_named(pool: &ExprPool, rows: &[Vec<ExprId>], name: &Ident) -> Outputs {
    let mut entries = Vec::new();
    let mut total = 0;
    for (i, row) in rows.iter().enumerate() {
        total += row.len();
        for (j, &e) in row.iter().enumerate() {
            if pool.is_zero(e) {
                continue;
            }
            let (i, j) = (Literal::usize_unsuffixed(i), Literal::usize_unsuffixed(j));
            entries.push((quote! { #name[#i][#j] }, e));
        }
    }
    Outputs { entries, total }
}

fn func(name: &'static str, doc: &str, extra: TokenStream, out_ty: TokenStream, chosen: (usize, Outputs)) -> Func {
    let (pool, outputs) = chosen;
    Func { name, doc: doc.to_string(), extra, out_ty, outputs: outputs.entries, total: outputs.total, pool }
}

/// Simplification work each optional candidate derivation may take: the
/// per-coordinate second derivatives in a copy of the model's pool, and the
/// whole forward-mode derivation in its own pool (lib.rs). They cost about
/// the model's size times its number of coordinates, so they are tried on
/// small models only; past the budget they are dropped, never half used.
pub const FORWARD_BUDGET: u64 = 300_000;

/// Largest model (expression nodes of its reverse-mode derivation) that is
/// also derived in forward mode. The reference models have 100 to 410; on
/// chains of 4 segments (700 nodes) and more the reverse-mode forms already
/// win every function.
pub const ALTERNATIVE_MAX_NODES: usize = 1000;

/// How the second derivatives contracted with directions are formed.
#[derive(Clone, Copy, PartialEq)]
enum Mode {
    /// By forward-mode sweeps along the directions (F_z v, then its
    /// tangent along u): linear in the size of F.
    Tangent,
    /// As sums over the Jacobian's entries, differentiated per coordinate:
    /// often shorter on a few coordinates.
    PerCoordinate,
}

/// Every generated function's expressions, derived from one form of F.
struct Derived {
    f: Vec<ExprId>,
    jac: Vec<Vec<ExprId>>,
    fb: Vec<Vec<ExprId>>,
    fw: Vec<ExprId>,
    zz: Vec<ExprId>,
    zp: Vec<Vec<ExprId>>,
    /// Non-zero entries (i, k, l, ∂²F_i/∂b_k∂b_l).
    pp: Vec<(usize, usize, usize, ExprId)>,
    zw: Vec<ExprId>,
    pw: Vec<Vec<ExprId>>,
    ww: Vec<ExprId>,
}

/// Largest size ([`code::size`]) a generated function may have. The
/// 100-segment chain's largest has about 2·10⁵; a function of 2·10⁶ is
/// some 40 MB of Rust, past what rustc compiles in reasonable time.
pub const MAX_FUNCTION_SIZE: usize = 2_000_000;

/// Largest number of non-zero outputs of one generated function (lines of
/// code): 200 000 lines are some 8 MB of Rust.
pub const MAX_OUTPUTS: usize = 200_000;

/// Largest total size of a model's generated functions ([`code::size`],
/// before factor sharing). Emitting and formatting hold every function's
/// tokens: about 1 kB of memory per operation of this estimate, so 10⁶
/// (examples/chain.rs at 160 segments has 0.94·10⁶) take about 1 GB and
/// 6 s to generate, and give some 15 MB of Rust; beyond
/// it a model is refused before any code is written (docs/models.md,
/// "Limits").
pub const MAX_TOTAL_SIZE: usize = 1_000_000;

impl Derived {
    /// The sizes of the generated functions, as (name, size), counting the
    /// Jacobian three times (`jacobian`, `jacobian_magnitude` and the
    /// combined `residual_jacobian` are emitted separately).
    fn total_size(&self, pool: &ExprPool) -> (usize, String) {
        let flat: Vec<ExprId> = self.jac.iter().flatten().copied().collect();
        let jac = code::size(pool, &flat);
        let (name, largest) = self.largest_function(pool).unwrap_or(("residual", 0));
        let rest: usize = [
            self.f.clone(),
            self.fb.iter().flatten().copied().collect(),
            self.fw.clone(),
            self.zz.clone(),
            self.zp.iter().flatten().copied().collect(),
            self.pp.iter().map(|e| e.3).collect(),
            self.zw.clone(),
            self.pw.iter().flatten().copied().collect(),
            self.ww.clone(),
        ]
        .iter()
        .map(|roots| code::size(pool, roots))
        .sum();
        (rest + 3 * jac, format!("the largest, `{name}`, about {largest}"))
    }

    /// The generated function with the most operations, as (name, size).
    fn largest_function(&self, pool: &ExprPool) -> Option<(&'static str, usize)> {
        let flat = |m: &[Vec<ExprId>]| -> Vec<ExprId> { m.iter().flatten().copied().collect() };
        let pp: Vec<ExprId> = self.pp.iter().map(|e| e.3).collect();
        let mut both = self.f.clone();
        both.extend(flat(&self.jac));
        [
            ("residual", self.f.clone()),
            ("residual_jacobian", both),
            ("d_params", flat(&self.fb)),
            ("d_omega", self.fw.clone()),
            ("d2_zz", self.zz.clone()),
            ("d2_zp", flat(&self.zp)),
            ("d2_pp", pp),
            ("d2_zw", self.zw.clone()),
            ("d2_pw", flat(&self.pw)),
            ("d2_ww", self.ww.clone()),
        ]
        .into_iter()
        .map(|(n, roots)| (n, code::size(pool, &roots)))
        .max_by_key(|&(_, s)| s)
    }
}

/// The derivatives of `form`, or `None` once the pool's work passes
/// `budget` (checked between stages).
fn derive(pool: &mut ExprPool, eqs: &Equations, s: &Symbols, mode: Mode, budget: u64) -> Option<Derived> {
    let over = |pool: &ExprPool| pool.work() > budget || pool.exceeded();
    let f = eqs.residual.clone();
    let jac = eqs.jacobian.clone();
    let fb: Vec<Vec<ExprId>> = f.iter().map(|&fi| s.b.iter().map(|&bk| pool.diff(fi, bk)).collect()).collect();
    let fw: Vec<ExprId> = f.iter().map(|&fi| pool.diff(fi, s.omega)).collect();
    if over(pool) {
        return None;
    }
    let u_e: Vec<ExprId> = s.u.iter().map(|&x| pool.symbol_expr(x)).collect();
    let v_e: Vec<ExprId> = s.v.iter().map(|&x| pool.symbol_expr(x)).collect();
    let (jv, zz) = match mode {
        Mode::Tangent => {
            let seeds_v: Vec<(SymId, ExprId)> = s.z.iter().copied().zip(v_e.iter().copied()).collect();
            let seeds_u: Vec<(SymId, ExprId)> = s.z.iter().copied().zip(u_e.iter().copied()).collect();
            let jv = pool.tangent(&f, &seeds_v);
            let zz = pool.tangent(&jv, &seeds_u);
            (jv, zz)
        }
        Mode::PerCoordinate => {
            let jv: Vec<ExprId> = jac
                .iter()
                .map(|row| {
                    let terms: Vec<ExprId> = row.iter().zip(&v_e).map(|(&a, &b)| pool.mul(a, b)).collect();
                    pool.sum(terms)
                })
                .collect();
            if over(pool) {
                return None;
            }
            let zz: Vec<ExprId> = jv.iter().map(|&e| pool.directional(e, &s.z, &u_e)).collect();
            (jv, zz)
        }
    };
    if over(pool) {
        return None;
    }
    let zp: Vec<Vec<ExprId>> = jv.iter().map(|&e| s.b.iter().map(|&bk| pool.diff(e, bk)).collect()).collect();
    let mut pp = Vec::new();
    for (i, row) in fb.iter().enumerate() {
        for (k, &e) in row.iter().enumerate() {
            if pool.is_zero(e) {
                continue;
            }
            for (l, &bl) in s.b.iter().enumerate() {
                let d = pool.diff(e, bl);
                if !pool.is_zero(d) {
                    pp.push((i, k, l, d));
                }
            }
        }
    }
    if over(pool) {
        return None;
    }
    let zw: Vec<ExprId> = jv.iter().map(|&e| pool.diff(e, s.omega)).collect();
    let pw: Vec<Vec<ExprId>> = fb.iter().map(|row| row.iter().map(|&e| pool.diff(e, s.omega)).collect()).collect();
    let ww: Vec<ExprId> = fw.iter().map(|&e| pool.diff(e, s.omega)).collect();
    if over(pool) {
        return None;
    }
    Some(Derived { f, jac, fb, fw, zz, zp, pp, zw, pw, ww })
}

/// The candidate (pool, outputs) with the fewest emitted operations (the
/// first on a tie).
fn cheapest(
    pools: &[(&ExprPool, &HashMap<SymId, Input>)],
    candidates: Vec<(usize, Outputs)>,
) -> (usize, (usize, Outputs)) {
    if candidates.len() == 1 {
        return (0, candidates.into_iter().next().expect("one candidate"));
    }
    let costs: Vec<u32> = candidates
        .iter()
        .map(|(p, c)| {
            let (pool, inputs) = pools[*p];
            code::emit(pool, inputs, &c.entries).ops.total()
        })
        .collect();
    let best = (0..costs.len()).min_by_key(|&i| (costs[i], i)).expect("candidates are not empty");
    (best, candidates.into_iter().nth(best).expect("index in range"))
}

/// Every generated function, each from its cheapest candidate form; a
/// diagnostic if the model's own derivation outgrew the pool's limits.
fn functions(mut main: Pipeline, mut alt: Option<Pipeline>) -> Result<Vec<Func>, Diagnostic> {
    let mut forms = main_forms(&mut main)?;
    if let Some(a) = alt.as_mut() {
        alt_forms(a, &mut forms);
    }
    let outs = output_derivatives(&mut main.model.pool, main.eqs, main.syms);
    if main.model.pool.exceeded() {
        return Err(main.model.too_large());
    }
    if forms.iter().all(|f| f.0 == 0) {
        alt = None;
    }
    let pools: Vec<(&ExprPool, &HashMap<SymId, Input>)> = std::iter::once((&main.model.pool, &main.syms.inputs))
        .chain(alt.as_ref().map(|a| (&a.model.pool, &a.syms.inputs)))
        .collect();
    let forms = Forms { pools, forms };
    let magnitudes = [
        &main.eqs.jacobian_magnitude,
        alt.as_ref().map_or(&main.eqs.jacobian_magnitude, |a| &a.eqs.jacobian_magnitude),
    ];
    let mut funcs = residual_functions(&forms, main.eqs.v_eff, magnitudes);
    funcs.extend(parameter_functions(&forms, main.syms.b.len()));
    if let Some(o) = outs {
        funcs.extend(output_functions(forms.pools[0].0, &o, main.syms.b.len()));
    }
    Ok(funcs)
}

/// The outputs Y and the derivatives the runtime needs, as
/// [`Derived`] holds those of F (directions u, v in z).
struct OutputDerived {
    y: Vec<ExprId>,
    yz: Vec<Vec<ExprId>>,
    yb: Vec<Vec<ExprId>>,
    yw: Vec<ExprId>,
    zz: Vec<ExprId>,
    zb: Vec<Vec<ExprId>>,
    bb: Vec<(usize, usize, usize, ExprId)>,
    zw: Vec<ExprId>,
    bw: Vec<Vec<ExprId>>,
    ww: Vec<ExprId>,
}

/// The derivatives of the model's outputs (None without outputs), by
/// forward sweeps for the directional second derivatives.
fn output_derivatives(pool: &mut ExprPool, eqs: &Equations, s: &Symbols) -> Option<OutputDerived> {
    if eqs.outputs.is_empty() {
        return None;
    }
    let y = eqs.outputs.clone();
    let yz: Vec<Vec<ExprId>> = y.iter().map(|&e| s.z.iter().map(|&x| pool.diff(e, x)).collect()).collect();
    let yb: Vec<Vec<ExprId>> = y.iter().map(|&e| s.b.iter().map(|&x| pool.diff(e, x)).collect()).collect();
    let yw: Vec<ExprId> = y.iter().map(|&e| pool.diff(e, s.omega)).collect();
    let u_e: Vec<ExprId> = s.u.iter().map(|&x| pool.symbol_expr(x)).collect();
    let v_e: Vec<ExprId> = s.v.iter().map(|&x| pool.symbol_expr(x)).collect();
    let seeds_v: Vec<(SymId, ExprId)> = s.z.iter().copied().zip(v_e.iter().copied()).collect();
    let seeds_u: Vec<(SymId, ExprId)> = s.z.iter().copied().zip(u_e.iter().copied()).collect();
    let yv = pool.tangent(&y, &seeds_v);
    let zz = pool.tangent(&yv, &seeds_u);
    let zb: Vec<Vec<ExprId>> = yv.iter().map(|&e| s.b.iter().map(|&x| pool.diff(e, x)).collect()).collect();
    let mut bb = Vec::new();
    for (i, row) in yb.iter().enumerate() {
        for (k, &e) in row.iter().enumerate() {
            if pool.is_zero(e) {
                continue;
            }
            for (l, &bl) in s.b.iter().enumerate() {
                let d = pool.diff(e, bl);
                if !pool.is_zero(d) {
                    bb.push((i, k, l, d));
                }
            }
        }
    }
    let zw: Vec<ExprId> = yv.iter().map(|&e| pool.diff(e, s.omega)).collect();
    let bw: Vec<Vec<ExprId>> = yb.iter().map(|row| row.iter().map(|&e| pool.diff(e, s.omega)).collect()).collect();
    let ww: Vec<ExprId> = yw.iter().map(|&e| pool.diff(e, s.omega)).collect();
    Some(OutputDerived { y, yz, yb, yw, zz, zb, bb, zw, bw, ww })
}

/// The output functions: Y (also in any number type), ∂Y/∂z, ∂Y/∂b,
/// ∂Y/∂Ω and the second derivatives, each row one output.
fn output_functions(pool: &ExprPool, o: &OutputDerived, np: usize) -> Vec<Func> {
    let none = TokenStream::new;
    let vec_ty = quote! { [f64] };
    let zp_ty = quote! { [[f64; NP]] };
    let with_v = || quote! { v: &[f64; NZ], };
    let f = |name, doc: &str, extra, ty, out: Outputs| func(name, doc, extra, ty, (0, out));
    let bb = Outputs {
        entries: o
            .bb
            .iter()
            .map(|&(i, k, l, e)| {
                let (i, k, l) =
                    (Literal::usize_unsuffixed(i), Literal::usize_unsuffixed(k), Literal::usize_unsuffixed(l));
                (quote! { out[#i][#k][#l] }, e)
            })
            .collect(),
        total: o.y.len() * np * np,
    };
    vec![
        f(
            "outputs",
            "The outputs Y(z; b, Ω), `out[k]` the k-th of the model's `OUTPUTS` (file order).",
            none(),
            vec_ty.clone(),
            vec_out(pool, &o.y),
        ),
        f("outputs_z", "∂Y/∂z, `out[k][j] = ∂Y_k/∂z_j`.", none(), quote! { [[f64; NZ]] }, mat_out(pool, &o.yz)),
        f("outputs_b", "∂Y/∂b, `out[k][l] = ∂Y_k/∂b_l`.", none(), zp_ty.clone(), mat_out(pool, &o.yb)),
        f("outputs_w", "∂Y/∂Ω.", none(), vec_ty.clone(), vec_out(pool, &o.yw)),
        f(
            "outputs_zz",
            "`Y_zz[u, v]`: `out[k] = Σ_ij ∂²Y_k/∂z_i∂z_j u_i v_j`.",
            quote! { u: &[f64; NZ], v: &[f64; NZ], },
            vec_ty.clone(),
            vec_out(pool, &o.zz),
        ),
        f(
            "outputs_zb",
            "`Y_zb[v]`: `out[k][l] = Σ_j ∂²Y_k/∂z_j∂b_l v_j`.",
            with_v(),
            zp_ty.clone(),
            mat_out(pool, &o.zb),
        ),
        f("outputs_bb", "Y_bb: `out[k][l][m] = ∂²Y_k/∂b_l∂b_m`.", none(), quote! { [[[f64; NP]; NP]] }, bb),
        f("outputs_zw", "`Y_zΩ[v]`: `out[k] = Σ_j ∂²Y_k/∂z_j∂Ω v_j`.", with_v(), vec_ty.clone(), vec_out(pool, &o.zw)),
        f("outputs_bw", "Y_bΩ: `out[k][l] = ∂²Y_k/∂b_l∂Ω`.", none(), zp_ty, mat_out(pool, &o.bw)),
        f("outputs_ww", "Y_ΩΩ: `out[k] = ∂²Y_k/∂Ω²`.", none(), vec_ty, vec_out(pool, &o.ww)),
    ]
}

/// The candidate derivations of the model's own pool: the reverse-mode form
/// with tangent sweeps always (refused past the size limits, before any of
/// it is emitted), the per-coordinate second derivatives while they stay
/// within their budget (small models).
fn main_forms(main: &mut Pipeline) -> Result<Vec<(usize, Derived)>, Diagnostic> {
    let pool = &mut main.model.pool;
    let d = derive(pool, main.eqs, main.syms, Mode::Tangent, u64::MAX);
    let Some(d) = d.filter(|_| !pool.exceeded()) else {
        return Err(main.model.too_large());
    };
    // The size of the code before any of it is emitted (emission holds
    // every token of a function in memory).
    if let Some((name, size)) = d.largest_function(pool) {
        if size > MAX_FUNCTION_SIZE {
            return Err(main.model.diag_at(
                "",
                format!("the generated `{name}` would hold about {size} operations, expected at most {MAX_FUNCTION_SIZE} (long products of parameters multiply the size of every second derivative in them: fewer factors, or fewer parameters)"),
            ));
        }
    }
    let (total, largest) = d.total_size(pool);
    if total > MAX_TOTAL_SIZE {
        return Err(main.model.diag_at(
            "",
            format!("the generated functions would hold about {total} operations in all ({largest}), expected at most {MAX_TOTAL_SIZE}: generating them takes about 1 kB of memory per operation (about {} MB here), expected a model with fewer coordinates", total / 1000),
        ));
    }
    let pool = &mut main.model.pool;
    let mut forms = vec![(0, d)];
    // Per-coordinate second derivatives differentiate every Jacobian
    // entry along every coordinate; try them only where the Jacobian's
    // size times nz² is within the budget, in a copy of the pool with a
    // hard work limit (adopted only if it fits).
    let roots: Vec<ExprId> = main.eqs.jacobian.iter().flatten().copied().collect();
    let nz = main.syms.z.len() as u64;
    let estimate = pool.reachable_from(&roots).len() as u64 * nz * nz;
    if estimate <= FORWARD_BUDGET {
        let mut trial = pool.clone();
        let limit = trial.work_limit();
        trial.set_work_limit(trial.work().saturating_add(FORWARD_BUDGET).min(limit));
        if let Some(d) = derive(&mut trial, main.eqs, main.syms, Mode::PerCoordinate, u64::MAX) {
            if !trial.exceeded() {
                trial.set_work_limit(limit);
                *pool = trial;
                forms.push((0, d));
            }
        }
    }
    Ok(forms)
}

/// The alternative pool's forward-mode forms, unless its pool passed its
/// limit (its constructors returned zeros then: none of its forms can be
/// trusted).
fn alt_forms(a: &mut Pipeline, forms: &mut Vec<(usize, Derived)>) {
    for mode in [Mode::Tangent, Mode::PerCoordinate] {
        if let Some(d) = derive(&mut a.model.pool, a.eqs, a.syms, mode, u64::MAX) {
            forms.push((1, d));
        }
    }
    if a.model.pool.exceeded() {
        forms.retain(|f| f.0 == 0);
    }
}

/// The candidate derivations, each tagged with its pool, and the pools.
struct Forms<'a> {
    pools: Vec<(&'a ExprPool, &'a HashMap<SymId, Input>)>,
    forms: Vec<(usize, Derived)>,
}

impl Forms<'_> {
    /// The outputs `get` of the form whose code is cheapest.
    fn pick(&self, get: &dyn Fn(&ExprPool, &Derived) -> Outputs) -> (usize, Outputs) {
        let candidates = self.forms.iter().map(|(p, d)| (*p, get(self.pools[*p].0, d))).collect();
        cheapest(&self.pools, candidates).1
    }

    /// The form of the Jacobian, the combined residual and Jacobian and the
    /// Jacobian's magnitudes: the cheapest for the first two together, so
    /// that Newton's pivots are judged against the magnitudes of the very
    /// sums it factors.
    fn jacobian_form(&self) -> usize {
        if self.forms.len() == 1 {
            return 0;
        }
        let costs: Vec<u32> = self
            .forms
            .iter()
            .map(|(p, d)| {
                let (pool, inputs) = self.pools[*p];
                let j = code::emit(pool, inputs, &mat_out(pool, &d.jac).entries).ops.total();
                j + code::emit(pool, inputs, &residual_and_jacobian(pool, d).entries).ops.total()
            })
            .collect();
        (0..self.forms.len()).min_by_key(|&i| (costs[i], i)).unwrap_or(0)
    }
}

/// The outputs `f[i]` and `j[i][k]` of `residual_jacobian`.
fn residual_and_jacobian(p: &ExprPool, d: &Derived) -> Outputs {
    let mut o = vec_named(p, &d.f, &format_ident!("f"));
    let j = mat_named(p, &d.jac, &format_ident!("j"));
    o.entries.extend(j.entries);
    o.total += j.total;
    o
}

/// V_eff, the residual, the Jacobian, its magnitudes and the residual with
/// the Jacobian (`magnitudes`: the Jacobian magnitudes of each pool).
fn residual_functions(forms: &Forms, v_eff: ExprId, magnitudes: [&Vec<Vec<ExprId>>; 2]) -> Vec<Func> {
    let none = TokenStream::new;
    let mat_ty = quote! { [[f64; NZ]; NZ] };
    let mut funcs = vec![func(
        "v_eff",
        "Amended potential V_eff = V − T₀ (J).",
        none(),
        quote! { f64 },
        (0, Outputs { entries: vec![(quote! { out }, v_eff)], total: 1 }),
    )];
    funcs.push(func(
        "residual",
        "Residual F = [Π; Φᶜ] at z = [q; λ].",
        none(),
        quote! { [f64; NZ] },
        forms.pick(&|p, d| vec_out(p, &d.f)),
    ));
    let chosen = forms.jacobian_form();
    let (jp, jd) = (forms.forms[chosen].0, &forms.forms[chosen].1);
    let jpool = forms.pools[jp].0;
    funcs.push(func(
        "jacobian",
        "KKT Jacobian ∂F/∂z, `out[i][j] = ∂F_i/∂z_j`.",
        none(),
        mat_ty.clone(),
        (jp, mat_out(jpool, &jd.jac)),
    ));
    funcs.push(func(
        "jacobian_magnitude",
        "Magnitude of the terms summed in each Jacobian entry (every sum over absolute values): an entry small against its magnitude is zero to working precision.",
        none(),
        mat_ty,
        (jp, mat_out(jpool, magnitudes[jp])),
    ));
    funcs.push(func(
        "residual_jacobian",
        "Residual and KKT Jacobian together, sharing their common terms (what a Newton step needs).",
        none(),
        quote! {},
        (jp, residual_and_jacobian(jpool, jd)),
    ));
    funcs
}

/// The derivatives in b and Ω, and the second derivatives.
fn parameter_functions(forms: &Forms, np: usize) -> Vec<Func> {
    let vec_ty = quote! { [f64; NZ] };
    let zp_ty = quote! { [[f64; NP]; NZ] };
    let none = TokenStream::new;
    let with_v = || quote! { v: &[f64; NZ], };
    let pick = |get: &dyn Fn(&ExprPool, &Derived) -> Outputs| forms.pick(get);
    vec![
        func("d_params", "∂F/∂b, `out[i][k] = ∂F_i/∂b_k`.", none(), zp_ty.clone(), pick(&|p, d| mat_out(p, &d.fb))),
        func("d_omega", "∂F/∂Ω.", none(), vec_ty.clone(), pick(&|p, d| vec_out(p, &d.fw))),
        func(
            "d2_zz",
            "`F_zz[u, v]`: `out[i] = Σ_jk ∂²F_i/∂z_j∂z_k u_j v_k`.",
            quote! { u: &[f64; NZ], v: &[f64; NZ], },
            vec_ty.clone(),
            pick(&|p, d| vec_out(p, &d.zz)),
        ),
        func(
            "d2_zp",
            "`F_zb[v]`: `out[i][k] = Σ_j ∂²F_i/∂z_j∂b_k v_j`.",
            with_v(),
            zp_ty.clone(),
            pick(&|p, d| mat_out(p, &d.zp)),
        ),
        func(
            "d2_pp",
            "F_bb: `out[i][k][l] = ∂²F_i/∂b_k∂b_l`.",
            none(),
            quote! { [[[f64; NP]; NP]; NZ] },
            pick(&|_, d| {
                let entries = d
                    .pp
                    .iter()
                    .map(|&(i, k, l, e)| {
                        let (i, k, l) =
                            (Literal::usize_unsuffixed(i), Literal::usize_unsuffixed(k), Literal::usize_unsuffixed(l));
                        (quote! { out[#i][#k][#l] }, e)
                    })
                    .collect();
                Outputs { entries, total: d.f.len() * np * np }
            }),
        ),
        func(
            "d2_zw",
            "`F_zΩ[v]`: `out[i] = Σ_j ∂²F_i/∂z_j∂Ω v_j`.",
            with_v(),
            vec_ty.clone(),
            pick(&|p, d| vec_out(p, &d.zw)),
        ),
        func("d2_pw", "F_bΩ: `out[i][k] = ∂²F_i/∂b_k∂Ω`.", none(), zp_ty, pick(&|p, d| mat_out(p, &d.pw))),
        func("d2_ww", "F_ΩΩ: `out[i] = ∂²F_i/∂Ω²`.", none(), vec_ty, pick(&|p, d| vec_out(p, &d.ww))),
    ]
}

/// The index file: one `pub mod` per model including its generated file, the
/// list of names, and a dispatch macro for code that picks a model by name.
pub fn index(modules: &[GeneratedModule], opts: &EmitOptions) -> String {
    let mods = modules.iter().map(|m| {
        let name = format_ident!("{}", m.name);
        let path = format!("/{}{}.rs", opts.file_prefix, m.name);
        let doc = format!("Generated from `{}`. {}", m.file, m.description);
        // A binary crate uses a few of a model's items: the rest is not
        // dead code to warn about (prost's output carries the same allow).
        quote! {
            #[doc = #doc]
            #[allow(dead_code)]
            pub mod #name {
                include!(concat!(env!("OUT_DIR"), #path));
            }
        }
    });
    let names = modules.iter().map(|m| &m.name);
    let tokens = quote! {
        /// Names of the compiled-in models, sorted.
        #[allow(dead_code)]
        pub const NAMES: &[&str] = &[#(#names),*];
        #(#mods)*
    };
    let file_ast: syn::File = syn::parse2(tokens).expect("index tokens parse");
    let mut out = format!("// @generated by spintol-codegen. Do not edit.\n{}", prettyplease::unparse(&file_ast));
    if let Some(mac) = &opts.dispatch_macro {
        let arms: Vec<String> = modules
            .iter()
            .map(|m| {
                format!(
                    "\"{0}\" => {{ let $m = $crate::{2}::{0}::{1}; Some($body) }}",
                    m.name, m.struct_name, opts.module_path
                )
            })
            .collect();
        out.push_str(&format!(
            "\n/// Runs `$body` with `$m` bound to the model named `$name`; `None` if there is no such model.\n{}#[macro_export]\nmacro_rules! {mac} {{\n    ($name:expr, $m:ident => $body:expr) => {{\n        match $name {{\n            {}\n            _ => None,\n        }}\n    }};\n}}\n",
            if opts.hidden { "#[doc(hidden)]\n" } else { "" },
            arms.join(",\n            ")
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mechanics::{equations, Mode};

    const GOVERNOR: &str = include_str!("../../../models/governor.yaml");

    /// The builder rejects what would make the generated code not compile,
    /// with a message, instead of generating it.
    #[test]
    fn options_builder_rejects_bad_values() {
        assert!(EmitOptions::new().runtime_path("crate").is_ok());
        assert!(EmitOptions::new().runtime_path("::my_crate::spintol").is_ok());
        let e = EmitOptions::new().runtime_path("not a path").unwrap_err();
        assert!(e.to_string().contains("is not a Rust path"), "{e}");
        assert!(EmitOptions::new().index_file("../x.rs").is_err());
        assert!(EmitOptions::new().index_file("x.txt").is_err());
        assert!(EmitOptions::new().file_prefix("a/b").is_err());
        assert!(EmitOptions::new().module_path("a::b").is_ok());
        assert!(EmitOptions::new().module_path("a::").is_err());
        assert!(EmitOptions::new().dispatch_macro(Some("with model")).is_err());
        assert!(EmitOptions::new().dispatch_macro(Some("println")).is_err());
        assert!(EmitOptions::new().runtime_path("::crate").is_err());
        assert!(EmitOptions::new().runtime_path("a::self").is_err());
        assert!(EmitOptions::new().runtime_path("std::vec::Vec<u8>").is_err());
        let o = EmitOptions::new().dispatch_macro(None).unwrap().alternative_forms(false);
        assert!(o.dispatch_macro.is_none() && !o.alternative_forms);
    }

    /// A model whose equations fit the pool's limits but whose derivatives
    /// do not is a "too large" diagnostic at every stage, never a panic or a
    /// half-built function.
    #[test]
    fn running_out_of_room_while_deriving_is_a_diagnostic() {
        for extra in [0, 10, 100, 1_000, 3_000] {
            let mut model = crate::schema::validate("models/governor.yaml", GOVERNOR, "governor").expect("valid");
            let eqs = equations(&mut model, Mode::Reverse).expect("equations fit");
            model.pool.set_work_limit(model.pool.work() + extra);
            match module(&mut model, &eqs, None, &EmitOptions::default()) {
                Err(d) => assert!(d.message.contains("more than"), "{extra}: {}", d.message),
                Ok(_) => panic!("{extra} more steps of work cannot derive the governor"),
            }
        }
        // With the default limit the same model generates.
        let mut model = crate::schema::validate("models/governor.yaml", GOVERNOR, "governor").expect("valid");
        let eqs = equations(&mut model, Mode::Reverse).expect("equations fit");
        assert!(module(&mut model, &eqs, None, &EmitOptions::default()).is_ok());
    }

    /// An alternative form whose pool runs out of room is dropped, not used
    /// with the zeros its constructors returned.
    #[test]
    fn an_alternative_that_runs_out_of_room_is_dropped() {
        let reference = {
            let mut model = crate::schema::validate("models/governor.yaml", GOVERNOR, "governor").expect("valid");
            let eqs = equations(&mut model, Mode::Reverse).expect("equations fit");
            module(&mut model, &eqs, None, &EmitOptions::default()).expect("generates").source
        };
        let with_alternative = |extra: u64| {
            let mut model = crate::schema::validate("models/governor.yaml", GOVERNOR, "governor").expect("valid");
            let mut alt = model.clone();
            let eqs = equations(&mut model, Mode::Reverse).expect("equations fit");
            alt.pool.set_flattening(usize::MAX, usize::MAX);
            let alt_eqs = equations(&mut alt, Mode::Forward).expect("equations fit");
            alt.pool.set_work_limit(alt.pool.work() + extra);
            module(&mut model, &eqs, Some((alt, alt_eqs)), &EmitOptions::default()).expect("generates").source
        };
        for extra in [0, 100, 1_000] {
            assert_eq!(with_alternative(extra), reference, "{extra}: an exhausted alternative changed the output");
        }
        // With room, the alternative wins some functions (so the test above
        // tests something).
        assert_ne!(with_alternative(FORWARD_BUDGET), reference);
    }
}
