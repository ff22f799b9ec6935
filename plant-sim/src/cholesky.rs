//! In-place Cholesky factorisation and solve, so forward dynamics allocates nothing.

use nalgebra::DMatrix;

/// The matrix handed to the solver was not symmetric positive definite.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("inertia matrix is not positive definite (pivot {pivot})")]
pub struct NotPositiveDefinite {
    /// The failing pivot index.
    pub pivot: usize,
}

/// Overwrites the lower triangle of `a` with L, where a = L Lᵀ, then solves a y = b for y
/// in place of `b`. `a` must be symmetric; only its lower triangle is read.
pub fn cholesky_solve_in_place(
    a: &mut DMatrix<f64>,
    b: &mut [f64],
) -> Result<(), NotPositiveDefinite> {
    let n = a.nrows();
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        if d <= 0.0 || !d.is_finite() {
            return Err(NotPositiveDefinite { pivot: j });
        }
        let d = d.sqrt();
        a[(j, j)] = d;
        for i in (j + 1)..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s / d;
        }
    }
    // forward: L z = b
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= a[(i, k)] * b[k];
        }
        b[i] = s / a[(i, i)];
    }
    // back: Lᵀ y = z
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in (i + 1)..n {
            s -= a[(k, i)] * b[k];
        }
        b[i] = s / a[(i, i)];
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_against_nalgebra() {
        let m = DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0]);
        let b = [1.0, -2.0, 0.5];
        let expect = m
            .clone()
            .cholesky()
            .unwrap()
            .solve(&nalgebra::DVector::from_column_slice(&b));
        let mut a = m.clone();
        let mut y = b;
        cholesky_solve_in_place(&mut a, &mut y).unwrap();
        for i in 0..3 {
            assert!((y[i] - expect[i]).abs() < 1e-14);
        }
        let mut bad = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert_eq!(
            cholesky_solve_in_place(&mut bad, &mut [1.0, 1.0]),
            Err(NotPositiveDefinite { pivot: 1 })
        );
    }
}
