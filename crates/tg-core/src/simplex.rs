//! A dense two-phase primal simplex for the small LPs of [`crate::lp`], whose answers
//! are certified from the original data before they are returned.
//!
//! The grasp LPs have 6 equality rows (one more per capped contact) and a few dozen
//! columns. clarabel's interior point spends about 17 us per iteration on them, nearly
//! all of it per-call and per-column overhead of its sparse machinery (perf of
//! `examples/lp_profile.rs`: the sparse LDL factor and solve of a 40 x 40 KKT system
//! are half of it), and needs about 10 iterations. A dense tableau of 6 rows pivots in
//! well under a microsecond.
//!
//! The tableau only *chooses* a basis. The vertex is then solved again from the
//! original columns (LU with partial pivoting), together with its multipliers, and it
//! is returned only when it is primal feasible and every reduced cost is nonnegative:
//! by weak duality that is a proof of optimality, up to [`CERT_TOL`]. An infeasible
//! problem is returned as such only with a Farkas certificate (the phase-I
//! multipliers, checked the same way, with a margin). Everything else (unbounded,
//! pivot limit, a singular basis, a certificate that fails) is
//! [`Answer::Uncertified`], and the caller hands the problem to clarabel.

/// A pivot element must exceed this (the LPs' entries are of order 1).
const PIVOT_TOL: f64 = 1e-11;
/// A reduced cost below minus this lets its column enter.
const COST_TOL: f64 = 1e-11;
/// Relative tolerance of the certificates (clarabel runs with 1e-9 too).
pub(crate) const CERT_TOL: f64 = 1e-9;
/// A phase-I optimum above this (relative to the right-hand side) is infeasibility;
/// between [`CERT_TOL`] and this the problem is too close to call here.
const INFEASIBLE_MARGIN: f64 = 1e-7;
/// Degenerate pivots in a row before Bland's rule (which cannot cycle) takes over.
const STALL_PIVOTS: u32 = 12;

/// The outcome of [`solve`].
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Answer {
    /// A certified optimal vertex `x` (every entry >= 0).
    Optimal {
        /// The solution, one entry per column.
        x: Vec<f64>,
        /// Pivots of both phases.
        pivots: u32,
    },
    /// Certified infeasible: no `x >= 0` satisfies `A x = b`.
    Infeasible {
        /// Pivots of phase I.
        pivots: u32,
    },
    /// Not decided here (unbounded, degenerate beyond the pivot limit, or a
    /// certificate that failed): solve it another way.
    Uncertified {
        /// Pivots spent.
        pivots: u32,
    },
}

/// Minimises `c^T x` subject to `A x = b`, `x >= 0`, for a dense `A` of `rows` rows
/// stored column by column (`a[j * rows + r]`), one column per entry of `c`.
pub(crate) fn solve(a: &[f64], rows: usize, b: &[f64], c: &[f64]) -> Answer {
    let cols = c.len();
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    if rows == 0 || a.len() != rows * cols || b.len() != rows || !finite(a) || !finite(b) {
        return Answer::Uncertified { pivots: 0 };
    }
    if !finite(c) {
        return Answer::Uncertified { pivots: 0 };
    }
    let mut t = Tableau::new(a, rows, b, c);
    let b_scale = 1.0 + t.b.iter().fold(0.0f64, |m, x| m.max(x.abs()));

    // Phase I: drive the artificials out.
    if t.run(t.rows).is_err() {
        return Answer::Uncertified { pivots: t.pivots };
    }
    let phase_one = -t.at(t.rows, t.rhs());
    if phase_one > INFEASIBLE_MARGIN * b_scale {
        return match t.farkas() {
            Some(true) => Answer::Infeasible { pivots: t.pivots },
            _ => Answer::Uncertified { pivots: t.pivots },
        };
    }
    if phase_one > CERT_TOL * b_scale {
        return Answer::Uncertified { pivots: t.pivots };
    }
    t.drive_out_artificials();

    // Phase II on the true costs.
    if t.run(t.rows + 1).is_err() {
        return Answer::Uncertified { pivots: t.pivots };
    }
    match t.certified_vertex() {
        Some(x) => Answer::Optimal {
            x,
            pivots: t.pivots,
        },
        None => Answer::Uncertified { pivots: t.pivots },
    }
}

