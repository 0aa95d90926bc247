//! Gauss–Newton and Levenberg–Marquardt on a [`FactorGraph`] ([JAM16] eq. 7–16), with a
//! sparse (envelope) Cholesky solve of the normal equations `H Δx = −b` (eq. 15).
//!
//! Why our own solver: `tiny-solver` 0.18 depends on nalgebra 0.34 (we use 0.35), faer 0.23
//! and num-dual, i.e. a second nalgebra and a second linear-algebra stack in a build that
//! must stay quick on 2 cores; `factrs` likewise brings its own Lie-group and faer-based
//! types (its nalgebra pin was not checked further). The
//! problem needs only binary factors on three manifolds. The linear solver exploits the
//! sparsity of eq. 14: variables are ordered as added (poses along the trajectory, then
//! planes), the lower triangle of `H` is stored row by row from its first non-zero column
//! (the envelope, computed from the factor structure), and the Cholesky factor has the same
//! envelope. Odometry chains give a band of two pose blocks, planes dense last rows, so a
//! solve costs O(n · (band² + planes · dim)) instead of O(n³).
//!
//! Jacobians are central differences on the tangent space of each variable (the paper also
//! differentiates numerically, §5). The stopping rule is the paper's: stop when the cost
//! changes by less than `tolerance · cost` between iterations, at most `max_iterations`.
//!
//! [`LinearSolver::Pcg`] replaces the Cholesky solve by the paper's linear solver, g2o's
//! `LinearSolverPCG`: conjugate gradients preconditioned by the inverse diagonal blocks of
//! `H` (one block per variable), started from `Δx = 0`, stopped when `rᵀM⁻¹r` falls below
//! `1e-6` of its start or after `dim(H)` iterations (g2o's defaults). Each Gauss–Newton step
//! is then inexact along the badly conditioned directions of `H`, which the experiment uses to
//! explain the paper's iteration counts. Factors with a robust [`super::graph::Kernel`] are
//! weighed by `ρ'(‖r‖²)` (IRLS, as g2o does).

use std::time::{Duration, Instant};

use nalgebra::{Cholesky, DMatrix, DVector};
use thiserror::Error;

use super::graph::{FactorGraph, Variable};

/// Step of the central-difference Jacobians.
const JACOBIAN_STEP: f64 = 1e-6;
/// Largest number of rejected Levenberg–Marquardt steps in one iteration.
const MAX_REJECTIONS: usize = 12;

/// The optimisation algorithm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Algorithm {
    /// Undamped Gauss–Newton, every step accepted (the paper's choice).
    GaussNewton,
    /// Levenberg–Marquardt with Marquardt's diagonal damping `H + λ diag(H)`.
    LevenbergMarquardt,
}

/// How the normal equations `H Δx = −b` are solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LinearSolver {
    /// Exact: sparse envelope Cholesky.
    #[default]
    Cholesky,
    /// Inexact: block-Jacobi preconditioned conjugate gradients with g2o's stopping rule
    /// (the linear solver of [JAM16] §6), at most `max_iterations` CG iterations per solve
    /// (`None`: `dim(H)`, g2o's default).
    Pcg {
        /// Cap on the CG iterations of one solve.
        max_iterations: Option<usize>,
    },
}

/// Relative tolerance of [`LinearSolver::Pcg`] on `rᵀM⁻¹r` (g2o's default).
const PCG_TOLERANCE: f64 = 1e-6;

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverOptions {
    /// Which algorithm.
    pub algorithm: Algorithm,
    /// Which linear solver.
    pub linear_solver: LinearSolver,
    /// Iteration limit ([JAM16] §6: 100).
    pub max_iterations: usize,
    /// Relative cost change that counts as converged ([JAM16] §6: 1e-6).
    pub tolerance: f64,
    /// Initial damping λ of Levenberg–Marquardt.
    pub initial_lambda: f64,
}

impl Default for SolverOptions {
    fn default() -> Self {
        Self {
            algorithm: Algorithm::GaussNewton,
            linear_solver: LinearSolver::Cholesky,
            max_iterations: 100,
            tolerance: 1e-6,
            initial_lambda: 1e-4,
        }
    }
}

/// What an optimisation did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveReport {
    /// Iterations (accepted steps) taken.
    pub iterations: usize,
    /// Cost `Σ eᵀΩe` before.
    pub initial_cost: f64,
    /// Cost after.
    pub final_cost: f64,
    /// Whether the relative cost change fell below the tolerance.
    pub converged: bool,
    /// Conjugate-gradient iterations of all linear solves ([`LinearSolver::Pcg`]; 0 for
    /// Cholesky).
    pub linear_iterations: usize,
    /// Wall time of the optimisation.
    pub elapsed: Duration,
}

