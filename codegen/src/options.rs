//! The options of a generation: how generated code names the runtime, the
//! file names in the output directory, the module path of the models and
//! the dispatch macro, each checked by its builder.

use crate::diag::Diagnostic;
use proc_macro2::TokenStream;

/// What to generate and where: how generated code names the runtime crate,
/// the file names in the output directory, the module path of the models
/// and the dispatch macro. Build it with [`EmitOptions::new`] and the
/// validating builder methods; [`EmitOptions::compile_models`](crate::EmitOptions::compile_models) runs it from
/// a build script.
#[derive(Debug, Clone)]
pub struct EmitOptions {
    /// How generated code names the runtime crate: `::spintol` (default)
    /// from another crate's build script, `crate` inside spintol itself.
    pub(crate) runtime_path: String,
    /// Name of the index file written into the output directory.
    pub(crate) index_file: String,
    /// Prefix of each model's file name (keeps two model sets apart).
    pub(crate) file_prefix: String,
    /// Path, from the crate root, of the module that includes the index
    /// (the dispatch macro names models through it).
    pub(crate) module_path: String,
    /// Name of the `#[macro_export]` dispatch macro, if one is wanted.
    pub(crate) dispatch_macro: Option<String>,
    /// Also derive small models a second way (Π = ∂L/∂q, with
    /// L = V_eff + λ·Φᶜ, as one forward derivative per coordinate with sums
    /// and products fully flattened, instead of one reverse-mode sweep) and
    /// keep, per function, the form with fewer operations (default true).
    /// False gives the reverse-mode forms only.
    pub(crate) alternative_forms: bool,
    /// Mark the dispatch macro `#[doc(hidden)]` (for a model set that is
    /// not part of a crate's documented API; default false).
    pub(crate) hidden: bool,
    /// Size ([`code::size`](crate::emit::code::size), about the operations
    /// before sharing) past which a generated function is written as a
    /// tape the runtime interprets instead of straight-line code (default
    /// [`DEFAULT_TAPE_ABOVE`]); `None` writes every function as code.
    pub(crate) tape_above: Option<usize>,
    /// Generate the kinetic terms of small vibrations (mass and gyroscopic
    /// matrices, the kinetic energy) for models of at most 40 free
    /// coordinates (default true); false builds what the equilibrium needs
    /// only, and the models' modal analysis is `NoModes { NotGenerated }`.
    pub(crate) kinetic: bool,
    /// Render the module as formatted source text (default true); false
    /// for [`check_model`](crate::check_model), which discards the code.
    pub(crate) render: bool,
}

/// The default of [`EmitOptions::tape_above`].
pub const DEFAULT_TAPE_ABOVE: usize = 50_000;

impl Default for EmitOptions {
    fn default() -> Self {
        EmitOptions {
            runtime_path: "::spintol".to_string(),
            index_file: "models.rs".to_string(),
            file_prefix: String::new(),
            module_path: "models".to_string(),
            dispatch_macro: Some("with_model".to_string()),
            alternative_forms: true,
            hidden: false,
            tape_above: Some(DEFAULT_TAPE_ABOVE),
            kinetic: true,
            render: true,
        }
    }
}

/// A rejected option, as a diagnostic of the pseudo-file `EmitOptions`.
fn option_error(message: String) -> Diagnostic {
    Diagnostic::new("EmitOptions", 1, 1, message)
}

impl EmitOptions {
    /// The defaults: generated code names the runtime `::spintol`, the
    /// index is `models.rs` declaring the models under `crate::models`, the
    /// dispatch macro is `with_model!`.
    pub fn new() -> Self {
        EmitOptions::default()
    }

    /// How generated code names the runtime crate: `::spintol` (default)
    /// from another crate, `crate` inside spintol itself, or the path of a
    /// re-export. An error if `path` is not a Rust path.
    pub fn runtime_path(mut self, path: &str) -> Result<Self, Diagnostic> {
        self.runtime_path = path.to_string();
        self.runtime_tokens()?;
        Ok(self)
    }

    /// Name of the index file written into the output directory (default
    /// `models.rs`). An error unless it is a plain `NAME.rs` file name.
    pub fn index_file(mut self, name: &str) -> Result<Self, Diagnostic> {
        let plain = name.ends_with(".rs")
            && name.len() > 3
            && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.');
        if !plain {
            return Err(option_error(format!("index file `{name}` is not a plain file name, expected NAME.rs")));
        }
        self.index_file = name.to_string();
        Ok(self)
    }

