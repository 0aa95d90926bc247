//! The pose–plane factor graph ([JAM16] §3, Fig. 1): variables on their manifolds and
//! binary factors with a whitened error.
//!
//! Variables update by the `⊕` of their representation: camera poses and SE(3) plane frames
//! right-multiply `T ← T · exp(δ)` (eq. 25), minimal planes left-multiply
//! `p ← exp(δ) ⊗ p` (eq. 33). A variable may be fixed (the gauge: the first pose, as g2o
//! fixes its first vertex). Each factor stores the upper Cholesky factor `U` of its
//! information matrix, `Ω = UᵀU`, so its whitened residual is `r = U e` and the cost
//! `Σ eᵀΩe` of eq. 5 is `Σ ‖r‖²`.
//!
//! Beyond the paper: a factor may carry a robust [`Kernel`] (Huber or Cauchy, as g2o's
//! `RobustKernelHuber`/`RobustKernelCauchy`), so its cost is `ρ(‖r‖²)` instead of `‖r‖²`;
//! the solver then weighs it by `ρ'(‖r‖²)` (iteratively reweighted least squares). Used by the
//! map refinement against wrong segment associations; the [JAM16] experiment keeps the
//! plain quadratic cost.

use nalgebra::{Cholesky, DMatrix, DVector, SVector, Vector3};
use thiserror::Error;

use super::factors::{Measurement, plane_error, se3_error};
use crate::geometry::{MinimalPlane, Pose, se3_exp};

/// Index of a variable in a [`FactorGraph`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct VariableId(pub usize);

/// One variable (a "vertex" in g2o's words).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Variable {
    /// A camera pose `T_world_cam`.
    Pose(Pose),
    /// A plane as the SE(3) frame `T_world_plane` ([JAM16] §4).
    PlaneFrame(Pose),
    /// A plane in the world frame, minimal representation ([JAM16] §5).
    Plane(MinimalPlane),
}

impl Variable {
    /// Dimension of the tangent space.
    pub fn dim(&self) -> usize {
        match self {
            Variable::Pose(_) | Variable::PlaneFrame(_) => 6,
            Variable::Plane(_) => 3,
        }
    }

    /// The variable moved by `delta` in its tangent space (`⊕`, eq. 16, 25, 33); missing
    /// components of a short `delta` count as zero.
    pub fn retract(&self, delta: &[f64]) -> Self {
        let at = |k: usize| delta.get(k).copied().unwrap_or(0.0);
        match self {
            Variable::Pose(t) => {
                Variable::Pose(t * se3_exp(&SVector::<f64, 6>::from_fn(|k, _| at(k))))
            }
            Variable::PlaneFrame(t) => {
                Variable::PlaneFrame(t * se3_exp(&SVector::<f64, 6>::from_fn(|k, _| at(k))))
            }
            Variable::Plane(p) => Variable::Plane(p.perturbed(&Vector3::new(at(0), at(1), at(2)))),
        }
    }
}

/// Errors building a factor graph.
#[derive(Debug, Error, PartialEq)]
pub enum GraphError {
    /// A factor names a variable that does not exist.
    #[error("factor {factor} refers to variable {variable}, but the graph has {count} variables")]
    UnknownVariable {
        /// Index the factor would get.
        factor: usize,
        /// The missing variable.
        variable: usize,
        /// Number of variables in the graph.
        count: usize,
    },
    /// The measurement does not join the kinds of variables given.
    #[error("factor {factor}: a {measurement} measurement cannot join variables {a} and {b}")]
    KindMismatch {
        /// Index the factor would get.
        factor: usize,
        /// Which measurement.
        measurement: &'static str,
        /// First variable.
        a: usize,
        /// Second variable.
        b: usize,
    },
    /// The information matrix has the wrong size or is not symmetric positive definite.
    #[error("factor {factor}: information matrix must be {dim}×{dim} symmetric positive definite")]
    BadInformation {
        /// Index the factor would get.
        factor: usize,
        /// Expected dimension.
        dim: usize,
    },
}

/// A robust kernel `ρ(s)` of the squared whitened residual `s = ‖r‖²`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Kernel {
    /// `ρ(s) = s`: plain least squares.
    #[default]
    Quadratic,
    /// Huber with threshold `δ` (in whitened units): `s` for `s ≤ δ²`, else `2δ√s − δ²`.
    Huber(f64),
    /// Cauchy with scale `c`: `c² ln(1 + s/c²)`.
    Cauchy(f64),
}

