//! Small dense linear algebra on fixed-size arrays, allocation free: LU with
//! partial pivoting (the hot path of Newton, sensitivities and Monte Carlo),
//! a Cholesky factorization for correlated sampling and zeroed heap arrays.
//!
//! nalgebra's `LU` needs `Const<N>: DimMin<Const<N>>` bounds that cannot be
//! stated for a generic `const N` on stable Rust, so the hot path has its own
//! LU here; nalgebra serves the off-hot-path eigen and singular values.

/// `init.max(|x_i|)` over `x` (NaN entries ignored, as `f64::max` does):
/// the size of a matrix's entries, through `as_flattened`, in one copy for
/// every size.
pub(crate) fn max_abs(init: f64, x: &[f64]) -> f64 {
    x.iter().fold(init, |a, v| a.max(v.abs()))
}

/// The indices of `keys` in ascending order of their key (stable,
/// `f64::total_cmp`). One sort for every model and caller: a `sort_by`
/// with a closure instantiates the whole sort per closure and per model.
pub(crate) fn order_by(keys: &[f64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..keys.len()).collect();
    order.sort_by(|&a, &b| keys[a].total_cmp(&keys[b]));
    order
}

/// `v.sort_by(|x, y| key(x).total_cmp(&key(y)))`, through [`order_by`]: the
/// same (stable) order.
pub(crate) fn sort_by_f64<T>(v: &mut Vec<T>, key: impl Fn(&T) -> f64) {
    let keys: Vec<f64> = v.iter().map(key).collect();
    let order = order_by(&keys);
    let mut slots: Vec<Option<T>> = std::mem::take(v).into_iter().map(Some).collect();
    v.extend(order.into_iter().map(|i| slots[i].take().expect("each index once")));
}

/// LU factorization P A = L U with partial pivoting.
#[derive(Debug, Clone, Copy)]
pub struct Lu<const N: usize> {
    lu: [[f64; N]; N],
    /// 1 / u_kk, so that solves multiply instead of divide.
    inv_diag: [f64; N],
    perm: [usize; N],
    /// +1 or −1: the sign of the permutation.
    perm_sign: f64,
}

/// Why a factorization failed: the first pivot that was too small.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SingularPivot {
    /// The elimination step k, which is also the column of A (rows are
    /// permuted, columns are not).
    pub index: usize,
    /// Largest |entry| of column k in rows k.. after k steps: the best
    /// pivot there was, at most 64 N ε `scale`.
    pub pivot: f64,
    /// The scale s the pivot was judged against: max|a_ij|, or the
    /// `magnitude` given to [`Lu::factor_with_scale`] if larger.
    pub scale: f64,
}

impl<const N: usize> Lu<N> {
    /// Factors `a`. A pivot below `64 N ε max|a|` counts as zero.
    pub fn factor(a: &[[f64; N]; N]) -> Result<Lu<N>, SingularPivot> {
        Self::factor_with_scale(a, 0.0)
    }

    /// Factors `a`, counting a pivot below `64 N ε s` as zero, where s is
    /// the larger of `magnitude` and max|a|. With `magnitude` the size of the
    /// terms that were summed into the entries, a matrix whose entries cancel
    /// to round-off is recognised as singular even when it is small.
    pub fn factor_with_scale(a: &[[f64; N]; N], magnitude: f64) -> Result<Lu<N>, SingularPivot> {
        let mut lu = *a;
        let mut perm: [usize; N] = std::array::from_fn(|i| i);
        let mut perm_sign = 1.0;
        let scale = max_abs(magnitude, a.as_flattened());
        let tiny = 64.0 * (N as f64) * f64::EPSILON * scale;
        for k in 0..N {
            let mut p = k;
            let mut best = lu[k][k].abs();
            for (i, row) in lu.iter().enumerate().skip(k + 1) {
                if row[k].abs() > best {
                    best = row[k].abs();
                    p = i;
                }
            }
            if !(best > tiny) {
                return Err(SingularPivot { index: k, pivot: best, scale });
            }
            if p != k {
                lu.swap(p, k);
                perm.swap(p, k);
                perm_sign = -perm_sign;
            }
            let (top, bottom) = lu.split_at_mut(k + 1);
            let pivot_row = &top[k];
            let inv = 1.0 / pivot_row[k];
            for row in bottom.iter_mut() {
                let f = row[k] * inv;
                row[k] = f;
                for j in k + 1..N {
                    row[j] -= f * pivot_row[j];
                }
            }
        }
        let inv_diag = std::array::from_fn(|k| 1.0 / lu[k][k]);
        Ok(Lu { lu, inv_diag, perm, perm_sign })
    }

    /// Solves A x = b.
    #[must_use]
    pub fn solve(&self, b: &[f64; N]) -> [f64; N] {
        let mut x: [f64; N] = std::array::from_fn(|i| b[self.perm[i]]);
        for i in 0..N {
            let mut s = x[i];
            for j in 0..i {
                s -= self.lu[i][j] * x[j];
            }
            x[i] = s;
        }
        for i in (0..N).rev() {
            let mut s = x[i];
            for j in i + 1..N {
                s -= self.lu[i][j] * x[j];
            }
            x[i] = s * self.inv_diag[i];
        }
        x
    }

