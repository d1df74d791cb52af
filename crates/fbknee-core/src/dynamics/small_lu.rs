//! LU factorisation with partial pivoting of the small square systems of the
//! per-sample dynamics (at most [`SMALL`] unknowns: 13 for a biped with four-bar
//! knees), on the stack.
//!
//! A gait evaluation solves two such systems per sample (the velocity and
//! acceleration completion share one factorisation; the inverse dynamics is the
//! other), and nalgebra's `DMatrix::lu` spent ~20% of an evaluation there, mostly in
//! the heap allocations and the views of its generic code. This is the same
//! algorithm in the same floating-point order as nalgebra 0.35's `LU::new` and
//! `LU::solve` (pivot: the first entry of largest magnitude; the multipliers scaled
//! by the reciprocal of the pivot; the same axpy updates, `y + a x` being `a x + y`
//! in IEEE arithmetic), so the results are
//! bit-for-bit those of `DMatrix::lu().solve()`: a test below checks it.

use crate::error::{Error, Result};

/// Largest system size handled on the stack.
pub(crate) const SMALL: usize = 16;

/// A square matrix of order `n <= SMALL`, column-major with a stride of `SMALL`,
/// and, once [`SmallLu::factor`] has run, its LU factors and row swaps.
pub(crate) struct SmallLu {
    n: usize,
    a: [f64; SMALL * SMALL],
    swap: [usize; SMALL],
}

impl SmallLu {
    /// The zero matrix of order `n`, or `None` if `n > SMALL`.
    pub(crate) fn zeros(n: usize) -> Option<Self> {
        (n <= SMALL).then_some(SmallLu {
            n,
            a: [0.0; SMALL * SMALL],
            swap: [0; SMALL],
        })
    }

    /// [`SmallLu::zeros`], with a dimension error naming `what` (the unknowns of which
    /// system) when `n > SMALL`.
    pub(crate) fn for_system(n: usize, what: &str) -> Result<Self> {
        Self::zeros(n).ok_or_else(|| Error::DimensionMismatch {
            what: format!("{what} (at most {SMALL} unknowns)"),
            expected: SMALL,
            got: n,
        })
    }

    /// Sets entry `(r, c)` (before [`SmallLu::factor`]).
    #[inline]
    pub(crate) fn set(&mut self, r: usize, c: usize, v: f64) {
        debug_assert!(r < self.n && c < self.n);
        self.a[r + c * SMALL] = v;
    }

    /// Factors the matrix in place (`P A = L U`, unit lower `L`). A column without
    /// a nonzero entry on or below the diagonal is skipped, as nalgebra does: its
    /// zero pivot makes [`SmallLu::solve`] fail.
    pub(crate) fn factor(&mut self) {
        let n = self.n;
        let a = &mut self.a;
        for i in 0..n {
            let ci = i * SMALL;
            let mut piv = i;
            let mut best = a[i + ci].abs();
            for r in i + 1..n {
                let v = a[r + ci].abs();
                if v > best {
                    best = v;
                    piv = r;
                }
            }
            self.swap[i] = i;
            let diag = a[piv + ci];
            if diag == 0.0 {
                continue;
            }
            if piv != i {
                self.swap[i] = piv;
                for c in 0..n {
                    a.swap(i + c * SMALL, piv + c * SMALL);
                }
            }
            let inv = 1.0 / diag;
            for v in &mut a[ci + i + 1..ci + n] {
                *v *= inv;
            }
            // Columns k > i lie after column i: split the buffer there.
            let (head, tail) = a.split_at_mut(ci + SMALL);
            let li = &head[ci + i + 1..ci + n];
            for col in tail.chunks_exact_mut(SMALL).take(n - i - 1) {
                let p = -col[i];
                for (y, &l) in col[i + 1..n].iter_mut().zip(li) {
                    *y += p * l;
                }
            }
        }
    }

