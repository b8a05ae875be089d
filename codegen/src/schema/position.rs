//! Where each node of a YAML model file sits: a map from a dotted path
//! (`joints[2].axis[1]`, `bodies.ball.mass`) to its line and column.
//!
//! serde_yaml reports positions for its own (syntax and type) errors but not
//! for values it deserialized successfully, so semantic errors ("unknown
//! body", "negative mass") need this index to point at the offending node.
//! It understands the subset of YAML that model files use: block mappings and
//! sequences, and single-line flow collections (`[0, "-L", 0]`,
//! `{ value: 1, tolerance: 3% }`). A path it does not know falls back to its
//! nearest known ancestor, so every diagnostic still has a position.
//!
//! Nesting deeper than [`MAX_DEPTH`] is not indexed (serde_yaml rejects it
//! anyway); the walk is bounded in stack whatever the input.

use std::collections::HashMap;

/// Deepest nesting of mappings, sequences and flow collections indexed.
pub const MAX_DEPTH: usize = 64;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pos {
    pub line: usize,
    pub column: usize,
    /// The scalar was quoted; formula offsets start one column later.
    pub quoted: bool,
}

#[derive(Debug, Default, Clone)]
pub struct PositionIndex {
    values: HashMap<String, Pos>,
    keys: HashMap<String, Pos>,
}

struct Line<'a> {
    number: usize,
    indent: usize,
    text: &'a str,
}

impl PositionIndex {
    pub fn build(source: &str) -> PositionIndex {
        let lines: Vec<Line> = source
            .lines()
            .enumerate()
            .filter_map(|(i, raw)| {
                let text = strip_comment(raw);
                let trimmed = text.trim_start();
                if trimmed.is_empty() || trimmed == "---" {
                    return None;
                }
                let indent = text.len() - trimmed.len();
                Some(Line { number: i + 1, indent, text: text.trim_end() })
            })
            .collect();
        let mut index = PositionIndex::default();
        let mut i = 0;
        index.values.insert(String::new(), Pos { line: 1, column: 1, quoted: false });
        while i < lines.len() {
            let before = i;
            i = index.block(&lines, i, lines[i].indent, "", None, 0);
            if i == before {
                i += 1;
            }
        }
        index
    }

    /// Position of the value at `path`, or of its nearest known ancestor.
    pub fn value(&self, path: &str) -> Pos {
        let mut p = path.to_string();
        loop {
            if let Some(pos) = self.values.get(&p) {
                return *pos;
            }
            match p.rfind(['.', '[']) {
                Some(cut) => p.truncate(cut),
                None => return Pos { line: 1, column: 1, quoted: false },
            }
        }
    }

    /// Position of the mapping key that introduces `path`, else of its value.
    pub fn key(&self, path: &str) -> Pos {
        self.keys.get(path).copied().unwrap_or_else(|| self.value(path))
    }