/// Errors of the solver.
#[derive(Debug, Error, PartialEq)]
pub enum SolverError {
    /// The normal equations are singular (e.g. an unobserved, unfixed variable).
    #[error(
        "normal equations not positive definite at row {row} of {dim} (unconstrained variable?)"
    )]
    NotPositiveDefinite {
        /// Row of `H` where the factorisation failed.
        row: usize,
        /// Size of `H`.
        dim: usize,
    },
    /// The graph has no free variable.
    #[error("the factor graph has no free variable to optimise")]
    NothingToOptimise,
}

/// Lower triangle of a symmetric matrix stored from each row's first non-zero column.
#[derive(Debug, Clone)]
struct Envelope {
    first: Vec<usize>,
    rows: Vec<Vec<f64>>,
}

impl Envelope {
    fn zeros(first: Vec<usize>) -> Self {
        let rows = first
            .iter()
            .enumerate()
            .map(|(i, &f)| vec![0.0; i + 1 - f])
            .collect();
        Self { first, rows }
    }

    fn dim(&self) -> usize {
        self.rows.len()
    }

    /// Adds `value` at `(i, j)`, `j ≤ i`, inside the envelope (guaranteed by construction).
    fn add(&mut self, i: usize, j: usize, value: f64) {
        let first = self.first.get(i).copied().unwrap_or(usize::MAX);
        if let (Some(row), Some(k)) = (self.rows.get_mut(i), j.checked_sub(first))
            && let Some(entry) = row.get_mut(k)
        {
            *entry += value;
        }
    }

    /// Entry `(i, j)` of the symmetric matrix (zero outside the envelope).
    fn get(&self, i: usize, j: usize) -> f64 {
        let (i, j) = if j > i { (j, i) } else { (i, j) };
        let first = self.first.get(i).copied().unwrap_or(usize::MAX);
        j.checked_sub(first)
            .and_then(|k| self.rows.get(i)?.get(k))
            .copied()
            .unwrap_or(0.0)
    }

    /// The product `H x` of the symmetric matrix with `x`.
    fn multiply(&self, x: &DVector<f64>) -> DVector<f64> {
        let mut y = DVector::zeros(x.len());
        for (i, row) in self.rows.iter().enumerate() {
            let fi = self.first[i];
            let (diag, off) = row.split_last().unwrap_or((&0.0, &[]));
            y[i] += diag * x[i];
            for (k, l) in off.iter().enumerate() {
                y[i] += l * x[fi + k];
                y[fi + k] += l * x[i];
            }
        }
        y
    }

    fn diagonal(&self, i: usize) -> f64 {
        self.rows
            .get(i)
            .and_then(|r| r.last())
            .copied()
            .unwrap_or(0.0)
    }

    /// In-place Cholesky `H = LLᵀ`; `L` keeps the envelope.
    fn factorise(&mut self) -> Result<(), SolverError> {
        let dim = self.dim();
        for i in 0..dim {
            let (done, rest) = self.rows.split_at_mut(i);
            let Some(row_i) = rest.first_mut() else { break };
            let fi = self.first[i];
            for j in fi..=i {
                let fj = self.first[j];
                let lo = fi.max(fj);
                let dot: f64 = if j == i {
                    row_i[lo - fi..j - fi].iter().map(|v| v * v).sum()
                } else {
                    let row_j = &done[j];
                    row_i[lo - fi..j - fi]
                        .iter()
                        .zip(&row_j[lo - fj..j - fj])
                        .map(|(a, b)| a * b)
                        .sum()
                };
                let s = row_i[j - fi] - dot;
                if j == i {
                    if s <= 0.0 || !s.is_finite() {
                        return Err(SolverError::NotPositiveDefinite { row: i, dim });
                    }
                    row_i[j - fi] = s.sqrt();
                } else {
                    row_i[j - fi] = s / done[j][j - fj];
                }
            }
        }
        Ok(())
    }

    /// Solves `LLᵀ x = rhs` with the factor from [`Envelope::factorise`].
    fn solve(&self, rhs: &DVector<f64>) -> DVector<f64> {
        let mut y = rhs.clone();
        for (i, row) in self.rows.iter().enumerate() {
            let fi = self.first[i];
            let (diag, off) = row.split_last().unwrap_or((&1.0, &[]));
            let s: f64 = off.iter().enumerate().map(|(k, l)| l * y[fi + k]).sum();
            y[i] = (y[i] - s) / diag;
        }
        for (i, row) in self.rows.iter().enumerate().rev() {
            let fi = self.first[i];
            let (diag, off) = row.split_last().unwrap_or((&1.0, &[]));
            y[i] /= diag;
            let xi = y[i];
            for (k, l) in off.iter().enumerate() {
                y[fi + k] -= l * xi;
            }
        }
        y
    }
}