impl Kernel {
    /// The robust cost `ρ(s)`.
    pub fn cost(&self, s: f64) -> f64 {
        match *self {
            Kernel::Quadratic => s,
            Kernel::Huber(delta) if s > delta * delta => 2.0 * delta * s.sqrt() - delta * delta,
            Kernel::Huber(_) => s,
            Kernel::Cauchy(c) => c * c * (s / (c * c)).ln_1p(),
        }
    }

    /// The weight `ρ'(s)` of a factor in the normal equations (1 for least squares).
    pub fn weight(&self, s: f64) -> f64 {
        match *self {
            Kernel::Quadratic => 1.0,
            Kernel::Huber(delta) if s > delta * delta => delta / s.sqrt(),
            Kernel::Huber(_) => 1.0,
            Kernel::Cauchy(c) => 1.0 / (1.0 + s / (c * c)),
        }
    }
}

/// A binary factor: measurement, the two variables and the whitening matrix `U`.
#[derive(Debug, Clone, PartialEq)]
pub struct Factor {
    /// First variable (the camera for plane factors).
    pub a: VariableId,
    /// Second variable (the later pose or the plane).
    pub b: VariableId,
    /// What was measured.
    pub measurement: Measurement,
    /// Robust kernel of the factor's cost.
    pub kernel: Kernel,
    /// Upper Cholesky factor of the information matrix, `Ω = UᵀU`.
    whitener: DMatrix<f64>,
}

impl Factor {
    /// Unwhitened error `e(x_a, x_b)`; `None` when the variables are of the wrong kinds.
    pub fn error(&self, a: &Variable, b: &Variable) -> Option<DVector<f64>> {
        match (&self.measurement, a, b) {
            (Measurement::Between(z), Variable::Pose(ta), Variable::Pose(tb)) => {
                Some(se3_error(z, ta, tb))
            }
            (Measurement::PlaneFrame(z), Variable::Pose(tc), Variable::PlaneFrame(tp)) => {
                Some(se3_error(z, tc, tp))
            }
            (Measurement::Plane(z), Variable::Pose(tc), Variable::Plane(p)) => {
                Some(plane_error(z, tc, p))
            }
            _ => None,
        }
    }

    /// Whitened residual `U e`.
    pub fn residual(&self, a: &Variable, b: &Variable) -> Option<DVector<f64>> {
        self.error(a, b).map(|e| &self.whitener * e)
    }

    /// The factor's cost `ρ(‖U e‖²)`.
    pub fn cost(&self, a: &Variable, b: &Variable) -> Option<f64> {
        self.residual(a, b)
            .map(|r| self.kernel.cost(r.norm_squared()))
    }
}

/// Variables, which of them are fixed, and factors.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FactorGraph {
    variables: Vec<Variable>,
    fixed: Vec<bool>,
    factors: Vec<Factor>,
}

impl FactorGraph {
    /// An empty graph.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a variable; fixed variables keep their value.
    pub fn add_variable(&mut self, variable: Variable, fixed: bool) -> VariableId {
        self.variables.push(variable);
        self.fixed.push(fixed);
        VariableId(self.variables.len() - 1)
    }

    /// Adds one pose variable per `initial` pose (the first fixed, anchoring the gauge) and an
    /// odometry between-factor with `information` from each pose to the next, measuring the
    /// matching item of `steps` (`T_i⁻¹ T_{i+1}`); returns the pose variables in order.
    pub fn add_pose_chain(
        &mut self,
        initial: &[Pose],
        steps: impl IntoIterator<Item = Pose>,
        information: &DMatrix<f64>,
    ) -> Result<Vec<VariableId>, GraphError> {
        let poses: Vec<VariableId> = initial
            .iter()
            .enumerate()
            .map(|(i, t)| self.add_variable(Variable::Pose(*t), i == 0))
            .collect();
        for (pair, step) in poses.windows(2).zip(steps) {
            if let [a, b] = pair {
                self.add_factor(*a, *b, Measurement::Between(step), information)?;
            }
        }
        Ok(poses)
    }

    /// Adds a least-squares factor with information matrix `information` (of the
    /// measurement's dimension).
    pub fn add_factor(
        &mut self,
        a: VariableId,
        b: VariableId,
        measurement: Measurement,
        information: &DMatrix<f64>,
    ) -> Result<(), GraphError> {
        self.add_robust_factor(a, b, measurement, information, Kernel::Quadratic)
    }