    /// Parses one block node starting at line `i` whose lines sit at `indent`.
    /// `first` overrides the text of line `i` (the remainder after `- `).
    fn block(
        &mut self,
        lines: &[Line],
        mut i: usize,
        indent: usize,
        path: &str,
        first: Option<(usize, &str)>,
        depth: usize,
    ) -> usize {
        if depth > MAX_DEPTH {
            // Skip the whole too-deep node: every line indented at least as far.
            let mut j = i + usize::from(first.is_some());
            while j < lines.len() && lines[j].indent >= indent {
                j += 1;
            }
            return j.max(i + 1);
        }
        let mut first = first;
        let mut seq_index = 0usize;
        while i < lines.len() {
            let (col0, text) = match first.take() {
                Some(f) => f,
                None => {
                    if lines[i].indent != indent {
                        break;
                    }
                    (lines[i].indent, lines[i].text.trim_start())
                }
            };
            let number = lines[i].number;
            if let Some(rest) = text.strip_prefix('-').filter(|r| r.is_empty() || r.starts_with(' ')) {
                let item = format!("{path}[{seq_index}]");
                seq_index += 1;
                let body = skip_properties(rest.trim_start());
                let col = col0 + 1 + rest[..rest.len() - body.len()].chars().count();
                if body.is_empty() {
                    i += 1;
                    if i < lines.len() && lines[i].indent > indent {
                        self.values.insert(
                            item.clone(),
                            Pos { line: lines[i].number, column: lines[i].indent + 1, quoted: false },
                        );
                        i = self.block(lines, i, lines[i].indent, &item, None, depth + 1);
                    }
                } else if split_key(body).is_some() && !body.starts_with(['{', '[', '"', '\'']) {
                    self.values.insert(item.clone(), Pos { line: number, column: col + 1, quoted: false });
                    i = self.block(lines, i, col, &item, Some((col, body)), depth + 1);
                } else {
                    self.scalar_or_flow(&item, number, col, body);
                    i += 1;
                }
                continue;
            }
            let Some((key, rest)) = split_key(text) else {
                i += 1;
                continue;
            };
            let child = if path.is_empty() { key.to_string() } else { format!("{path}.{key}") };
            self.keys.insert(child.clone(), Pos { line: number, column: col0 + 1, quoted: false });
            let value = skip_properties(rest.trim_start());
            if value.is_empty() {
                i += 1;
                if i < lines.len()
                    && (lines[i].indent > indent
                        || (lines[i].indent == indent && lines[i].text.trim_start().starts_with('-')))
                {
                    self.values.insert(
                        child.clone(),
                        Pos { line: lines[i].number, column: lines[i].indent + 1, quoted: false },
                    );
                    i = self.block(lines, i, lines[i].indent, &child, None, depth + 1);
                } else {
                    self.values.insert(child, Pos { line: number, column: col0 + 1, quoted: false });
                }
            } else {
                let col = col0 + text[..text.len() - value.len()].chars().count();
                self.scalar_or_flow(&child, number, col, value);
                i += 1;
            }
        }
        i
    }

    /// Records a scalar, or walks a one-line flow collection, whose first
    /// character is at 0-based column `col`.
    fn scalar_or_flow(&mut self, path: &str, line: usize, col: usize, text: &str) {
        let quoted = text.starts_with(['"', '\'']);
        self.values.insert(path.to_string(), Pos { line, column: col + 1, quoted });
        if text.starts_with('[') || text.starts_with('{') {
            let chars: Vec<char> = text.chars().collect();
            let mut k = 0;
            self.flow(&chars, &mut k, path, line, col, 0);
        }
    }