/// Why a phase stopped without an optimum.
#[derive(Debug)]
enum Stop {
    /// An entering column with no positive entry.
    Unbounded,
    /// The pivot limit.
    PivotLimit,
}

/// The simplex tableau: `rows` constraint rows over the structural columns, one
/// artificial per row and the right-hand side, then the phase-I and phase-II
/// reduced-cost rows (their right-hand side is minus the objective).
struct Tableau<'a> {
    /// Original columns, as given (`a[j * rows + r]`).
    a: &'a [f64],
    /// Sign of each row (rows with a negative right-hand side are negated).
    sign: Vec<f64>,
    /// Sign-normalised right-hand side (>= 0).
    b: Vec<f64>,
    /// Costs of the structural columns.
    c: &'a [f64],
    rows: usize,
    cols: usize,
    /// Row-major, `(rows + 2) x width`.
    t: Vec<f64>,
    width: usize,
    /// Basic column of each row (`>= cols`: an artificial).
    basis: Vec<usize>,
    pivots: u32,
}

impl<'a> Tableau<'a> {
    fn new(a: &'a [f64], rows: usize, b: &[f64], c: &'a [f64]) -> Self {
        let cols = c.len();
        let width = cols + rows + 1;
        let sign: Vec<f64> = b
            .iter()
            .map(|&x| if x < 0.0 { -1.0 } else { 1.0 })
            .collect();
        let bs: Vec<f64> = b.iter().zip(&sign).map(|(x, s)| x * s).collect();
        let mut t = vec![0.0; (rows + 2) * width];
        for r in 0..rows {
            for j in 0..cols {
                t[r * width + j] = sign[r] * a[j * rows + r];
            }
            t[r * width + cols + r] = 1.0;
            t[r * width + width - 1] = bs[r];
        }
        // Phase-I costs: 1 on every artificial, all basic at the start.
        for j in 0..cols {
            let s: f64 = (0..rows).map(|r| t[r * width + j]).sum();
            t[rows * width + j] = -s;
        }
        t[rows * width + width - 1] = -bs.iter().sum::<f64>();
        t[(rows + 1) * width..(rows + 1) * width + cols].copy_from_slice(c);
        Self {
            a,
            sign,
            b: bs,
            c,
            rows,
            cols,
            t,
            width,
            basis: (cols..cols + rows).collect(),
            pivots: 0,
        }
    }

    fn rhs(&self) -> usize {
        self.width - 1
    }

    fn at(&self, r: usize, j: usize) -> f64 {
        self.t[r * self.width + j]
    }

    /// Pivots on `(pr, pc)`: column `pc` enters, the basic column of row `pr` leaves.
    fn pivot(&mut self, pr: usize, pc: usize) {
        let w = self.width;
        let p = self.t[pr * w + pc];
        let (before, rest) = self.t.split_at_mut(pr * w);
        let (prow, after) = rest.split_at_mut(w);
        for x in prow.iter_mut() {
            *x /= p;
        }
        prow[pc] = 1.0;
        for row in before.chunks_exact_mut(w).chain(after.chunks_exact_mut(w)) {
            let f = row[pc];
            if f != 0.0 {
                for (x, &y) in row.iter_mut().zip(prow.iter()) {
                    *x -= f * y;
                }
                row[pc] = 0.0;
            }
        }
        self.basis[pr] = pc;
        self.pivots += 1;
    }

