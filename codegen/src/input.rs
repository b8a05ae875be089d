//! What a model file must be before YAML sees it: a module name for its
//! stem, a bounded size, UTF-8 text without control characters. Each
//! problem is a diagnostic at the line and column where it is.

use crate::diag::Diagnostic;

/// Largest model file accepted, in bytes.
pub const MAX_FILE_BYTES: usize = 4 << 20;

/// Rust keywords (strict, reserved and 2018+), which cannot name a module,
/// and the crates a generated module must not shadow.
const NOT_A_MODULE: &[&str] = &[
    "as", "break", "const", "continue", "crate", "else", "enum", "extern", "false", "fn", "for", "if", "impl", "in",
    "let", "loop", "match", "mod", "move", "mut", "pub", "ref", "return", "self", "static", "struct", "super", "trait",
    "true", "type", "unsafe", "use", "where", "while", "async", "await", "dyn", "abstract", "become", "box", "do",
    "final", "macro", "override", "priv", "typeof", "unsized", "virtual", "yield", "try", "gen", "union", "std",
    "core", "alloc", "spintol",
];

/// Names the generated module declares next to the model's struct.
const GENERATED_ITEMS: &[&str] = &[
    "NQ",
    "NM",
    "NZ",
    "NP",
    "Study",
    "Equilibrium",
    "Sensitivities",
    "Tolerances",
    "Propagation",
    "Branch",
    "Sweep",
    "SecondOrder",
    "CriticalSearch",
    "ZeroSearch",
];

/// CamelCase of a module name: `double_pendulum` → `DoublePendulum`.
pub fn camel(name: &str) -> String {
    name.split('_')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let mut c = p.chars();
            c.next().map(|f| f.to_ascii_uppercase().to_string() + c.as_str()).unwrap_or_default()
        })
        .collect()
}

/// The module name of a model file, or a diagnostic at 1:1 saying why its
/// stem cannot be one.
pub fn module_name(file: &str) -> Result<String, Diagnostic> {
    let stem = std::path::Path::new(file).file_stem().and_then(|s| s.to_str()).unwrap_or_default();
    let form =
        "expected lower-case letters, digits and `_`, starting with a letter (for instance `double_pendulum.yaml`)";
    let well_formed = stem.chars().next().is_some_and(|c| c.is_ascii_lowercase())
        && stem.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
    if !well_formed {
        return Err(Diagnostic::new(file, 1, 1, format!("model file name `{stem}` is not a module name, {form}")));
    }
    if NOT_A_MODULE.contains(&stem) {
        return Err(Diagnostic::new(
            file,
            1,
            1,
            format!("model file name `{stem}` is a Rust keyword or crate name and cannot name a module, expected another name"),
        ));
    }
    let s = camel(stem);
    if GENERATED_ITEMS.contains(&s.as_str()) {
        return Err(Diagnostic::new(
            file,
            1,
            1,
            format!("model file name `{stem}` gives the struct name `{s}`, which the generated module uses for a size constant or a type alias, expected another name"),
        ));
    }
    Ok(stem.to_string())
}

/// The text of a model file from its bytes: at most [`MAX_FILE_BYTES`],
/// valid UTF-8, without a byte-order mark, line breaks as `\n`. (Its
/// content is checked by [`check_text`] when the model is generated.)
pub fn text(file: &str, bytes: &[u8]) -> Result<String, Diagnostic> {
    if bytes.len() > MAX_FILE_BYTES {
        return Err(Diagnostic::new(
            file,
            1,
            1,
            format!("model file is {} bytes, expected at most {MAX_FILE_BYTES} (4 MiB)", bytes.len()),
        ));
    }
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    let text = match std::str::from_utf8(bytes) {
        Ok(t) => t,
        Err(e) => {
            let good = std::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or_default();
            let (line, column) = line_column(good, good.len());
            let mut d = Diagnostic::new(
                file,
                line,
                column,
                format!("invalid UTF-8 (byte 0x{:02x}), expected a UTF-8 text file", bytes[e.valid_up_to()]),
            );
            d.attach_source(&String::from_utf8_lossy(bytes));
            return Err(d);
        }
    };
    Ok(normalize_line_breaks(text).into_owned())
}

/// Line breaks as `\n` only: YAML counts a lone `\r` as a line break, and
/// diagnostics must count lines the way the parser does.
pub fn normalize_line_breaks(text: &str) -> std::borrow::Cow<'_, str> {
    if text.contains('\r') {
        std::borrow::Cow::Owned(text.replace("\r\n", "\n").replace('\r', "\n"))
    } else {
        std::borrow::Cow::Borrowed(text)
    }
}