    /// Prefix of each model's generated file name, to keep two model sets
    /// in one output directory apart (default none). Letters, digits, `_`.
    pub fn file_prefix(mut self, prefix: &str) -> Result<Self, Diagnostic> {
        if !prefix.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(option_error(format!(
                "file prefix `{prefix}` has characters other than letters, digits and `_`"
            )));
        }
        self.file_prefix = prefix.to_string();
        Ok(self)
    }

    /// Path from the crate root of the module that includes the index
    /// (default `models`), which the dispatch macro names models through.
    pub fn module_path(mut self, path: &str) -> Result<Self, Diagnostic> {
        let ok = !path.is_empty() && path.split("::").all(|seg| syn::parse_str::<syn::Ident>(seg).is_ok());
        if !ok {
            return Err(option_error(format!(
                "module path `{path}` is not a path of module names, expected for instance `models`"
            )));
        }
        self.module_path = path.to_string();
        Ok(self)
    }

    /// Name of the `#[macro_export]` dispatch macro (default `with_model`),
    /// or None for no macro (two model sets in one crate need distinct
    /// names or one without).
    pub fn dispatch_macro(mut self, name: Option<&str>) -> Result<Self, Diagnostic> {
        if let Some(n) = name {
            // The standard library's macros would be shadowed crate-wide.
            const STD_MACROS: &[&str] = &[
                "assert",
                "assert_eq",
                "assert_ne",
                "cfg",
                "column",
                "compile_error",
                "concat",
                "dbg",
                "debug_assert",
                "debug_assert_eq",
                "debug_assert_ne",
                "env",
                "eprint",
                "eprintln",
                "file",
                "format",
                "format_args",
                "include",
                "include_bytes",
                "include_str",
                "line",
                "matches",
                "module_path",
                "option_env",
                "panic",
                "print",
                "println",
                "stringify",
                "todo",
                "unimplemented",
                "unreachable",
                "vec",
                "write",
                "writeln",
            ];
            if STD_MACROS.contains(&n) {
                return Err(option_error(format!(
                    "dispatch macro name `{n}` is a standard-library macro, expected another name"
                )));
            }
            if syn::parse_str::<syn::Ident>(n).is_err() {
                return Err(option_error(format!("dispatch macro name `{n}` is not an identifier")));
            }
        }
        self.dispatch_macro = name.map(str::to_string);
        Ok(self)
    }

    /// Hide the dispatch macro from the crate's documentation (a model set
    /// for tests, say).
    pub fn hidden(mut self, on: bool) -> Self {
        self.hidden = on;
        self
    }

    /// Whether small models are also derived in forward mode and each
    /// function emitted in its cheaper form (default true).
    pub fn alternative_forms(mut self, on: bool) -> Self {
        self.alternative_forms = on;
        self
    }

    /// Write each generated function larger than `size` (about its
    /// operations before sharing) as a tape the runtime interprets, in
    /// place of straight-line code; `None` writes every function as code.
    /// The default, [`DEFAULT_TAPE_ABOVE`], keeps every function of the
    /// built-in and test models as code and tapes the Jacobians of chains of
    /// 50 segments and more: a tape compiles in a fraction of a second
    /// where rustc takes minutes on code of 10⁵ operations, and runs some
    /// times slower (docs/benchmarks.md, "Generator scaling").
    pub fn tape_above(mut self, size: Option<usize>) -> Self {
        self.tape_above = size;
        self
    }

    /// Whether to generate the kinetic terms of small vibrations (default
    /// true): `spintol modes`, `campbell` and the complete stability verdict
    /// need them; a crate that never asks for modes can save their build
    /// time (cubic in a chain's length) with false.
    pub fn kinetic_terms(mut self, on: bool) -> Self {
        self.kinetic = on;
        self
    }

    /// The runtime path of the options as tokens, or a diagnostic if it is not
    /// a Rust path.
    pub(crate) fn runtime_tokens(&self) -> Result<TokenStream, Diagnostic> {
        let bad = || {
            option_error(format!(
                "runtime_path `{}` is not a Rust path, expected `crate` or `::spintol`",
                self.runtime_path
            ))
        };
        let tokens: TokenStream = self.runtime_path.parse().map_err(|_| bad())?;
        let path = syn::parse2::<syn::Path>(tokens.clone()).map_err(|_| bad())?;
        // `::crate`, `::self`, `a::crate`: paths rustc rejects.
        let keyword = |i: usize, s: &syn::PathSegment| {
            let n = s.ident.to_string();
            (i > 0 || path.leading_colon.is_some()) && matches!(n.as_str(), "crate" | "self" | "super" | "Self")
        };
        if path.segments.iter().enumerate().any(|(i, s)| keyword(i, s) || !s.arguments.is_none()) {
            return Err(bad());
        }
        Ok(tokens)
    }
}
