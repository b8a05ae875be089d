//! The interpreter of generated tapes: a function too large to compile as
//! straight-line code (the generator's `tape_above`) is generated as a
//! list of instructions over a slot array, which this runs. Each
//! instruction is the floating-point operation the straight-line code
//! would perform, in the same order, so a tape computes the same bits.
//!
//! Generated code only; the format is shared with the generator
//! (codegen/src/tape_format.rs).

use std::sync::OnceLock;

#[path = "../codegen/src/tape_format.rs"]
mod format;

/// The opcode bits of an instruction's first word.
const OP_MASK: u32 = (1 << format::OP_BITS) - 1;

/// One generated tape: instructions as digits, constants, and the size of
/// its slot array. Decoded and checked on first use.
pub struct Tape {
    digits: &'static str,
    consts: &'static [f64],
    slots: usize,
    inputs: usize,
    code: OnceLock<Vec<u32>>,
}

impl Tape {
    /// A tape of `slots` slots whose first `inputs` hold the function's
    /// arrays, the next `consts.len()` its constants.
    pub const fn new(digits: &'static str, consts: &'static [f64], slots: usize, inputs: usize) -> Tape {
        Tape { digits, consts, slots, inputs, code: OnceLock::new() }
    }

    /// The decoded instructions.
    ///
    /// # Panics
    /// If the tape is malformed: an undecodable digit string, an unknown
    /// opcode or a slot out of range. The generator writes tapes and the
    /// tests decode every one; this is a generator bug, never an input's.
    fn code(&self) -> &[u32] {
        self.code.get_or_init(|| {
            let words = format::decode(self.digits).expect("a generated tape decodes (generator bug)");
            assert!(words.len() % 4 == 0, "a generated tape holds whole instructions (generator bug)");
            assert!(
                self.inputs + self.consts.len() <= self.slots,
                "a generated tape has room for its inputs (generator bug)"
            );
            for ins in words.chunks_exact(4) {
                let (code, c) = (ins[0] & OP_MASK, (ins[0] >> format::OP_BITS) as usize);
                assert!(code < format::OPCODES, "unknown opcode {code} in a generated tape (generator bug)");
                assert!(
                    !matches!(code, format::MULADD | format::MULSUB) || c < self.slots,
                    "slot out of range in a generated tape (generator bug)"
                );
                // Slot operands: `a` always, `d` but for OUT (an output
                // index), `b` for binary operations and SINCOS.
                let slots: &[u32] = match code {
                    format::OUT => &ins[2..3],
                    format::POWI => &ins[1..3],
                    format::NEG | format::MOV | format::SIN | format::COS | format::SQRT | format::ABS => &ins[1..3],
                    _ => &ins[1..4],
                };
                assert!(
                    slots.iter().all(|&s| (s as usize) < self.slots),
                    "slot out of range in a generated tape (generator bug)"
                );
            }
            words
        })
    }

    /// Runs the tape: `inputs` are the function's arrays in order
    /// (flattened), `outputs` its output arrays (flattened), of which it
    /// writes the non-zero entries.
    ///
    /// # Panics
    /// If the arrays do not have the lengths the tape was generated for (a
    /// generator bug).
    pub fn run(&self, inputs: &[&[f64]], outputs: &mut [&mut [f64]]) {
        let code = self.code();
        let mut s = vec![0.0f64; self.slots];
        let mut at = 0;
        for x in inputs {
            s[at..at + x.len()].copy_from_slice(x);
            at += x.len();
        }
        assert_eq!(at, self.inputs, "a tape's inputs have the lengths it was generated for (generator bug)");
        s[at..at + self.consts.len()].copy_from_slice(self.consts);
        let s = s.as_mut_slice();
        for ins in code.chunks_exact(4) {
            let (d, a, b) = (ins[1] as usize, ins[2] as usize, ins[3] as usize);
            let c = (ins[0] >> format::OP_BITS) as usize;
            // SAFETY: `code()` checked every slot operand (d, a, and b and c
            // where they are slots) against `self.slots`, the length of `s`.
            unsafe {
                let x = *s.get_unchecked(a);
                let out = match ins[0] & OP_MASK {
                    format::ADD => x + *s.get_unchecked(b),
                    format::SUB => x - *s.get_unchecked(b),
                    format::MUL => x * *s.get_unchecked(b),
                    format::DIV => x / *s.get_unchecked(b),
                    format::NEG => -x,
                    format::MOV => x,
                    format::POWI => x.powi(b as i32),
                    format::SIN => x.sin(),
                    format::COS => x.cos(),
                    format::SQRT => x.sqrt(),
                    format::ABS => x.abs(),
                    format::SINCOS => {
                        let (sin, cos) = x.sin_cos();
                        *s.get_unchecked_mut(b) = cos;
                        sin
                    }
                    format::MULADD => *s.get_unchecked(c) + x * *s.get_unchecked(b),
                    format::MULSUB => *s.get_unchecked(c) - x * *s.get_unchecked(b),
                    format::OUT => {
                        outputs[b][d] = x;
                        continue;
                    }
                    _ => unreachable!("opcodes are checked on decoding"),
                };
                *s.get_unchecked_mut(d) = out;
            }
        }
    }

    /// Instructions of the tape.
    pub fn instructions(&self) -> usize {
        self.code().len() / 4
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn digits_round_trip_every_word_size() {
        let words = [0, 1, 31, 32, 1023, 1024, 32767, 32768, 1 << 20, u32::MAX];
        let mut text = String::new();
        format::encode(&words, &mut text);
        assert_eq!(format::decode(&text).as_deref(), Some(&words[..]));
        assert_eq!(format::decode("A!"), None, "a character that is no digit");
        assert_eq!(format::decode("g"), None, "a word left open");
        assert_eq!(format::decode("//////////A"), None, "a word past u32");
    }

    #[test]
    fn a_tape_runs_its_instructions() {
        // s = [x, y, 2.0, t…]: out[0] = (x + y) * 2, out[1] = sin x / y,
        // out[2] = y - 2 x.
        let mut text = String::new();
        format::encode(
            &[
                format::ADD,
                3,
                0,
                1,
                format::MUL,
                3,
                3,
                2,
                format::OUT,
                0,
                3,
                0,
                format::SIN,
                4,
                0,
                0,
                format::DIV,
                4,
                4,
                1,
                format::OUT,
                1,
                4,
                0,
                format::MULSUB | 1 << format::OP_BITS,
                3,
                2,
                0,
                format::OUT,
                2,
                3,
                0,
            ],
            &mut text,
        );
        let text: &'static str = Box::leak(text.into_boxed_str());
        let tape = Tape::new(text, &[2.0], 5, 2);
        let mut out = [0.0; 3];
        tape.run(&[&[0.5], &[4.0]], &mut [&mut out]);
        assert_eq!(out, [(0.5 + 4.0) * 2.0, 0.5f64.sin() / 4.0, 4.0 - 2.0 * 0.5]);
        assert_eq!(tape.instructions(), 8);
    }

    #[test]
    #[should_panic(expected = "slot out of range")]
    fn a_malformed_tape_is_refused_on_first_use() {
        let mut text = String::new();
        format::encode(&[format::ADD, 9, 0, 1], &mut text);
        let text: &'static str = Box::leak(text.into_boxed_str());
        Tape::new(text, &[], 3, 2).run(&[&[1.0, 2.0]], &mut []);
    }
}