/// Deepest nesting of flow collections (`[`, `{`) accepted: YAML's parser
/// takes time quadratic in the depth, and no model needs more than a few.
pub const MAX_FLOW_DEPTH: usize = 64;

/// Rejects flow collections nested deeper than [`MAX_FLOW_DEPTH`] (outside
/// quotes and comments), at the bracket that goes too deep.
fn check_flow_depth(file: &str, text: &str) -> Result<(), Diagnostic> {
    let mut depth = 0usize;
    let mut quote: Option<char> = None;
    let mut prev = '\n';
    // The last non-blank character: a quote opens a scalar only where one
    // can start (the apostrophe of `it's` in a plain scalar is none).
    let mut last = '\n';
    let mut chars = text.char_indices().peekable();
    while let Some((at, c)) = chars.next() {
        match quote {
            Some('"') if c == '\\' => {
                chars.next();
            }
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None => match c {
                '"' | '\'' if matches!(last, '\n' | ':' | '[' | '{' | ',' | '-' | '?') => quote = Some(c),
                '#' if prev.is_whitespace() => {
                    while chars.peek().is_some_and(|&(_, d)| d != '\n') {
                        chars.next();
                    }
                }
                '[' | '{' => {
                    depth += 1;
                    if depth > MAX_FLOW_DEPTH {
                        let (line, column) = line_column(text, at);
                        let message = format!(
                            "flow collections nest deeper than {MAX_FLOW_DEPTH} levels, expected a flatter file"
                        );
                        let mut d = Diagnostic::new(file, line, column, message);
                        d.attach_source(text);
                        return Err(d);
                    }
                }
                ']' | '}' => depth = depth.saturating_sub(1),
                _ => {}
            },
        }
        if c == '\n' {
            last = '\n';
        } else if !c.is_whitespace() {
            last = c;
        }
        prev = c;
    }
    Ok(())
}

/// Rejects control characters, with the position of the first, and flow
/// collections nested too deep.
pub fn check_text(file: &str, text: &str) -> Result<(), Diagnostic> {
    if let Some((at, c)) = text.char_indices().find(|&(_, c)| c.is_control() && !matches!(c, '\t' | '\n' | '\r')) {
        let (line, column) = line_column(text, at);
        let mut d = Diagnostic::new(
            file,
            line,
            column,
            format!("control character U+{:04X} in the model file, expected printable text", c as u32),
        );
        d.attach_source(text);
        return Err(d);
    }
    check_flow_depth(file, text)
}

/// 1-based line and column (in characters) of byte offset `at`.
fn line_column(text: &str, at: usize) -> (usize, usize) {
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[start..].chars().count() + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn module_names() {
        assert_eq!(module_name("models/double_pendulum.yaml").unwrap(), "double_pendulum");
        for bad in ["_", "__", "_1", "1x", "self", "type", "fn", "async", "std", "Gov", "a-b", "n_z"] {
            let d = module_name(&format!("models/{bad}.yaml")).unwrap_err();
            assert_eq!((d.line, d.column), (1, 1), "{bad}");
        }
    }

    #[test]
    fn encoding_problems_have_positions() {
        let d = text("m.yaml", b"a: 1\nb: \xff\n").unwrap_err();
        assert_eq!((d.line, d.column), (2, 4), "{}", d.message);
        let d = check_text("m.yaml", "a: 1\nbb: x\0y\n").unwrap_err();
        assert_eq!((d.line, d.column), (2, 6));
        assert!(d.message.contains("U+0000"));
        assert_eq!(text("m.yaml", b"\xEF\xBB\xBFa: 1\r\nb: 2\r").unwrap(), "a: 1\nb: 2\n");
        assert!(text("m.yaml", &vec![b' '; MAX_FILE_BYTES + 1]).is_err());
        let deep = format!("a: 1\nb: {}{}\n", "[".repeat(200_000), "]".repeat(200_000));
        let d = check_text("m.yaml", &deep).unwrap_err();
        assert_eq!((d.line, d.column), (2, 4 + MAX_FLOW_DEPTH));
        // Brackets in quotes and comments do not count, and an apostrophe
        // is not a quote.
        let quoted = format!("a: \"{}\" # {}\n", "[".repeat(100), "{".repeat(100));
        assert!(check_text("m.yaml", &quoted).is_ok());
        let apostrophe = format!("a: the bead's angle\nb: {}{}\nc: it's\n", "[".repeat(100), "]".repeat(100));
        assert!(check_text("m.yaml", &apostrophe).is_err());
    }
}
