//! Scrambled Sobol points: the Sobol sequence with the direction numbers of
//! Joe and Kuo (new-joe-kuo-6.21201; S. Joe and F. Y. Kuo, "Constructing
//! Sobol sequences with better two-dimensional projections", SIAM J. Sci.
//! Comput. 30, 2635–2654, 2008), randomized by a random linear matrix
//! scramble and a random digital shift (Matoušek 1998), which keeps the net
//! structure and makes every point uniformly distributed.

use rand::Rng;

/// (degree s, polynomial coefficients a, initial direction numbers m_1..m_s)
/// for dimensions 2..=21 of Joe–Kuo; dimension 1 is the van der Corput sequence.
const JOE_KUO: &[(u32, u32, &[u32])] = &[
    (1, 0, &[1]),
    (2, 1, &[1, 3]),
    (3, 1, &[1, 3, 1]),
    (3, 2, &[1, 1, 1]),
    (4, 1, &[1, 1, 3, 3]),
    (4, 4, &[1, 3, 5, 13]),
    (5, 2, &[1, 1, 5, 5, 17]),
    (5, 4, &[1, 1, 5, 5, 5]),
    (5, 7, &[1, 1, 7, 11, 19]),
    (5, 11, &[1, 1, 5, 1, 1]),
    (5, 13, &[1, 1, 1, 3, 11]),
    (5, 14, &[1, 3, 5, 5, 31]),
    (6, 1, &[1, 3, 3, 9, 7, 49]),
    (6, 13, &[1, 1, 1, 15, 21, 21]),
    (6, 16, &[1, 3, 1, 13, 27, 49]),
    (6, 19, &[1, 1, 1, 15, 7, 5]),
    (6, 22, &[1, 3, 1, 15, 13, 25]),
    (6, 25, &[1, 1, 5, 5, 19, 61]),
    (7, 1, &[1, 3, 7, 11, 23, 15, 103]),
    (7, 4, &[1, 3, 7, 13, 13, 15, 69]),
];

/// Largest dimension supported.
pub const MAX_DIMENSION: usize = JOE_KUO.len() + 1;

const BITS: usize = 32;

/// Direction numbers V\[k\] (k = 0..32) of one dimension, as 32-bit fractions.
fn directions(dim: usize) -> [u32; BITS] {
    let mut v = [0u32; BITS];
    if dim == 0 {
        for (k, vk) in v.iter_mut().enumerate() {
            *vk = 1u32 << (31 - k);
        }
        return v;
    }
    let (s, a, m) = JOE_KUO[dim - 1];
    let s = s as usize;
    for k in 0..s.min(BITS) {
        v[k] = m[k] << (31 - k);
    }
    for k in s..BITS {
        let mut x = v[k - s] ^ (v[k - s] >> s);
        for j in 1..s {
            if (a >> (s - 1 - j)) & 1 == 1 {
                x ^= v[k - j];
            }
        }
        v[k] = x;
    }
    v
}

/// Applies a lower-triangular binary matrix (rows as bit masks, row r
/// producing output bit 31 − r) to a 32-bit fraction.
fn apply(l: &[u32; BITS], x: u32) -> u32 {
    let mut y = 0u32;
    for (r, row) in l.iter().enumerate() {
        if (row & x).count_ones() % 2 == 1 {
            y |= 1u32 << (31 - r);
        }
    }
    y
}

/// The first `n` points of a scrambled Sobol sequence in `dim` dimensions,
/// as values in (0, 1) (cell midpoints, never 0 or 1). Row-major: point i,
/// dimension d at `i * dim + d`.
pub fn scrambled_points(n: usize, dim: usize, rng: &mut impl Rng) -> Vec<f64> {
    assert!(dim <= MAX_DIMENSION, "at most {MAX_DIMENSION} Sobol dimensions");
    let mut dirs = Vec::with_capacity(dim);
    let mut shifts = Vec::with_capacity(dim);
    for d in 0..dim {
        // Random lower-triangular matrix with unit diagonal: row r keeps bit
        // 31 − r and random bits above it (more significant).
        let l: [u32; BITS] = std::array::from_fn(|r| {
            let diag = 1u32 << (31 - r);
            let above = if r == 0 { 0 } else { rng.gen::<u32>() & !((diag << 1).wrapping_sub(1)) };
            diag | above
        });
        let raw = directions(d);
        let scrambled: [u32; BITS] = std::array::from_fn(|k| apply(&l, raw[k]));
        dirs.push(scrambled);
        shifts.push(rng.gen::<u32>());
    }
    let mut out = vec![0.0; n * dim];
    let mut x: Vec<u32> = shifts.clone();
    for i in 0..n {
        if i > 0 {
            // Gray code: flip the direction of the lowest zero bit of i − 1.
            let c = (i - 1).trailing_ones() as usize;
            for d in 0..dim {
                x[d] ^= dirs[d][c.min(BITS - 1)];
            }
        }
        for d in 0..dim {
            out[i * dim + d] = (f64::from(x[d]) + 0.5) / 4294967296.0;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// The polynomials of the table are primitive over GF(2) and the initial
    /// direction numbers are odd and below 2^k: the table is a valid Sobol
    /// initialization.
    #[test]
    fn table_is_valid() {
        for &(s, a, m) in JOE_KUO {
            assert_eq!(m.len(), s as usize);
            for (k, &mk) in m.iter().enumerate() {
                assert!(mk % 2 == 1 && mk < (1 << (k + 1)), "m_{} = {mk}", k + 1);
            }
            // p(x) = x^s + a_1 x^{s-1} + ... + a_{s-1} x + 1; x must have order 2^s − 1.
            let poly: u32 = (1 << s) | (a << 1) | 1;
            let order = (1u32 << s) - 1;
            let mut x = 1u32;
            let mut first_one = 0;
            for e in 1..=order {
                x <<= 1;
                if x & (1 << s) != 0 {
                    x ^= poly;
                }
                if x == 1 {
                    first_one = e;
                    break;
                }
            }
            assert_eq!(first_one, order, "polynomial (s={s}, a={a}) is not primitive");
        }
    }

    /// Unscrambled, the first 2^k points of each one-dimensional projection
    /// fill the 2^k cells of [0, 1) once each (the net property); the
    /// scramble preserves it.
    #[test]
    fn projections_are_stratified() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let n = 256;
        let dim = MAX_DIMENSION;
        let pts = scrambled_points(n, dim, &mut rng);
        for d in 0..dim {
            let mut cells = vec![0; n];
            for i in 0..n {
                cells[(pts[i * dim + d] * n as f64) as usize] += 1;
            }
            assert!(cells.iter().all(|&c| c == 1), "dimension {d} not stratified");
        }
        // Two-dimensional projections of the first 2^k points: 16 x 16 cells of
        // 256 points, one point each, for the first two dimensions.
        let mut cells = [[0; 16]; 16];
        for i in 0..n {
            cells[(pts[i * dim] * 16.0) as usize][(pts[i * dim + 1] * 16.0) as usize] += 1;
        }
        assert!(cells.iter().flatten().all(|&c| c == 1));
    }
}