    fn flow(&mut self, chars: &[char], k: &mut usize, path: &str, line: usize, col: usize, depth: usize) {
        let open = chars[*k];
        if depth >= MAX_DEPTH {
            // Skip to the matching bracket without indexing what is inside.
            let mut level = 0usize;
            while *k < chars.len() {
                match chars[*k] {
                    '[' | '{' => level += 1,
                    ']' | '}' => {
                        level -= 1;
                        if level == 0 {
                            *k += 1;
                            return;
                        }
                    }
                    _ => {}
                }
                *k += 1;
            }
            return;
        }
        let close = if open == '[' { ']' } else { '}' };
        *k += 1;
        let mut index = 0usize;
        loop {
            while *k < chars.len() && (chars[*k] == ' ' || chars[*k] == ',') {
                *k += 1;
            }
            if *k >= chars.len() || chars[*k] == close {
                *k += 1;
                return;
            }
            let mut child = if open == '[' {
                let c = format!("{path}[{index}]");
                index += 1;
                c
            } else {
                let start = *k;
                while *k < chars.len() && chars[*k] != ':' && chars[*k] != close {
                    *k += 1;
                }
                let key: String = chars[start..*k].iter().collect::<String>().trim().to_string();
                let c = if path.is_empty() { key } else { format!("{path}.{}", key) };
                self.keys.insert(c.clone(), Pos { line, column: col + start + 1, quoted: false });
                if *k < chars.len() && chars[*k] == ':' {
                    *k += 1;
                }
                while *k < chars.len() && chars[*k] == ' ' {
                    *k += 1;
                }
                c
            };
            // `&anchor` and `!tag` properties are not the value.
            while *k < chars.len() && (chars[*k] == '&' || chars[*k] == '!') {
                while *k < chars.len() && !chars[*k].is_whitespace() && chars[*k] != ',' && chars[*k] != close {
                    *k += 1;
                }
                while *k < chars.len() && chars[*k] == ' ' {
                    *k += 1;
                }
            }
            if *k >= chars.len() {
                return;
            }
            let start = *k;
            let c = chars[*k];
            if c == '[' || c == '{' {
                self.values.insert(child.clone(), Pos { line, column: col + start + 1, quoted: false });
                self.flow(chars, k, &child, line, col, depth + 1);
            } else {
                let quoted = c == '"' || c == '\'';
                if quoted {
                    *k += 1;
                    while *k < chars.len() && chars[*k] != c {
                        *k += 1;
                    }
                    *k += 1;
                } else {
                    while *k < chars.len() && chars[*k] != ',' && chars[*k] != close {
                        *k += 1;
                    }
                }
                self.values.insert(std::mem::take(&mut child), Pos { line, column: col + start + 1, quoted });
            }
        }
    }
}

/// The node after its `&anchor` and `!tag` properties (and their spaces).
fn skip_properties(text: &str) -> &str {
    let mut t = text;
    while t.starts_with(['&', '!']) {
        let end = t.find(char::is_whitespace).unwrap_or(t.len());
        t = t[end..].trim_start();
    }
    t
}

/// Line and column (1-based, in characters) of character `offset` of the
/// value of a scalar whose node starts at `pos`, walking the source as YAML
/// reads it: escapes in double quotes (`\t` is one character of the value,
/// two of the source), `''` in single quotes, line breaks folded to one
/// character, and block scalars (`|`, `>`) from the line after their header.
pub fn scalar_offset(source: &str, pos: Pos, offset: usize) -> (usize, usize) {
    let lines: Vec<Vec<char>> = source.lines().map(|l| l.chars().collect()).collect();
    let mut li = pos.line - 1;
    let Some(line) = lines.get(li) else { return (pos.line, pos.column) };
    let mut ci = pos.column - 1;
    let style = line.get(ci).copied().unwrap_or(' ');
    let mut left = offset;
    let skip_ws = |l: &[char]| l.iter().take_while(|c| c.is_whitespace()).count();
    match style {
        '|' | '>' => {
            // Content lines follow the header, at their common indentation.
            li += 1;
            let Some(first) = lines.get(li) else { return (pos.line, pos.column) };
            let indent = skip_ws(first);
            loop {
                let Some(l) = lines.get(li) else { return (li, 1) };
                let len = l.len().saturating_sub(indent);
                if left <= len {
                    return (li + 1, indent + left + 1);
                }
                left -= len + 1; // the line break is one character
                li += 1;
            }
        }
        '"' | '\'' => {
            ci += 1;
            loop {
                let l = &lines[li];
                if ci >= l.len() {
                    // A line break inside quotes folds to one character.
                    if li + 1 >= lines.len() {
                        return (li + 1, ci + 1);
                    }
                    if left == 0 {
                        return (li + 1, ci + 1);
                    }
                    left -= 1;
                    li += 1;
                    ci = skip_ws(&lines[li]);
                    continue;
                }
                if left == 0 {
                    return (li + 1, ci + 1);
                }
                ci += match (style, l[ci], l.get(ci + 1)) {
                    ('"', '\\', Some('x')) => 4,
                    ('"', '\\', Some('u')) => 6,
                    ('"', '\\', Some('U')) => 10,
                    ('"', '\\', _) => 2,
                    ('\'', '\'', Some('\'')) => 2,
                    _ => 1,
                };
                left -= 1;
            }
        }
        _ => (pos.line, pos.column + offset),
    }
}