    /// Adds a factor whose cost is `kernel` of its squared whitened residual.
    pub fn add_robust_factor(
        &mut self,
        a: VariableId,
        b: VariableId,
        measurement: Measurement,
        information: &DMatrix<f64>,
        kernel: Kernel,
    ) -> Result<(), GraphError> {
        let factor = self.factors.len();
        let count = self.variables.len();
        let get = |id: VariableId| {
            self.variables.get(id.0).ok_or(GraphError::UnknownVariable {
                factor,
                variable: id.0,
                count,
            })
        };
        let (va, vb) = (get(a)?, get(b)?);
        let dim = measurement.dim();
        let bad = GraphError::BadInformation { factor, dim };
        let asymmetry_limit = 1e-9 * information.amax().max(1.0);
        if information.shape() != (dim, dim)
            || (information - information.transpose()).amax() > asymmetry_limit
        {
            return Err(bad);
        }
        let whitener = Cholesky::new(information.clone())
            .ok_or(bad)?
            .l()
            .transpose();
        let candidate = Factor {
            a,
            b,
            measurement,
            kernel,
            whitener,
        };
        if candidate.error(va, vb).is_none() {
            return Err(GraphError::KindMismatch {
                factor,
                measurement: match measurement {
                    Measurement::Between(_) => "between",
                    Measurement::PlaneFrame(_) => "plane-frame",
                    Measurement::Plane(_) => "minimal-plane",
                },
                a: a.0,
                b: b.0,
            });
        }
        self.factors.push(candidate);
        Ok(())
    }

    /// All variables, indexed by [`VariableId`].
    pub fn variables(&self) -> &[Variable] {
        &self.variables
    }

    /// The value of one variable.
    pub fn variable(&self, id: VariableId) -> Option<&Variable> {
        self.variables.get(id.0)
    }

    /// Whether variable `id` is fixed.
    pub fn is_fixed(&self, id: VariableId) -> bool {
        self.fixed.get(id.0).copied().unwrap_or(true)
    }

    /// All factors.
    pub fn factors(&self) -> &[Factor] {
        &self.factors
    }

    /// Replaces the variable values (same order and kinds); used by the solver.
    pub(crate) fn set_variables(&mut self, variables: Vec<Variable>) {
        self.variables = variables;
    }

    /// Total cost `Σ ρ(‖U e‖²)` (eq. 5 with least-squares factors) at `variables`.
    pub(crate) fn cost_at(&self, variables: &[Variable]) -> f64 {
        self.factors
            .iter()
            .filter_map(|f| f.cost(variables.get(f.a.0)?, variables.get(f.b.0)?))
            .sum()
    }

    /// Total cost at the current values.
    pub fn cost(&self) -> f64 {
        self.cost_at(&self.variables)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::slam::factors::odometry_information;

    #[test]
    fn rejects_wrong_kinds_and_bad_information() {
        let mut graph = FactorGraph::new();
        let pose = graph.add_variable(Variable::Pose(Pose::identity()), true);
        let plane = graph.add_variable(
            Variable::Plane(MinimalPlane::exp(&Vector3::new(0.1, 0.0, 0.0))),
            false,
        );
        let info = DMatrix::from_column_slice(6, 6, odometry_information(0.1, 0.1).as_slice());
        let between = Measurement::Between(Pose::identity());
        assert!(matches!(
            graph.add_factor(pose, plane, between, &info),
            Err(GraphError::KindMismatch { .. })
        ));
        assert!(matches!(
            graph.add_factor(pose, pose, between, &DMatrix::zeros(6, 6)),
            Err(GraphError::BadInformation { .. })
        ));
        assert!(matches!(
            graph.add_factor(pose, VariableId(7), between, &info),
            Err(GraphError::UnknownVariable { variable: 7, .. })
        ));
        assert!(graph.add_factor(pose, pose, between, &info).is_ok());
    }

    #[test]
    fn kernels_match_least_squares_inside_and_flatten_outside() {
        for kernel in [Kernel::Huber(2.0), Kernel::Cauchy(2.0)] {
            // Near zero both are s to first order, with weight 1.
            assert!((kernel.cost(1e-6) - 1e-6).abs() < 1e-10, "{kernel:?}");
            assert!((kernel.weight(1e-6) - 1.0).abs() < 1e-6);
            // Far out they grow slower than s, and the weight is ρ'(s).
            assert!(kernel.cost(100.0) < 50.0);
            let s = 30.0;
            let numeric = (kernel.cost(s + 1e-4) - kernel.cost(s - 1e-4)) / 2e-4;
            assert!((numeric - kernel.weight(s)).abs() < 1e-6, "{kernel:?}");
        }
        assert_eq!(Kernel::Huber(2.0).cost(3.0), 3.0);
        assert_eq!(Kernel::Quadratic.weight(1e9), 1.0);
    }
}