    /// Pivots on the cost row `cost` until no structural column can enter. Dantzig's
    /// rule (most negative reduced cost, largest pivot among tied ratios), Bland's after
    /// a run of degenerate pivots.
    fn run(&mut self, cost: usize) -> Result<(), Stop> {
        let limit = self.pivots + 50 * (self.rows + self.cols) as u32;
        let phase_two = cost > self.rows;
        let mut stalled = 0;
        loop {
            if self.pivots >= limit {
                return Err(Stop::PivotLimit);
            }
            let bland = stalled >= STALL_PIVOTS;
            let mut enter = None;
            let mut best = -COST_TOL;
            for j in 0..self.cols {
                let d = self.at(cost, j);
                if d < best {
                    enter = Some(j);
                    if bland {
                        break;
                    }
                    best = d;
                }
            }
            let Some(pc) = enter else {
                return Ok(());
            };
            let rhs = self.rhs();
            let mut leave: Option<(usize, f64, f64)> = None;
            for r in 0..self.rows {
                let e = self.at(r, pc);
                // In phase II a basic artificial sits on a redundant row, whose entries
                // are round-off: it is never the pivot (the certificate checks it
                // stays at zero).
                if e <= PIVOT_TOL || (phase_two && self.basis[r] >= self.cols) {
                    continue;
                }
                let ratio = self.at(r, rhs).max(0.0) / e;
                let better = match leave {
                    None => true,
                    Some((lr, lratio, le)) => {
                        if ratio < lratio - 1e-12 * (1.0 + lratio) {
                            true
                        } else if ratio <= lratio + 1e-12 * (1.0 + lratio) {
                            if bland {
                                self.basis[r] < self.basis[lr]
                            } else {
                                e > le
                            }
                        } else {
                            false
                        }
                    }
                };
                if better {
                    leave = Some((r, ratio, e));
                }
            }
            let Some((pr, ratio, _)) = leave else {
                return Err(Stop::Unbounded);
            };
            stalled = if ratio <= 0.0 { stalled + 1 } else { 0 };
            self.pivot(pr, pc);
        }
    }

    /// After phase I, replaces every basic artificial (at level zero) by a structural
    /// column where one has a usable entry in its row; rows without one are redundant
    /// and keep their artificial, which can never leave zero.
    fn drive_out_artificials(&mut self) {
        for r in 0..self.rows {
            if self.basis[r] < self.cols {
                continue;
            }
            let (mut best, mut col) = (1e-9, None);
            for j in 0..self.cols {
                let e = self.at(r, j).abs();
                if e > best && !self.basis.contains(&j) {
                    best = e;
                    col = Some(j);
                }
            }
            if let Some(j) = col {
                self.pivot(r, j);
            }
        }
    }

    /// Sign-normalised entry `(r, j)` of the original matrix with the artificials.
    fn column_entry(&self, r: usize, j: usize) -> f64 {
        if j < self.cols {
            self.sign[r] * self.a[j * self.rows + r]
        } else if j - self.cols == r {
            1.0
        } else {
            0.0
        }
    }

    /// The current basis matrix, from the original data, row-major.
    fn basis_matrix(&self) -> Vec<f64> {
        let n = self.rows;
        let mut m = vec![0.0; n * n];
        for r in 0..n {
            for (k, &j) in self.basis.iter().enumerate() {
                m[r * n + k] = self.column_entry(r, j);
            }
        }
        m
    }

    /// `A_j^T y` over the sign-normalised rows, and the sum of the magnitudes of its
    /// terms (the scale its round-off is relative to).
    fn column_dot(&self, j: usize, y: &[f64]) -> (f64, f64) {
        let col = &self.a[j * self.rows..(j + 1) * self.rows];
        col.iter()
            .zip(&self.sign)
            .zip(y)
            .fold((0.0, 0.0), |(s, m), ((&a, &sg), &yr)| {
                let term = a * sg * yr;
                (s + term, m + term.abs())
            })
    }

