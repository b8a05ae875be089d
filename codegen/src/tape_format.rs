//! The instruction format of a tape: a generated function too large to
//! compile as straight-line code, written instead as a list of
//! instructions that the runtime interprets. This one file defines the
//! format for both crates: the generator writes tapes with it, and the
//! runtime (which cannot depend on its own build dependency) includes the
//! same file to read them.
//!
//! An instruction is four words `[op, d, a, b]` over a slot array (the
//! first word holds the opcode in its low four bits and, for `MULADD` and
//! `MULSUB`, a third operand `c` above them): slots
//! `0..n` hold the inputs (the function's arrays in order, flattened), then
//! the constants, then the temporaries. Each instruction performs exactly
//! the floating-point operation the straight-line code would, in the same
//! order, so a tape computes the same bits.
//!
//! The words are written as a string of base-64 digits, five bits of value
//! and one continuation bit per digit (least significant first): a slot
//! below 32 takes one digit, below 1 024 two, below 32 768 three.

// Opcodes; `s` is the slot array, `d`, `a`, `b` the instruction's words.
/// `s[d] = s[a] + s[b]`
pub const ADD: u32 = 0;
/// `s[d] = s[a] - s[b]`
pub const SUB: u32 = 1;
/// `s[d] = s[a] * s[b]`
pub const MUL: u32 = 2;
/// `s[d] = s[a] / s[b]`
pub const DIV: u32 = 3;
/// `s[d] = -s[a]`
pub const NEG: u32 = 4;
/// `s[d] = s[a]`
pub const MOV: u32 = 5;
/// `s[d] = s[a].powi(b)`
pub const POWI: u32 = 6;
/// `s[d] = s[a].sin()`
pub const SIN: u32 = 7;
/// `s[d] = s[a].cos()`
pub const COS: u32 = 8;
/// `s[d] = s[a].sqrt()`
pub const SQRT: u32 = 9;
/// `s[d] = s[a].abs()`
pub const ABS: u32 = 10;
/// `(s[d], s[b]) = s[a].sin_cos()`
pub const SINCOS: u32 = 11;
/// `s[d] = s[c] + s[a] * s[b]`
pub const MULADD: u32 = 12;
/// `s[d] = s[c] - s[a] * s[b]`
pub const MULSUB: u32 = 13;
/// `outputs[b][d] = s[a]`
pub const OUT: u32 = 14;
/// One past the largest opcode.
#[allow(dead_code)]
pub const OPCODES: u32 = 15;
/// Bits of the first word that hold the opcode; `c` is the rest.
pub const OP_BITS: u32 = 4;
/// Largest slot a tape may have (`c` has 28 bits).
#[allow(dead_code)]
pub const MAX_SLOTS: u32 = 1 << (32 - OP_BITS);

/// The base-64 digits, in value order.
const DIGITS: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Appends `words` to `out` as digits.
#[allow(dead_code)]
pub fn encode(words: &[u32], out: &mut String) {
    for &w in words {
        let mut w = w;
        loop {
            let low = (w & 31) as usize;
            w >>= 5;
            if w == 0 {
                out.push(DIGITS[low] as char);
                break;
            }
            out.push(DIGITS[low | 32] as char);
        }
    }
}

/// The value of one digit.
fn digit_value(c: u8) -> Option<u64> {
    let v = match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => return None,
    };
    Some(u64::from(v))
}

/// The words of a digit string, or `None` if it holds a character that is
/// not a digit, ends inside a word, or has a word past `u32`.
#[allow(dead_code)]
pub fn decode(text: &str) -> Option<Vec<u32>> {
    let mut words = Vec::with_capacity(text.len() / 2);
    let mut value: u64 = 0;
    let mut shift = 0;
    let mut open = false;
    for c in text.bytes() {
        let d = digit_value(c)?;
        value |= (d & 31) << shift;
        shift += 5;
        if shift > 35 {
            return None;
        }
        if d & 32 == 0 {
            words.push(u32::try_from(value).ok()?);
            value = 0;
            shift = 0;
            open = false;
        } else {
            open = true;
        }
    }
    if open {
        return None;
    }
    Some(words)
}