    /// Sign of det A (±1), robust where the determinant itself under- or overflows.
    pub fn determinant_sign(&self) -> f64 {
        (0..N).fold(self.perm_sign, |d, i| d * self.lu[i][i].signum())
    }

    /// The 1-norm condition number κ₁(A) = ‖A‖₁ ‖A⁻¹‖₁, exactly (N solves;
    /// cheap at the sizes of mechanism models).
    pub fn condition_1(&self, a: &[[f64; N]; N]) -> f64 {
        let norm_a = (0..N).map(|j| (0..N).map(|i| a[i][j].abs()).sum::<f64>()).fold(0.0, f64::max);
        let mut norm_inv = 0.0_f64;
        for j in 0..N {
            let mut e = [0.0; N];
            e[j] = 1.0;
            let col = self.solve(&e);
            norm_inv = norm_inv.max(col.iter().map(|x| x.abs()).sum());
        }
        norm_a * norm_inv
    }
}

/// Arrays of f64 of any nesting, for which all-zero bits are 0.0.
///
/// # Safety
/// An implementation asserts that zeroed memory is a valid value of the
/// type; this module implements it for (nested) arrays of f64 only, and no
/// other implementation is needed.
pub unsafe trait ZeroArray: Sized {}
// SAFETY: the all-zero bit pattern of f64 is 0.0.
unsafe impl<const N: usize> ZeroArray for [f64; N] {}
// SAFETY: an array of zero-valid elements is zero-valid.
unsafe impl<T: ZeroArray, const N: usize> ZeroArray for [T; N] {}

/// A heap array of zeros, allocated without building it on the stack first
/// (`Box::new([[0.0; NP]; NP])` would, and overflow it for large NP).
pub fn zeroed_box<T: ZeroArray>() -> Box<T> {
    let layout = std::alloc::Layout::new::<T>();
    if layout.size() == 0 {
        // SAFETY: a zero-sized array needs no allocation; a dangling,
        // aligned pointer is a valid Box for it.
        return unsafe { Box::from_raw(std::ptr::NonNull::<T>::dangling().as_ptr()) };
    }
    // SAFETY: the layout is T's and non-zero; T is a (nested) array of f64
    // (sealed by `ZeroArray`), for which zeroed memory is a valid value; the
    // pointer comes from the global allocator with T's layout, as Box needs.
    unsafe {
        let p = std::alloc::alloc_zeroed(layout) as *mut T;
        if p.is_null() {
            std::alloc::handle_alloc_error(layout);
        }
        Box::from_raw(p)
    }
}

/// Cholesky factor (lower, row-major n × n) of a symmetric positive-definite
/// matrix given row-major, or the index of the first non-positive pivot.
pub fn cholesky_dyn(a: &[f64], n: usize) -> Result<Vec<f64>, usize> {
    let mut l = vec![0.0; n * n];
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= l[j * n + k] * l[j * n + k];
        }
        if !(d > 0.0) {
            return Err(j);
        }
        l[j * n + j] = d.sqrt();
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            l[i * n + j] = s / l[j * n + j];
        }
    }
    Ok(l)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_large_zeroed_box_stays_off_the_stack() {
        // On a thread with a 256 kB stack: an NZ·NP² tensor of a
        // 700-parameter model (11 MB) lives on the heap.
        std::thread::Builder::new()
            .stack_size(256 * 1024)
            .spawn(|| {
                let h = zeroed_box::<[[[f64; 700]; 700]; 3]>();
                assert_eq!(h[2][699][699], 0.0);
            })
            .unwrap()
            .join()
            .unwrap();
    }

    #[test]
    fn lu_solves_and_rebuilds() {
        let a = [[2.0, 1.0, -1.0], [-3.0, -1.0, 2.0], [-2.0, 1.0, 2.0]];
        let lu = Lu::factor(&a).unwrap();
        let x = lu.solve(&[8.0, -11.0, -3.0]);
        for (xi, want) in x.iter().zip([2.0, 3.0, -1.0]) {
            assert!((xi - want).abs() < 1e-14);
        }
        assert_eq!(lu.determinant_sign(), -1.0);
        assert!(lu.condition_1(&a) > 1.0);
    }

    #[test]
    fn lu_reports_the_singular_column() {
        let a = [[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [1.0, 0.0, 1.0]];
        let err = Lu::factor(&a).unwrap_err();
        assert_eq!(err.index, 2);
        assert!(err.pivot <= 64.0 * 3.0 * f64::EPSILON * 6.0);
    }

    #[test]
    fn zeroed_boxes_of_any_shape() {
        let a = zeroed_box::<[[[f64; 3]; 2]; 4]>();
        assert!(a.iter().flatten().flatten().all(|&x| x == 0.0));
        let e = zeroed_box::<[f64; 0]>();
        assert!(e.is_empty());
        let big = zeroed_box::<[[f64; 700]; 700]>();
        assert_eq!(big[699][699], 0.0);
    }

    #[test]
    fn cholesky_of_a_correlation_matrix() {
        let l = cholesky_dyn(&[1.0, 0.6, 0.6, 1.0], 2).unwrap();
        assert!((l[2] - 0.6).abs() < 1e-15 && (l[3] - 0.8).abs() < 1e-15);
        assert_eq!(cholesky_dyn(&[1.0, 2.0, 2.0, 1.0], 2).unwrap_err(), 1);
    }
}
