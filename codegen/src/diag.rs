//! Diagnostics: every error in a model file carries its path, line and
//! column, a message that says what was expected, and optionally a hint.
//! Rendered like rustc and lalrpop do, with the source line and a caret.

use std::fmt;

/// One error in a model file (or in the generator's options): where it is,
/// what is wrong and what was expected. `Display` renders it as
/// `file:line:column: error: message`, then the source line with a `^` under
/// the column, then `= hint: ...` if there is a hint; `Debug` renders the
/// same (so that `fn main() -> Result<(), Box<dyn Error>>` shows it).
#[derive(Clone, PartialEq, Eq)]
pub struct Diagnostic {
    /// The model file as the user named it (for instance `models/governor.yaml`).
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column, in characters.
    pub column: usize,
    /// What is wrong, lower case, saying what was expected.
    pub message: String,
    /// A suggestion for fixing it, shown on a line of its own.
    pub hint: Option<String>,
    /// The offending source line, for the caret rendering.
    pub source_line: Option<String>,
}

impl Diagnostic {
    /// A diagnostic at `line` and `column` (both 1-based; 0 is taken as 1)
    /// of `file`, without hint or source line.
    pub fn new(file: &str, line: usize, column: usize, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            file: file.to_string(),
            line: line.max(1),
            column: column.max(1),
            message: message.into(),
            hint: None,
            source_line: None,
        }
    }

    /// The same diagnostic with a hint.
    pub fn with_hint(mut self, hint: impl Into<String>) -> Diagnostic {
        self.hint = Some(hint.into());
        self
    }

    /// The one-line form `file:line:column: message`.
    pub fn headline(&self) -> String {
        format!("{}:{}:{}: {}", self.file, self.line, self.column, self.message)
    }

    pub(crate) fn attach_source(&mut self, source: &str) {
        self.source_line = source.lines().nth(self.line - 1).map(str::to_string);
    }
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{}:{}:{}: error: {}", self.file, self.line, self.column, self.message)?;
        if let Some(src) = &self.source_line {
            let gutter = self.line.to_string().len();
            let (excerpt, col) = excerpt(src, self.column);
            writeln!(f, "{:gutter$} |", "")?;
            writeln!(f, "{} | {}", self.line, excerpt)?;
            writeln!(f, "{:gutter$} | {:>col$}", "", "^", col = col)?;
        }
        if let Some(h) = &self.hint {
            writeln!(f, "  = hint: {h}")?;
        }
        Ok(())
    }
}

/// Most diagnostics reported for one file; the rest are counted.
pub const MAX_DIAGNOSTICS: usize = 50;

/// Sorts one file's diagnostics, keeps the first [`MAX_DIAGNOSTICS`] (the
/// last of them saying how many more there were) and attaches their source
/// lines, each found once through a line index.
pub(crate) fn finish(mut diags: Vec<Diagnostic>, source: &str) -> Vec<Diagnostic> {
    diags.sort_by_key(|d| (d.line, d.column));
    diags.dedup();
    let more = diags.len().saturating_sub(MAX_DIAGNOSTICS);
    diags.truncate(MAX_DIAGNOSTICS);
    let lines: Vec<&str> = source.lines().collect();
    for d in diags.iter_mut() {
        d.source_line = lines.get(d.line - 1).map(|l| l.to_string());
    }
    if more > 0 {
        if let Some(last) = diags.last_mut() {
            last.hint = Some(format!("{more} more errors in this file are not shown"));
        }
    }
    diags
}

/// Longest source excerpt shown under a diagnostic, in characters.
const EXCERPT: usize = 100;

/// The part of a long source line around `column` (1-based, in
/// characters), with `…` where it is cut, and the caret's column in it.
fn excerpt(line: &str, column: usize) -> (String, usize) {
    let chars: Vec<char> = line.chars().filter(|c| !c.is_control() || *c == '\t').collect();
    if chars.len() <= EXCERPT {
        return (chars.into_iter().collect(), column);
    }
    let col0 = column.saturating_sub(1).min(chars.len());
    let start = col0.saturating_sub(EXCERPT / 2);
    let end = (start + EXCERPT).min(chars.len());
    let mut out = String::new();
    let mut caret = col0 - start + 1;
    if start > 0 {
        out.push('…');
        caret += 1;
    }
    out.extend(&chars[start..end]);
    if end < chars.len() {
        out.push('…');
    }
    (out, caret)
}

/// All diagnostics of one run, sorted by file, line and column. `Display`
/// renders each [`Diagnostic`] in turn, then `N errors in model files`;
/// `Debug` renders the same on a new line, so that a build script's
/// `fn main() -> Result<(), Box<dyn Error>>` prints the located messages
/// rather than a struct dump.
#[derive(Clone, Default)]
pub struct Diagnostics(pub Vec<Diagnostic>);

impl fmt::Debug for Diagnostics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f)?;
        fmt::Display::fmt(self, f)
    }
}

impl fmt::Debug for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f)?;
        fmt::Display::fmt(self, f)
    }
}

impl std::error::Error for Diagnostic {}

impl Diagnostics {
    /// Sorted by file, line and column, with exact duplicates removed.
    pub fn sorted(mut self) -> Diagnostics {
        self.0.sort_by(|a, b| (&a.file, a.line, a.column).cmp(&(&b.file, b.line, b.column)));
        self.0.dedup();
        self
    }
}

impl fmt::Display for Diagnostics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for d in &self.0 {
            write!(f, "{d}")?;
        }
        let n = self.0.len();
        write!(f, "{} error{} in model files", n, if n == 1 { "" } else { "s" })
    }
}

impl std::error::Error for Diagnostics {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn debug_renders_the_located_messages() {
        let mut d = Diagnostic::new("models/x.yaml", 3, 7, "unknown body `armm`, expected one of arm");
        d.source_line = Some("    child: armm".into());
        let all = Diagnostics(vec![d.clone()]);
        let debug = format!("{all:?}");
        assert!(debug.starts_with("\nmodels/x.yaml:3:7: error: unknown body `armm`"), "{debug}");
        assert!(debug.contains('^') && debug.ends_with("1 error in model files"), "{debug}");
        assert!(!debug.contains("Diagnostic {"), "{debug}");
        assert!(format!("{d:?}").contains("models/x.yaml:3:7: error:"));
        // What a build script returning Box<dyn Error> prints.
        let boxed: Box<dyn std::error::Error> = Box::new(all);
        assert!(format!("Error: {boxed:?}").contains("models/x.yaml:3:7"));
    }

    #[test]
    fn long_source_lines_are_cut_around_the_caret() {
        let line = format!("gravity: [0, \"{}zz\", 0]", "+0".repeat(10_000));
        let mut d = Diagnostic::new("m.yaml", 1, 20_016, "unknown name `zz`");
        d.source_line = Some(line);
        let text = d.to_string();
        let shown = text.lines().nth(2).expect("source line");
        assert!(shown.chars().count() < 120, "{shown}");
        assert!(shown.contains("zz"), "{shown}");
        let caret = text.lines().nth(3).expect("caret line");
        let at = caret.chars().position(|c| c == '^').expect("caret");
        assert_eq!(shown.chars().nth(at), Some('z'), "{text}");
    }
}