    /// Solves `A x = b` in place from the factors; false (and `b` unspecified) when a
    /// pivot is zero.
    pub(crate) fn solve(&self, b: &mut [f64]) -> bool {
        let n = self.n;
        debug_assert_eq!(b.len(), n);
        let a = &self.a;
        for i in 0..n {
            let p = self.swap[i];
            if p != i {
                b.swap(i, p);
            }
        }
        for i in 0..n.saturating_sub(1) {
            let ci = i * SMALL;
            let coeff = -b[i];
            let (_, below) = b.split_at_mut(i + 1);
            for (y, &l) in below.iter_mut().zip(&a[ci + i + 1..ci + n]) {
                *y += coeff * l;
            }
        }
        for i in (0..n).rev() {
            let ci = i * SMALL;
            let diag = a[i + ci];
            if diag == 0.0 {
                return false;
            }
            let coeff = b[i] / diag;
            b[i] = coeff;
            for (y, &u) in b[..i].iter_mut().zip(&a[ci..ci + i]) {
                *y += -coeff * u;
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    fn xorshift(s: &mut u64) -> f64 {
        *s ^= *s << 13;
        *s ^= *s >> 7;
        *s ^= *s << 17;
        (*s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }

    fn ours(m: &DMatrix<f64>, b: &DVector<f64>) -> Option<Vec<f64>> {
        let n = m.nrows();
        let mut lu = SmallLu::zeros(n).unwrap();
        for c in 0..n {
            for r in 0..n {
                lu.set(r, c, m[(r, c)]);
            }
        }
        lu.factor();
        let mut x: Vec<f64> = b.iter().copied().collect();
        lu.solve(&mut x).then_some(x)
    }

    #[test]
    fn bitwise_equal_to_nalgebra_on_random_and_structured_systems() {
        let mut s = 0x9e37_79b9_7f4a_7c15_u64;
        for n in 1..=SMALL {
            for trial in 0..40 {
                let mut m = DMatrix::from_fn(n, n, |_, _| xorshift(&mut s));
                if trial % 4 == 1 {
                    // sparse, with exact ties of magnitude (0/±1 columns as in D_Gamma)
                    for v in m.iter_mut() {
                        *v = (*v * 3.0).round().clamp(-1.0, 1.0);
                    }
                    for i in 0..n {
                        m[(i, i)] += 2.0;
                    }
                }
                if trial % 4 == 2 {
                    // badly scaled rows and columns
                    for i in 0..n {
                        let f = 10f64.powi((i as i32 % 7) - 3);
                        m.row_mut(i).scale_mut(f);
                        m.column_mut((i * 5) % n).scale_mut(1.0 / f);
                    }
                }
                if trial % 4 == 3 {
                    // strictly diagonally dominant: well conditioned, checked by its residual
                    for i in 0..n {
                        m[(i, i)] += n as f64 * m[(i, i)].signum();
                    }
                }
                let b = DVector::from_fn(n, |_, _| xorshift(&mut s));
                let expected = m.clone().lu().solve(&b).map(|v| v.as_slice().to_vec());
                let got = ours(&m, &b);
                match (expected, got) {
                    (Some(e), Some(g)) => {
                        for (x, y) in e.iter().zip(&g) {
                            assert_eq!(x.to_bits(), y.to_bits(), "n = {n}, trial {trial}");
                        }
                        if trial % 4 == 3 {
                            let r = &m * DVector::from_column_slice(&g) - &b;
                            assert!(r.amax() < 1e-12 * n as f64, "residual {r}");
                        }
                    }
                    (None, None) => {}
                    (e, g) => panic!("n = {n}: nalgebra {e:?}, small {g:?}"),
                }
            }
        }
    }

    #[test]
    fn singular_matrices_fail_like_nalgebra() {
        // a zero column, a repeated row, the zero matrix
        let mut m = DMatrix::from_fn(5, 5, |r, c| (r * 5 + c) as f64 + 1.0 / (1.0 + c as f64));
        m.column_mut(2).fill(0.0);
        let b = DVector::from_element(5, 1.0);
        assert!(m.clone().lu().solve(&b).is_none());
        assert!(ours(&m, &b).is_none());
        let z = DMatrix::zeros(4, 4);
        assert!(ours(&z, &DVector::from_element(4, 1.0)).is_none());
        assert!(SmallLu::zeros(SMALL + 1).is_none());
        let mut lu = SmallLu::zeros(0).unwrap();
        lu.factor();
        assert!(lu.solve(&mut []));
    }

    #[test]
    fn non_finite_entries_propagate_as_in_nalgebra() {
        let mut m = DMatrix::identity(3, 3);
        m[(1, 1)] = f64::NAN;
        let b = DVector::from_element(3, 1.0);
        let e = m.clone().lu().solve(&b).unwrap();
        let g = ours(&m, &b).unwrap();
        for (x, y) in e.iter().zip(&g) {
            assert_eq!(x.is_nan(), y.is_nan());
            if !x.is_nan() {
                assert_eq!(x.to_bits(), y.to_bits());
            }
        }
    }
}
