//! Fuzzing the generator from model text to emitted code, on stable Rust
//! with proptest: mutations of the built-in model files (byte flips, deleted,
//! duplicated and swapped lines, swapped keys, truncation, inserted hostile
//! tokens) and random text from a YAML-ish vocabulary. Every input must give
//! either generated code that parses as Rust or diagnostics that each start
//! `file:line:col: error:` at a line of the file, never a panic.
//!
//! `SPINTOL_FUZZ_CASES` sets the number of cases per test (default 150);
//! the long run of docs/models.md is
//! `SPINTOL_FUZZ_CASES=200000 cargo test --release -p spintol-codegen --test suite fuzz`.

use proptest::prelude::*;
use spintol_codegen::EmitOptions;

use crate::proptest_config::config;

fn cases() -> u32 {
    crate::proptest_config::cases("SPINTOL_FUZZ_CASES", 150)
}

const MODELS: [&str; 3] = [
    include_str!("../../../models/governor.yaml"),
    include_str!("../../../models/double_pendulum.yaml"),
    include_str!("../../../models/bead_on_hoop.yaml"),
];

/// Fragments a hostile user (or a bad editor) puts into a model file.
const TOKENS: &[&str] = &[
    ":",
    ": ",
    "-",
    "- ",
    "[",
    "]",
    "{",
    "}",
    ",",
    "\"",
    "'",
    "#",
    "&a ",
    "*a",
    "!!str ",
    "!!binary ",
    "? ",
    "|",
    ">",
    "\t",
    "\n",
    "\n  ",
    "\n    ",
    "\0",
    "\u{feff}",
    "\u{202e}",
    "é",
    "∂",
    "1e400",
    "-1e400",
    "nan",
    ".nan",
    ".inf",
    "-.inf",
    "0x10",
    "0o17",
    "0b101",
    "1_000",
    "1e-400",
    "9999999999999999999999",
    "-0",
    "true",
    "null",
    "~",
    "---",
    "...",
    "x",
    "L",
    "theta",
    "ground",
    "omega",
    "pi",
    "sin(",
    "sqrt(",
    ")",
    "^",
    "*",
    "/",
    "+",
    "(((((",
    ")))))",
    "name: j",
    "type: revolute",
    "type: prismatic",
    "type: fixed",
    "type: distance",
    "type: coincident",
    "type: spring",
    "type: torsion_spring",
    "driven: true",
    "axis: [0, 0, 0]",
    "axis: [1e300, 0, 0]",
    "mass: -1",
    "mass: 0",
    "length: 0",
    "stiffness: -5",
    "between: [A, A]",
    "parent: ground",
    "child: ground",
    "displacement: \"0*theta\"",
    "initial: 1e300",
    "tolerance: -3%",
    "reliability: 1",
    "axes: []",
    "axes: [x, x]",
    "joints: []",
    "bodies: {}",
    "parameters: { a: 1, a: 2 }",
];

/// How a fuzz case changes a model file.
#[derive(Debug, Clone)]
enum Mutation {
    FlipByte { at: usize, value: u8 },
    DeleteLine(usize),
    DuplicateLine(usize),
    SwapLines(usize, usize),
    Truncate(usize),
    Insert { at: usize, token: usize },
    SwapKeys(usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(at, value)| Mutation::FlipByte { at, value }),
        any::<usize>().prop_map(Mutation::DeleteLine),
        any::<usize>().prop_map(Mutation::DuplicateLine),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        any::<usize>().prop_map(Mutation::Truncate),
        (any::<usize>(), 0..TOKENS.len()).prop_map(|(at, token)| Mutation::Insert { at, token }),
        any::<usize>().prop_map(Mutation::SwapKeys),
    ]
}

fn apply(src: &[u8], m: &Mutation) -> Vec<u8> {
    let lines = |s: &[u8]| -> Vec<Vec<u8>> { s.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect() };
    let join = |l: Vec<Vec<u8>>| l.join(&b'\n');
    match *m {
        Mutation::FlipByte { at, value } => {
            let mut s = src.to_vec();
            if !s.is_empty() {
                let k = at % s.len();
                s[k] = value;
            }
            s
        }
        Mutation::DeleteLine(i) => {
            let mut l = lines(src);
            let k = i % l.len();
            l.remove(k);
            join(l)
        }
        Mutation::DuplicateLine(i) => {
            let mut l = lines(src);
            let k = i % l.len();
            let line = l[k].clone();
            l.insert(k, line);
            join(l)
        }
        Mutation::SwapLines(a, b) => {
            let mut l = lines(src);
            let n = l.len();
            l.swap(a % n, b % n);
            join(l)
        }
        Mutation::Truncate(at) => src[..at % (src.len() + 1)].to_vec(),
        Mutation::Insert { at, token } => {
            let k = at % (src.len() + 1);
            [&src[..k], TOKENS[token].as_bytes(), &src[k..]].concat()
        }
        Mutation::SwapKeys(i) => {
            // Swap the first two `key: value` pairs of a flow mapping line.
            let mut l = lines(src);
            let k = i % l.len();
            let text = String::from_utf8_lossy(&l[k]).to_string();
            if let (Some(open), Some(close)) = (text.find('{'), text.rfind('}')) {
                if open < close {
                    let inner: Vec<&str> = text[open + 1..close].split(", ").collect();
                    if inner.len() >= 2 {
                        let mut v = inner.clone();
                        v.swap(0, 1);
                        l[k] = format!("{}{}{}", &text[..=open], v.join(", "), &text[close..]).into_bytes();
                    }
                }
            }
            join(l)
        }
    }
}

/// The invariant: code that parses, or well-placed diagnostics.
fn check(bytes: &[u8]) -> Result<(), TestCaseError> {
    let file = "models/fuzz.yaml";
    // Lines as YAML counts them: `\n`, `\r\n` and a lone `\r` each end one.
    let lone_cr =
        bytes.windows(2).filter(|w| w[0] == b'\r' && w[1] != b'\n').count() + usize::from(bytes.last() == Some(&b'\r'));
    let lines = bytes.iter().filter(|&&b| b == b'\n').count() + lone_cr + 1;
    let result = spintol_codegen::input::text(file, bytes)
        .map_err(|d| vec![d])
        .and_then(|text| spintol_codegen::generate_model(file, &text, &EmitOptions::default()));
    match result {
        Ok(m) => {
            prop_assert!(syn::parse_file(&m.source).is_ok(), "generated code does not parse");
        }
        Err(diags) => {
            prop_assert!(!diags.is_empty());
            for d in &diags {
                prop_assert!(d.line >= 1 && d.line <= lines + 1 && d.column >= 1, "position {}:{}", d.line, d.column);
                let text = d.to_string();
                prop_assert!(text.starts_with(&format!("{file}:{}:{}: error: ", d.line, d.column)), "{}", text);
                prop_assert!(text.len() < 4000, "a diagnostic of {} bytes", text.len());
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(cases()))]

    #[test]
    fn mutated_models_never_panic(model in 0..MODELS.len(), muts in prop::collection::vec(mutation(), 1..6)) {
        let mut src = MODELS[model].as_bytes().to_vec();
        for m in &muts {
            src = apply(&src, m);
        }
        check(&src)?;
    }

    #[test]
    fn random_yaml_never_panics(tokens in prop::collection::vec(0..TOKENS.len(), 0..80)) {
        let src: String = tokens.iter().map(|&t| TOKENS[t]).collect();
        check(src.as_bytes())?;
    }

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        check(&bytes)?;
    }
}