/// The block-Jacobi preconditioner: the inverse of each diagonal block of `H`, one block
/// per free variable (`(start, size)`); a block that is not positive definite falls back to
/// the inverse of its diagonal.
fn block_jacobi(h: &Envelope, blocks: &[(usize, usize)]) -> Vec<(usize, DMatrix<f64>)> {
    blocks
        .iter()
        .map(|&(start, size)| {
            let block = DMatrix::from_fn(size, size, |i, j| h.get(start + i, start + j));
            let inverse = Cholesky::new(block.clone()).map_or_else(
                || DMatrix::from_diagonal(&block.diagonal().map(|d| 1.0 / d.max(1e-12))),
                |c| c.inverse(),
            );
            (start, inverse)
        })
        .collect()
}

fn precondition(blocks: &[(usize, DMatrix<f64>)], r: &DVector<f64>) -> DVector<f64> {
    let mut out = DVector::zeros(r.len());
    for (start, inverse) in blocks {
        let size = inverse.nrows();
        let z = inverse * r.rows(*start, size);
        out.rows_mut(*start, size).copy_from(&z);
    }
    out
}

/// Solves `H x = rhs` by preconditioned conjugate gradients as g2o's `LinearSolverPCG`;
/// returns `x` and the CG iterations taken.
fn pcg_solve(
    h: &Envelope,
    blocks: &[(usize, usize)],
    rhs: &DVector<f64>,
    max_iterations: Option<usize>,
) -> (DVector<f64>, usize) {
    let preconditioner = block_jacobi(h, blocks);
    let mut x = DVector::zeros(rhs.len());
    let mut r = rhs.clone();
    let mut d = precondition(&preconditioner, &r);
    let mut dn = r.dot(&d);
    let d0 = PCG_TOLERANCE * dn;
    let mut iterations = 0;
    while iterations < max_iterations.unwrap_or(rhs.len()) {
        if dn <= d0 {
            break;
        }
        iterations += 1;
        let q = h.multiply(&d);
        let a = dn / d.dot(&q);
        if !a.is_finite() {
            break;
        }
        x.axpy(a, &d, 1.0);
        r.axpy(-a, &q, 1.0);
        let s = precondition(&preconditioner, &r);
        let previous = dn;
        dn = r.dot(&s);
        d = &s + &d * (dn / previous);
    }
    (x, iterations)
}

/// Where each free variable's block starts in `Δx`, and the size of `Δx`.
fn layout(graph: &FactorGraph) -> (Vec<Option<usize>>, usize) {
    let mut next = 0;
    let offsets = graph
        .variables()
        .iter()
        .enumerate()
        .map(|(i, v)| {
            if graph.is_fixed(super::graph::VariableId(i)) {
                None
            } else {
                let start = next;
                next += v.dim();
                Some(start)
            }
        })
        .collect();
    (offsets, next)
}

/// First non-zero column of every row of `H`, from which blocks each factor couples.
fn envelope_structure(graph: &FactorGraph, offsets: &[Option<usize>], dim: usize) -> Vec<usize> {
    let mut first: Vec<usize> = (0..dim).collect();
    for factor in graph.factors() {
        let blocks: Vec<(usize, usize)> = [factor.a, factor.b]
            .iter()
            .filter_map(|id| {
                Some((
                    offsets.get(id.0).copied().flatten()?,
                    graph.variable(*id)?.dim(),
                ))
            })
            .collect();
        let Some(min_start) = blocks.iter().map(|b| b.0).min() else {
            continue;
        };
        for &(start, size) in &blocks {
            for f in first.iter_mut().skip(start).take(size) {
                *f = (*f).min(min_start);
            }
        }
    }
    first
}

/// Numeric Jacobian of a factor's whitened residual with respect to one variable.
fn jacobian(
    residual: impl Fn(&Variable) -> Option<DVector<f64>>,
    at: &Variable,
    rows: usize,
) -> DMatrix<f64> {
    let dim = at.dim();
    let mut j = DMatrix::zeros(rows, dim);
    let mut delta = vec![0.0; dim];
    for k in 0..dim {
        delta[k] = JACOBIAN_STEP;
        let plus = residual(&at.retract(&delta));
        delta[k] = -JACOBIAN_STEP;
        let minus = residual(&at.retract(&delta));
        delta[k] = 0.0;
        if let (Some(p), Some(m)) = (plus, minus) {
            j.set_column(k, &((p - m) / (2.0 * JACOBIAN_STEP)));
        }
    }
    j
}