/// Splits `key: rest` (or `key:` at the end of the line) outside quotes.
fn split_key(text: &str) -> Option<(&str, &str)> {
    let bytes = text.as_bytes();
    let mut quote: Option<u8> = None;
    for (i, &b) in bytes.iter().enumerate() {
        match quote {
            Some(q) if b == q => quote = None,
            Some(_) => {}
            None if b == b'"' || b == b'\'' => quote = Some(b),
            None if b == b'[' || b == b'{' => return None,
            None if b == b':' && (i + 1 == bytes.len() || bytes[i + 1] == b' ') => {
                let key = text[..i].trim().trim_matches(['"', '\'']);
                return Some((key, &text[i + 1..]));
            }
            None => {}
        }
    }
    None
}

/// Removes a `#` comment that is not inside quotes.
fn strip_comment(line: &str) -> &str {
    let bytes = line.as_bytes();
    let mut quote: Option<u8> = None;
    for (i, &b) in bytes.iter().enumerate() {
        match quote {
            Some(q) if b == q => quote = None,
            Some(_) => {}
            None if b == b'"' || b == b'\'' => quote = Some(b),
            None if b == b'#' && (i == 0 || bytes[i - 1] == b' ') => return &line[..i],
            None => {}
        }
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_block_and_flow_positions() {
        let src = "name: x   # comment\nparameters:\n  L: { value: 0.16, tolerance: 3% }\njoints:\n  - name: j1\n    axis: [0, \"-L\", 1]\n  -\n    name: j2\n";
        let idx = PositionIndex::build(src);
        assert_eq!(idx.value("name"), Pos { line: 1, column: 7, quoted: false });
        assert_eq!(idx.key("parameters.L"), Pos { line: 3, column: 3, quoted: false });
        assert_eq!(idx.value("parameters.L.tolerance"), Pos { line: 3, column: 32, quoted: false });
        assert_eq!(idx.value("joints[0].name"), Pos { line: 5, column: 11, quoted: false });
        assert_eq!(idx.value("joints[0].axis[1]"), Pos { line: 6, column: 15, quoted: true });
        assert_eq!(idx.value("joints[1].name"), Pos { line: 8, column: 11, quoted: false });
        // Unknown paths fall back to the nearest ancestor.
        assert_eq!(idx.value("joints[0].axis[7]"), idx.value("joints[0].axis"));
    }

    #[test]
    fn offsets_inside_scalars_follow_yaml() {
        let src = "a: \"x +\\ty\"\nb: \"x +\n    y\"\nc: >-\n  x +\n  y\nd: &anchor [1, 2]\n";
        let idx = PositionIndex::build(src);
        // `y` is character 4 of "x +\ty".
        assert_eq!(scalar_offset(src, idx.value("a"), 4), (1, 10));
        // ... and of "x + y" folded over two lines.
        assert_eq!(scalar_offset(src, idx.value("b"), 4), (3, 5));
        assert_eq!(scalar_offset(src, idx.value("c"), 4), (6, 3));
        // An anchor is not the value.
        assert_eq!(idx.value("d[1]"), Pos { line: 7, column: 16, quoted: false });
    }

    #[test]
    fn deep_nesting_is_bounded() {
        let flow = format!("gravity: {}{}\nbodies: {{}}\n", "[".repeat(100_000), "]".repeat(100_000));
        let idx = PositionIndex::build(&flow);
        assert_eq!(idx.key("bodies").line, 2);
        let mut block = String::new();
        for d in 0..10_000 {
            block.push_str(&format!("{}k{d}:\n", " ".repeat(d)));
        }
        block.push_str("top: 1\n");
        let idx = PositionIndex::build(&block);
        assert_eq!(idx.value("top").line, 10_001);
    }
}