    /// The basic solution and its multipliers, solved again from the original data and
    /// returned only if it is certified optimal.
    fn certified_vertex(&self) -> Option<Vec<f64>> {
        let n = self.rows;
        let lu = Lu::new(self.basis_matrix(), n)?;
        let x_b = lu.solve(&self.b);
        let c_b: Vec<f64> = self
            .basis
            .iter()
            .map(|&j| self.c.get(j).copied().unwrap_or(0.0))
            .collect();
        let y = lu.solve_transposed(&c_b);
        let x_scale = 1.0 + x_b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let mut x = vec![0.0; self.cols];
        for (&j, &v) in self.basis.iter().zip(&x_b) {
            if j >= self.cols {
                // A redundant row's artificial must stay at zero.
                if v.abs() > CERT_TOL * x_scale {
                    return None;
                }
            } else if v < -CERT_TOL * x_scale {
                return None;
            } else {
                x[j] = v.max(0.0);
            }
        }
        for j in 0..self.cols {
            if self.basis.contains(&j) {
                continue;
            }
            let (dot, size) = self.column_dot(j, &y);
            let reduced = self.c[j] - dot;
            if reduced < -CERT_TOL * (1.0 + self.c[j].abs() + size) {
                return None;
            }
        }
        Some(x)
    }

    /// Whether phase I's multipliers prove `A x = b, x >= 0` infeasible: `y` with
    /// `A^T y <= 0` and `b^T y > 0` (Farkas); `None` for a singular basis.
    fn farkas(&self) -> Option<bool> {
        let n = self.rows;
        let lu = Lu::new(self.basis_matrix(), n)?;
        let ones: Vec<f64> = self
            .basis
            .iter()
            .map(|&j| if j >= self.cols { 1.0 } else { 0.0 })
            .collect();
        let y = lu.solve_transposed(&ones);
        let y_scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let b_scale = 1.0 + self.b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let by: f64 = self.b.iter().zip(&y).map(|(b, y)| b * y).sum();
        if by.is_nan() || by <= INFEASIBLE_MARGIN * b_scale * y_scale.max(1.0) {
            return Some(false);
        }
        for j in 0..self.cols {
            let (dot, size) = self.column_dot(j, &y);
            if dot > CERT_TOL * size.max(y_scale) {
                return Some(false);
            }
        }
        Some(true)
    }
}

/// LU factorisation with partial pivoting of a small dense square matrix.
struct Lu {
    /// Row-major; L below the diagonal (unit diagonal), U on and above it.
    m: Vec<f64>,
    /// Row `k` of the factors is row `perm[k]` of the matrix.
    perm: Vec<usize>,
    n: usize,
}

impl Lu {
    /// `None` when a pivot is negligible against the matrix's largest entry.
    fn new(mut m: Vec<f64>, n: usize) -> Option<Self> {
        let big = m.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        if big.is_nan() || big <= 0.0 || !big.is_finite() {
            return None;
        }
        let mut perm: Vec<usize> = (0..n).collect();
        for k in 0..n {
            let (p, pv) = (k..n).fold((k, 0.0f64), |(p, v), r| {
                let x = m[r * n + k].abs();
                if x > v { (r, x) } else { (p, v) }
            });
            if pv <= 1e-12 * big {
                return None;
            }
            if p != k {
                for c in 0..n {
                    m.swap(k * n + c, p * n + c);
                }
                perm.swap(k, p);
            }
            let d = m[k * n + k];
            for r in k + 1..n {
                let f = m[r * n + k] / d;
                m[r * n + k] = f;
                if f != 0.0 {
                    for c in k + 1..n {
                        m[r * n + c] -= f * m[k * n + c];
                    }
                }
            }
        }
        Some(Self { m, perm, n })
    }