/// Builds `H` (envelope) and `b = Jᵀr` at the graph's current values.
fn normal_equations(
    graph: &FactorGraph,
    offsets: &[Option<usize>],
    first: &[usize],
    dim: usize,
) -> (Envelope, DVector<f64>) {
    let mut h = Envelope::zeros(first.to_vec());
    let mut b = DVector::zeros(dim);
    let vars = graph.variables();
    for factor in graph.factors() {
        let (Some(va), Some(vb)) = (vars.get(factor.a.0), vars.get(factor.b.0)) else {
            continue;
        };
        let Some(r) = factor.residual(va, vb) else {
            continue;
        };
        // IRLS: r and J scaled by √ρ'(‖r‖²) give ρ' JᵀJ and ρ' Jᵀr.
        let scale = factor.kernel.weight(r.norm_squared()).sqrt();
        let r = r * scale;
        let mut blocks: Vec<(usize, DMatrix<f64>)> = Vec::with_capacity(2);
        if let Some(start) = offsets.get(factor.a.0).copied().flatten() {
            let j = jacobian(|x| factor.residual(x, vb), va, r.len());
            blocks.push((start, j * scale));
        }
        if let Some(start) = offsets.get(factor.b.0).copied().flatten() {
            let j = jacobian(|x| factor.residual(va, x), vb, r.len());
            blocks.push((start, j * scale));
        }
        for (si, ji) in &blocks {
            let g = ji.transpose() * &r;
            for (k, v) in g.iter().enumerate() {
                b[si + k] += v;
            }
            for (sj, jj) in &blocks {
                if sj > si {
                    continue;
                }
                let hij = ji.transpose() * jj;
                for (ri, row) in hij.row_iter().enumerate() {
                    for (cj, v) in row.iter().enumerate() {
                        if sj + cj <= si + ri {
                            h.add(si + ri, sj + cj, *v);
                        }
                    }
                }
            }
        }
    }
    (h, b)
}

/// The variables moved by `Δx`.
fn retract_all(graph: &FactorGraph, offsets: &[Option<usize>], dx: &DVector<f64>) -> Vec<Variable> {
    graph
        .variables()
        .iter()
        .zip(offsets)
        .map(|(v, off)| match off {
            Some(s) => v.retract(dx.as_slice().get(*s..*s + v.dim()).unwrap_or(&[])),
            None => *v,
        })
        .collect()
}

/// Optimises the free variables of `graph` in place.
pub fn optimize(
    graph: &mut FactorGraph,
    options: &SolverOptions,
) -> Result<SolveReport, SolverError> {
    let start = Instant::now();
    let (offsets, dim) = layout(graph);
    if dim == 0 {
        return Err(SolverError::NothingToOptimise);
    }
    let first = envelope_structure(graph, &offsets, dim);
    let blocks: Vec<(usize, usize)> = offsets
        .iter()
        .zip(graph.variables())
        .filter_map(|(start, v)| Some(((*start)?, v.dim())))
        .collect();
    let linear = Linear {
        solver: options.linear_solver,
        blocks: &blocks,
        iterations: std::cell::Cell::new(0),
    };
    let initial_cost = graph.cost();
    let mut cost = initial_cost;
    let mut lambda = options.initial_lambda;
    let mut iterations = 0;
    let mut converged = false;
    while iterations < options.max_iterations && !converged {
        let (h, b) = normal_equations(graph, &offsets, &first, dim);
        let step = match options.algorithm {
            Algorithm::GaussNewton => Some(gauss_newton_step(graph, &offsets, &linear, h, &b)?),
            Algorithm::LevenbergMarquardt => {
                levenberg_marquardt_step(graph, &offsets, &linear, &h, &b, cost, &mut lambda)?
            }
        };
        let Some((variables, new_cost)) = step else {
            converged = true;
            break;
        };
        graph.set_variables(variables);
        iterations += 1;
        converged = (cost - new_cost).abs() < options.tolerance * cost;
        cost = new_cost;
    }
    Ok(SolveReport {
        iterations,
        initial_cost,
        final_cost: cost,
        converged,
        linear_iterations: linear.iterations.get(),
        elapsed: start.elapsed(),
    })
}

/// The linear solver and the free variables' blocks (for the PCG preconditioner).
struct Linear<'a> {
    solver: LinearSolver,
    blocks: &'a [(usize, usize)],
    /// CG iterations so far.
    iterations: std::cell::Cell<usize>,
}

