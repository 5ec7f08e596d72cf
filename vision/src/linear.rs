//! Small dense linear systems, for the least-squares fits (the conic of
//! `trajectory`, the run model of `waggle`).

/// Solves `m · x = v` by Gaussian elimination with partial pivoting; `None` when
/// `m` is singular (a pivot under 1e-12).
pub fn solve<const N: usize>(mut m: [[f64; N]; N], mut v: [f64; N]) -> Option<[f64; N]> {
    for col in 0..N {
        let pivot = (col..N).max_by(|&a, &b| m[a][col].abs().total_cmp(&m[b][col].abs()))?;
        if m[pivot][col].abs() < 1e-12 {
            return None;
        }
        m.swap(col, pivot);
        v.swap(col, pivot);
        let pivot_row = m[col];
        for row in col + 1..N {
            let k = m[row][col] / pivot_row[col];
            for (a, b) in m[row][col..].iter_mut().zip(&pivot_row[col..]) {
                *a -= k * b;
            }
            v[row] -= k * v[col];
        }
    }
    let mut x = [0.0; N];
    for row in (0..N).rev() {
        let s: f64 = (row + 1..N).map(|j| m[row][j] * x[j]).sum();
        x[row] = (v[row] - s) / m[row][row];
    }
    Some(x)
}

/// Least squares of `M` quantities on the same `N` terms: each of `rows` is a
/// row of the terms and the `M` values it should give. The normal equations
/// are built once and solved per quantity; `None` if they are singular.
pub fn least_squares<const N: usize, const M: usize>(
    rows: impl IntoIterator<Item = ([f64; N], [f64; M])>,
) -> Option<[[f64; N]; M]> {
    let mut ata = [[0.0f64; N]; N];
    let mut atb = [[0.0f64; N]; M];
    for (row, values) in rows {
        for r in 0..N {
            for c in 0..N {
                ata[r][c] += row[r] * row[c];
            }
            for (m, v) in values.iter().enumerate() {
                atb[m][r] += row[r] * v;
            }
        }
    }
    let mut out = [[0.0; N]; M];
    for (x, b) in out.iter_mut().zip(atb) {
        *x = solve(ata, b)?;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_a_line_and_a_parabola_at_once() {
        let rows = (0..5).map(|k| {
            let t = f64::from(k);
            ([1.0, t, t * t], [2.0 + 3.0 * t, 1.0 - t * t])
        });
        let [line, parabola] = least_squares(rows).unwrap();
        for (got, want) in line
            .iter()
            .chain(&parabola)
            .zip([2.0, 3.0, 0.0, 1.0, 0.0, -1.0])
        {
            assert!((got - want).abs() < 1e-9, "{line:?} {parabola:?}");
        }
        assert_eq!(least_squares([([1.0, 1.0], [1.0])]), None);
    }

    #[test]
    fn solves_a_system_that_needs_pivoting_and_refuses_a_singular_one() {
        // A zero first pivot: only row swapping solves it.
        let x = solve(
            [[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [2.0, 0.0, 3.0]],
            [7.0, 3.0, 11.0],
        )
        .unwrap();
        for (got, want) in x.iter().zip([1.0, 2.0, 3.0]) {
            assert!((got - want).abs() < 1e-12, "{x:?}");
        }
        assert_eq!(solve([[1.0, 2.0], [2.0, 4.0]], [1.0, 2.0]), None);
    }
}