    /// Solves `M x = b`.
    fn solve(&self, b: &[f64]) -> Vec<f64> {
        let n = self.n;
        let mut x: Vec<f64> = self.perm.iter().map(|&p| b[p]).collect();
        for r in 0..n {
            let s: f64 = (0..r).map(|c| self.m[r * n + c] * x[c]).sum();
            x[r] -= s;
        }
        for r in (0..n).rev() {
            let s: f64 = (r + 1..n).map(|c| self.m[r * n + c] * x[c]).sum();
            x[r] = (x[r] - s) / self.m[r * n + r];
        }
        x
    }

    /// Solves `M^T y = c`.
    fn solve_transposed(&self, c: &[f64]) -> Vec<f64> {
        let n = self.n;
        // M = P^T L U, so M^T y = U^T L^T P y = c.
        let mut z = c.to_vec();
        for r in 0..n {
            let s: f64 = (0..r).map(|k| self.m[k * n + r] * z[k]).sum();
            z[r] = (z[r] - s) / self.m[r * n + r];
        }
        for r in (0..n).rev() {
            let s: f64 = (r + 1..n).map(|k| self.m[k * n + r] * z[k]).sum();
            z[r] -= s;
        }
        let mut y = vec![0.0; n];
        for (k, &p) in self.perm.iter().enumerate() {
            y[p] = z[k];
        }
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Column-major storage of a row-major literal.
    fn columns(rows: &[&[f64]]) -> Vec<f64> {
        let cols = rows[0].len();
        (0..cols)
            .flat_map(|j| rows.iter().map(move |r| r[j]))
            .collect()
    }

    fn optimum(a: &[&[f64]], b: &[f64], c: &[f64]) -> (Vec<f64>, f64) {
        match solve(&columns(a), a.len(), b, c) {
            Answer::Optimal { x, .. } => {
                let v = x.iter().zip(c).map(|(x, c)| x * c).sum();
                (x, v)
            }
            other => panic!("not optimal: {other:?}"),
        }
    }

    #[test]
    fn a_textbook_lp() {
        // min -3x - 5y, x <= 4, 2y <= 12, 3x + 2y <= 18 (slacks s1..s3): x = 2, y = 6.
        let (x, v) = optimum(
            &[
                &[1.0, 0.0, 1.0, 0.0, 0.0],
                &[0.0, 2.0, 0.0, 1.0, 0.0],
                &[3.0, 2.0, 0.0, 0.0, 1.0],
            ],
            &[4.0, 12.0, 18.0],
            &[-3.0, -5.0, 0.0, 0.0, 0.0],
        );
        assert!((v + 36.0).abs() < 1e-12);
        assert!((x[0] - 2.0).abs() < 1e-12 && (x[1] - 6.0).abs() < 1e-12);
    }

    #[test]
    fn negative_right_hand_sides_and_redundant_rows() {
        // x + y = -(-2) written as -x - y = -2, twice (a redundant row), min x + 2y.
        let (x, v) = optimum(
            &[&[-1.0, -1.0], &[-1.0, -1.0], &[2.0, 2.0]],
            &[-2.0, -2.0, 4.0],
            &[1.0, 2.0],
        );
        assert!((v - 2.0).abs() < 1e-12, "{v}");
        assert!((x[0] - 2.0).abs() < 1e-12 && x[1].abs() < 1e-12);
    }

    #[test]
    fn infeasible_is_certified() {
        // x + y = 1 and x + y = 2.
        let a = columns(&[&[1.0, 1.0], &[1.0, 1.0]]);
        assert!(matches!(
            solve(&a, 2, &[1.0, 2.0], &[1.0, 1.0]),
            Answer::Infeasible { .. }
        ));
        // x - y = 1 with x, y >= 0 is feasible, -x = 1 is not.
        let a = columns(&[&[-1.0]]);
        assert!(matches!(
            solve(&a, 1, &[1.0], &[1.0]),
            Answer::Infeasible { .. }
        ));
    }

    #[test]
    fn unbounded_and_bad_input_are_left_to_the_caller() {
        // min -x s.t. x - y = 0: unbounded.
        let a = columns(&[&[1.0, -1.0]]);
        assert!(matches!(
            solve(&a, 1, &[0.0], &[-1.0, 0.0]),
            Answer::Uncertified { .. }
        ));
        assert!(matches!(
            solve(&a, 1, &[f64::NAN], &[-1.0, 0.0]),
            Answer::Uncertified { pivots: 0 }
        ));
        assert!(matches!(
            solve(&a[..1], 1, &[0.0], &[-1.0, 0.0]),
            Answer::Uncertified { pivots: 0 }
        ));
    }

    #[test]
    fn a_degenerate_cycling_example_terminates() {
        // Beale's example, which cycles under Dantzig's rule without anti-cycling;
        // optimum -1/20 at x1 = 1/25, x3 = 1.
        let (_, v) = optimum(
            &[
                &[0.25, -60.0, -0.04, 9.0, 1.0, 0.0, 0.0],
                &[0.5, -90.0, -0.02, 3.0, 0.0, 1.0, 0.0],
                &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            ],
            &[0.0, 0.0, 1.0],
            &[-0.75, 150.0, -0.02, 6.0, 0.0, 0.0, 0.0],
        );
        assert!((v + 0.05).abs() < 1e-12, "{v}");
    }

    #[test]
    fn lu_solves_both_ways() {
        let m = vec![0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 3.0, 0.0, 1.0];
        let lu = Lu::new(m.clone(), 3).unwrap();
        let x = lu.solve(&[1.0, 2.0, 3.0]);
        for r in 0..3 {
            let s: f64 = (0..3).map(|c| m[r * 3 + c] * x[c]).sum();
            assert!((s - [1.0, 2.0, 3.0][r]).abs() < 1e-12);
        }
        let y = lu.solve_transposed(&[1.0, 2.0, 3.0]);
        for c in 0..3 {
            let s: f64 = (0..3).map(|r| m[r * 3 + c] * y[r]).sum();
            assert!((s - [1.0, 2.0, 3.0][c]).abs() < 1e-12);
        }
        assert!(Lu::new(vec![1.0, 2.0, 2.0, 4.0], 2).is_none());
    }

    proptest! {
        /// On random bounded feasible LPs (a box and random equalities through a known
        /// point) the certified optimum is no worse than any feasible point we know, and
        /// satisfies the constraints.
        #[test]
        fn random_lps_are_solved_and_feasible(
            seed_a in proptest::collection::vec(-1.0f64..1.0, 12),
            point in proptest::collection::vec(0.0f64..1.0, 4),
            cost in proptest::collection::vec(-1.0f64..1.0, 4),
        ) {
            // Rows: 3 equalities A x = A p, then x_j + s_j = 1 (box); columns x (4), s (4).
            let rows = 7;
            let mut a = vec![0.0; rows * 8];
            let mut b = vec![0.0; rows];
            for r in 0..3 {
                for j in 0..4 {
                    a[j * rows + r] = seed_a[r * 4 + j];
                    b[r] += seed_a[r * 4 + j] * point[j];
                }
            }
            for j in 0..4 {
                a[j * rows + 3 + j] = 1.0;
                a[(4 + j) * rows + 3 + j] = 1.0;
                b[3 + j] = 1.0;
            }
            let mut c = cost.clone();
            c.extend([0.0; 4]);
            match solve(&a, rows, &b, &c) {
                Answer::Optimal { x, .. } => {
                    let v: f64 = x.iter().zip(&c).map(|(x, c)| x * c).sum();
                    let known: f64 = point.iter().zip(&cost).map(|(x, c)| x * c).sum();
                    prop_assert!(v <= known + 1e-9);
                    for r in 0..rows {
                        let s: f64 = (0..8).map(|j| a[j * rows + r] * x[j]).sum();
                        prop_assert!((s - b[r]).abs() < 1e-9);
                    }
                    prop_assert!(x.iter().all(|&v| v >= 0.0));
                }
                other => prop_assert!(false, "{other:?}"),
            }
        }
    }
}