impl Linear<'_> {
    /// `Δx = −H⁻¹ b`, exactly (Cholesky) or as g2o's PCG.
    /// Takes `h` by value: Cholesky factorises it in place.
    fn step(&self, mut h: Envelope, b: &DVector<f64>) -> Result<DVector<f64>, SolverError> {
        match self.solver {
            LinearSolver::Cholesky => {
                h.factorise()?;
                Ok(-h.solve(b))
            }
            LinearSolver::Pcg { max_iterations } => {
                let (x, iterations) = pcg_solve(&h, self.blocks, b, max_iterations);
                self.iterations.set(self.iterations.get() + iterations);
                Ok(-x)
            }
        }
    }
}

fn gauss_newton_step(
    graph: &FactorGraph,
    offsets: &[Option<usize>],
    linear: &Linear<'_>,
    h: Envelope,
    b: &DVector<f64>,
) -> Result<(Vec<Variable>, f64), SolverError> {
    let dx = linear.step(h, b)?;
    let variables = retract_all(graph, offsets, &dx);
    let cost = graph.cost_at(&variables);
    Ok((variables, cost))
}

/// One accepted LM step, or `None` when no damping lowers the cost any more.
fn levenberg_marquardt_step(
    graph: &FactorGraph,
    offsets: &[Option<usize>],
    linear: &Linear<'_>,
    h: &Envelope,
    b: &DVector<f64>,
    cost: f64,
    lambda: &mut f64,
) -> Result<Option<(Vec<Variable>, f64)>, SolverError> {
    for _ in 0..MAX_REJECTIONS {
        let mut damped = h.clone();
        for i in 0..damped.dim() {
            let d = damped.diagonal(i);
            damped.add(i, i, *lambda * d.max(1e-9));
        }
        if let Ok(dx) = linear.step(damped, b) {
            let variables = retract_all(graph, offsets, &dx);
            let new_cost = graph.cost_at(&variables);
            if new_cost <= cost {
                *lambda = (*lambda / 3.0).max(1e-12);
                return Ok(Some((variables, new_cost)));
            }
        }
        *lambda *= 4.0;
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelope_cholesky_matches_dense_solve() {
        // An arrow-banded SPD matrix: band 2 plus a dense last row.
        let n = 7;
        let mut dense = DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            dense[(i, i)] = 4.0 + i as f64;
            if i > 0 {
                dense[(i, i - 1)] = -1.0;
                dense[(i - 1, i)] = -1.0;
            }
        }
        for j in 0..n - 1 {
            dense[(n - 1, j)] = 0.3;
            dense[(j, n - 1)] = 0.3;
        }
        let mut first: Vec<usize> = (0..n).map(|i| i.saturating_sub(1)).collect();
        first[n - 1] = 0;
        let mut env = Envelope::zeros(first);
        for i in 0..n {
            for j in 0..=i {
                if dense[(i, j)] != 0.0 {
                    env.add(i, j, dense[(i, j)]);
                }
            }
        }
        env.factorise().expect("SPD");
        let rhs = DVector::from_fn(n, |i, _| (i as f64).sin());
        let x = env.solve(&rhs);
        assert!((&dense * &x - &rhs).norm() < 1e-12);
    }

    #[test]
    fn pcg_matches_the_cholesky_solve_on_a_well_conditioned_system() {
        let n: usize = 6;
        let first: Vec<usize> = (0..n).map(|i| i.saturating_sub(2)).collect();
        let mut env = Envelope::zeros(first);
        for i in 0..n {
            env.add(i, i, 5.0 + i as f64);
            for j in i.saturating_sub(2)..i {
                env.add(i, j, 0.5 - 0.1 * j as f64);
            }
        }
        let rhs = DVector::from_fn(n, |i, _| 1.0 + (i as f64).cos());
        let (x, iterations) = pcg_solve(&env, &[(0, 3), (3, 3)], &rhs, None);
        assert!(iterations <= n);
        assert!((env.multiply(&x) - &rhs).norm() < 1e-3 * rhs.norm());
        let mut l = env.clone();
        l.factorise().expect("SPD");
        assert!((l.solve(&rhs) - x).norm() < 1e-3);
    }

    #[test]
    fn singular_system_is_reported() {
        let mut env = Envelope::zeros(vec![0, 0]);
        env.add(0, 0, 1.0);
        env.add(1, 0, 1.0);
        env.add(1, 1, 1.0);
        assert_eq!(
            env.factorise(),
            Err(SolverError::NotPositiveDefinite { row: 1, dim: 2 })
        );
    }
}
