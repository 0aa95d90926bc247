//! Pose from matched infinite planes: PlaneLoc's solver ([ECMR17] §IV-C eq. 2–8,
//! [RAS19] §4.2 eq. 8–15).
//!
//! Rotation: the unit quaternion `r` maximising `Σ n_j^m · R(r) n_i^s` is the eigenvector of
//! the largest eigenvalue of `D = −½(C + Cᵀ)`, with Walker et al. (1991) quaternion
//! matrices `Q(a) b = a ⊗ b` and `W(a) b = b ⊗ a` (quaternions as `(x, y, z, w)`).
//! The sets of planes are one-sided, so the rotation is ambiguous when another eigenvalue
//! is nearly `−λ_max` (`|λ_max + λ_i| < ε`, ε = 0.03 in the reference code).
//!
//! Translation: least squares over the plane distances, rank 3 required (smallest singular
//! value of the normal matrix ≥ 0.05, reference code).
//!
//! Differences from the paper, on purpose:
//! - The papers write `C = −2 Σ Q(n_i^s)ᵀ W(n_j^m)` and `e = |R n_j^m − n_i^s|²`, i.e. the
//!   rotation from map to view. We want `t_global_local` (`n^m = R n^s`, see
//!   [`Plane::transformed`]), so the roles are exchanged: `C = −2 Σ W(n_i^s)ᵀ Q(n_j^m)`,
//!   from `(r ⊗ n^s ⊗ r*) · n^m = (W(n^s) r) · (Q(n^m) r)`. After symmetrisation this is
//!   the paper's `D` with `s ↔ m`.
//! - The translation residual follows [`Plane::transformed`] (`d_m = d_s + n_m·t`):
//!   `Σ (d_j^m − d_i^s − n_j^mᵀ t)²`; the paper's `d^s − d^m − n^mᵀ t` is the same for the
//!   map-to-view direction. It is solved through the 3×3 normal matrix `AᵀA = Σ n nᵀ`,
//!   whose eigenvalues are the squared singular values of `A`.
//! - With exact one-sided normals, `|λ_max + λ_min| ≤ 4 σ_3(A)²` (rotate by π about the
//!   weakest normal direction), so a normal set that fails the translation rank test
//!   (σ_3 < 0.05) always fails the rotation test first; the translation test matters for
//!   noisy or mismatched normals.
//! - Speed (ours): for exactly three pairs, a bound on σ_3 from one cross and one triple
//!   product (`|det A| / max ‖n_a × n_b‖ ≥ σ_3`) rejects rank-deficient triplets before the
//!   4×4 eigen-problem, reported as `RankDeficientTranslation` with that bound. Which
//!   triplets are accepted, and their poses, are unchanged; only the reason given for some
//!   rejected ones differs (translation instead of rotation).
//! - Gravity (ours, [`crate::gravity`]): [`solve_planes_with_direction`] adds one more
//!   direction pair, the local and global down, to the rotation's sum with the weight of
//!   their variance ratio to a normal's (a weighted Wahba problem); the translation is
//!   unchanged. Two planes with a non-vertical normal then fix the rotation, and a triplet's
//!   rotation follows the measured tilt where its normals are noisy.

use nalgebra::{
    Matrix3, Matrix4, Quaternion, SymmetricEigen, Translation3, UnitQuaternion, Vector3, Vector4,
};

use super::{PairSide, SolveFailure, require_pairs};
use crate::config::SolverConfig;
use crate::geometry::{Plane, Pose};

/// A matched pair of planes: the same surface seen in the local map and in the global map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanePair {
    /// Plane in local-map coordinates (`n^s`, `d^s`).
    pub local: Plane,
    /// Plane in global-map coordinates (`n^m`, `d^m`).
    pub global: Plane,
}

/// A direction known in both frames, with its weight relative to one plane pair in the
/// rotation fit (gravity: [`crate::gravity::GravityPrior::weight`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeightedDirection {
    /// The direction in local-map coordinates (unit).
    pub local: Vector3<f64>,
    /// The direction in global-map coordinates (unit).
    pub global: Vector3<f64>,
    /// Weight; a plane pair weighs 1.
    pub weight: f64,
}

/// `t_global_local` from at least three matched planes ([RAS19] eq. 8–15), or why not.
pub fn solve_planes(pairs: &[PlanePair], config: &SolverConfig) -> Result<Pose, SolveFailure> {
    solve_planes_with_direction(pairs, None, config)
}

/// [`solve_planes`] with one more weighted direction pair in the rotation fit.
pub fn solve_planes_with_direction(
    pairs: &[PlanePair],
    direction: Option<&WeightedDirection>,
    config: &SolverConfig,
) -> Result<Pose, SolveFailure> {
    require_pairs(pairs.len())?;
    check_finite(pairs)?;
    if let Some(bound) = triplet_rank_bound(pairs)
        && bound * (1.0 + RANK_BOUND_SLACK) < config.translation_min_singular_value
    {
        return Err(SolveFailure::RankDeficientTranslation {
            smallest_singular_value: bound,
            min: config.translation_min_singular_value,
        });
    }
    let rotation = rotation_from_normals(pairs, direction, config.rotation_ambiguity_eps)?;
    let translation = translation_from_planes(pairs, config.translation_min_singular_value)?;
    Ok(Pose::from_parts(Translation3::from(translation), rotation))
}

/// Relative slack on [`triplet_rank_bound`], far above its rounding, so that the shortcut
/// never rejects a triplet the eigen-decomposition would accept.
const RANK_BOUND_SLACK: f64 = 1e-9;

/// For exactly three pairs, an upper bound on the smallest singular value `σ_3` of the
/// matrix `A` of global normals without an eigen-decomposition: `σ_3` is at most the
/// distance of any row of `A` from the span of the other two, `|det A| / ‖n_a × n_b‖`.
/// Most triplets of a room (walls, or a floor and a parallel table) have normals in or near
/// one plane, and this rejects them before the 4×4 rotation eigen-problem. `None` for other
/// pair counts or when the largest cross product vanishes.
fn triplet_rank_bound(pairs: &[PlanePair]) -> Option<f64> {
    let [a, b, c] = pairs else {
        return None;
    };
    let (a, b, c) = (&a.global.normal, &b.global.normal, &c.global.normal);
    let det = a.dot(&b.cross(c)).abs();
    let largest_cross = [a.cross(b), b.cross(c), c.cross(a)]
        .iter()
        .map(|v| v.norm())
        .fold(0.0, f64::max);
    (largest_cross > 0.0).then(|| det / largest_cross)
}

/// Every plane of every pair must be finite.
pub(crate) fn check_finite(pairs: &[PlanePair]) -> Result<(), SolveFailure> {
    let finite = |p: &Plane| p.d.is_finite() && p.normal.iter().all(|v| v.is_finite());
    for (pair, p) in pairs.iter().enumerate() {
        for (side, plane) in [(PairSide::Local, &p.local), (PairSide::Global, &p.global)] {
            if !finite(plane) {
                return Err(SolveFailure::DegenerateSegment {
                    pair,
                    side,
                    reason: "non-finite plane",
                });
            }
        }
    }
    Ok(())
}

/// Walker's `Q(a)`: `Q(a) b = a ⊗ b` for quaternions stored as `(x, y, z, w)`.
fn walker_q(a: &Vector4<f64>) -> Matrix4<f64> {
    let (x, y, z, w) = (a.x, a.y, a.z, a.w);
    Matrix4::new(
        w, -z, y, x, //
        z, w, -x, y, //
        -y, x, w, z, //
        -x, -y, -z, w,
    )
}

/// Walker's `W(a)`: `W(a) b = b ⊗ a` for quaternions stored as `(x, y, z, w)`.
fn walker_w(a: &Vector4<f64>) -> Matrix4<f64> {
    let (x, y, z, w) = (a.x, a.y, a.z, a.w);
    Matrix4::new(
        w, z, -y, x, //
        -z, w, x, y, //
        y, -x, w, z, //
        -x, -y, -z, w,
    )
}

/// A direction as a pure quaternion `(x, y, z, 0)`.
fn pure(v: &Vector3<f64>) -> Vector4<f64> {
    Vector4::new(v.x, v.y, v.z, 0.0)
}

/// One pair's term `−2 W(n^s)ᵀ Q(n^m)` of `C`.
fn c_term(local: &Vector3<f64>, global: &Vector3<f64>) -> Matrix4<f64> {
    walker_w(&pure(local)).transpose() * walker_q(&pure(global)) * -2.0
}

/// `D = −½(C + Cᵀ)` with `C = −2 Σ W(n^s)ᵀ Q(n^m)` (plus the weighted `direction`'s term),
/// so that `rᵀ D r = 2 Σ n^m · R(r) n^s`.
fn rotation_matrix_d(pairs: &[PlanePair], direction: Option<&WeightedDirection>) -> Matrix4<f64> {
    let mut c: Matrix4<f64> = pairs
        .iter()
        .map(|p| c_term(&p.local.normal, &p.global.normal))
        .sum();
    if let Some(d) = direction {
        c += c_term(&d.local, &d.global) * d.weight;
    }
    (c + c.transpose()) * -0.5
}

/// The rotation `R` with `n^m ≈ R n^s` ([RAS19] eq. 8–12), rejected when ambiguous.
pub(crate) fn rotation_from_normals(
    pairs: &[PlanePair],
    direction: Option<&WeightedDirection>,
    eps: f64,
) -> Result<UnitQuaternion<f64>, SolveFailure> {
    let eig = SymmetricEigen::new(rotation_matrix_d(pairs, direction));
    let best = eig.eigenvalues.imax();
    let largest = eig.eigenvalues[best];
    let opposite = (0..4)
        .filter(|&i| i != best)
        .map(|i| eig.eigenvalues[i])
        .min_by(|a, b| (largest + a).abs().total_cmp(&(largest + b).abs()));
    if let Some(opposite) = opposite.filter(|o| (largest + o).abs() < eps) {
        return Err(SolveFailure::AmbiguousRotation {
            largest,
            opposite,
            eps,
        });
    }
    Ok(eigen_rotation(&eig, best))
}

/// The rotation of the eigenvector `column` of `D`'s eigen-decomposition.
fn eigen_rotation(eig: &SymmetricEigen<f64, nalgebra::U4>, column: usize) -> UnitQuaternion<f64> {
    let r = eig.eigenvectors.column(column);
    UnitQuaternion::from_quaternion(Quaternion::new(r[3], r[0], r[1], r[2]))
}

/// The rotation `R` with `n^m ≈ R n^s` for normals that span only a plane (partial poses,
/// ours, [`crate::localize::partial`]), rejected when the second largest eigenvalue of `D`
/// comes within `eps` of the largest (parallel normals leave the rotation about them free).
/// The test of [`rotation_from_normals`] does not apply: for normals in a plane the spectrum
/// of `D` is symmetric (the half turn about the plane's normal reverses every one of them),
/// so `−λ_max` is always an eigenvalue although the best rotation is unique.
pub(crate) fn rotation_from_coplanar_normals(
    pairs: &[PlanePair],
    eps: f64,
) -> Result<UnitQuaternion<f64>, SolveFailure> {
    let eig = SymmetricEigen::new(rotation_matrix_d(pairs, None));
    let mut order = [0, 1, 2, 3];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let (largest, second) = (eig.eigenvalues[order[0]], eig.eigenvalues[order[1]]);
    let gap = largest - second;
    if gap.is_nan() || gap < eps {
        return Err(SolveFailure::UnfixedRotation {
            largest,
            second,
            eps,
        });
    }
    Ok(eigen_rotation(&eig, order[0]))
}

/// The translation minimising `Σ (d_j^m − d_i^s − n_j^mᵀ t)²` ([RAS19] eq. 13–15), rejected
/// when the global normals have a singular value below `min_singular_value`.
pub(crate) fn translation_from_planes(
    pairs: &[PlanePair],
    min_singular_value: f64,
) -> Result<Vector3<f64>, SolveFailure> {
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for p in pairs {
        let n = p.global.normal.into_inner();
        ata += n * n.transpose();
        atb += n * (p.global.d - p.local.d);
    }
    let eig = SymmetricEigen::new(ata);
    let smallest = eig.eigenvalues.min().max(0.0).sqrt();
    if smallest.is_nan() || smallest < min_singular_value {
        return Err(SolveFailure::RankDeficientTranslation {
            smallest_singular_value: smallest,
            min: min_singular_value,
        });
    }
    Ok((0..3)
        .map(|i| {
            let v = eig.eigenvectors.column(i);
            v * (v.dot(&atb) / eig.eigenvalues[i])
        })
        .sum())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Unit;

    fn pair(n: Vector3<f64>, d: f64, t_global_local: &Pose) -> PlanePair {
        let local = Plane::new(Unit::new_normalize(n), d);
        PlanePair {
            local,
            global: local.transformed(t_global_local),
        }
    }

    #[test]
    fn a_weighted_down_pair_pulls_a_tilted_fit_back_to_gravity() {
        let truth = Pose::new(Vector3::new(0.5, -1.0, 2.0), Vector3::new(0.3, -0.2, 1.1));
        let mut pairs = [
            pair(Vector3::x(), 1.0, &truth),
            pair(Vector3::y(), -2.0, &truth),
            pair(Vector3::new(0.2, 0.3, 1.0), 0.5, &truth),
        ];
        // every local normal tilted by 3° about one axis: the plain fit inherits the tilt
        let tilt = UnitQuaternion::from_scaled_axis(Vector3::new(3f64.to_radians(), 0.0, 0.0));
        for p in &mut pairs {
            p.local.normal = tilt * p.local.normal;
        }
        let down_local = -Vector3::z();
        let down = WeightedDirection {
            local: down_local,
            global: truth.rotation * down_local,
            weight: 10.0,
        };
        let config = SolverConfig::default();
        let error = |pose: &Pose| {
            (pose.rotation * down.local)
                .angle(&down.global)
                .to_degrees()
        };
        let plain = solve_planes(&pairs, &config).expect("solvable");
        let with_down =
            solve_planes_with_direction(&pairs, Some(&down), &config).expect("solvable");
        assert!(error(&plain) > 2.5, "plain fit {}°", error(&plain));
        assert!(
            error(&with_down) < 0.5,
            "with gravity {}°",
            error(&with_down)
        );
        // an exact fit does not move
        let exact: Vec<PlanePair> = [Vector3::x(), Vector3::y(), Vector3::z()]
            .iter()
            .map(|&n| pair(n, 1.0, &truth))
            .collect();
        let a = solve_planes(&exact, &config).expect("solvable");
        let b = solve_planes_with_direction(&exact, Some(&down), &config).expect("solvable");
        assert!(a.rotation.angle_to(&b.rotation) < 1e-9);
    }

    #[test]
    fn walker_matrices_multiply_quaternions() {
        let a = Quaternion::new(0.3, -0.2, 0.5, 0.7);
        let b = Quaternion::new(-0.1, 0.4, 0.2, -0.6);
        let v = |q: &Quaternion<f64>| Vector4::new(q.i, q.j, q.k, q.w);
        assert!((walker_q(&v(&a)) * v(&b) - v(&(a * b))).norm() < 1e-15);
        assert!((walker_w(&v(&a)) * v(&b) - v(&(b * a))).norm() < 1e-15);
    }

    #[test]
    fn three_orthogonal_planes_give_the_pose() {
        let truth = Pose::new(Vector3::new(0.5, -1.0, 2.0), Vector3::new(0.3, -0.2, 1.1));
        let pairs = [
            pair(Vector3::x(), 1.0, &truth),
            pair(Vector3::y(), -2.0, &truth),
            pair(Vector3::z(), 0.5, &truth),
        ];
        let pose = solve_planes(&pairs, &SolverConfig::default()).expect("constrained");
        assert!((pose.to_homogeneous() - truth.to_homogeneous()).norm() < 1e-12);
    }

    #[test]
    fn normals_sharing_a_direction_leave_translation_free() {
        let truth = Pose::new(Vector3::new(0.1, 0.2, 0.3), Vector3::new(0.0, 0.0, 0.4));
        let pairs = [
            pair(Vector3::new(1.0, 0.0, 0.0), 1.0, &truth),
            pair(Vector3::new(0.0, 1.0, 0.0), 2.0, &truth),
            pair(Vector3::new(1.0, 1.0, 0.0), 3.0, &truth),
        ];
        let err = translation_from_planes(&pairs, 0.05).expect_err("rank 2");
        assert!(matches!(
            err,
            SolveFailure::RankDeficientTranslation { smallest_singular_value, .. }
                if smallest_singular_value < 1e-6
        ));
    }

    #[test]
    fn triplet_rank_bound_is_never_below_the_smallest_singular_value() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut rejected = 0;
        for _ in 0..256 {
            // Normals near a common plane half of the time, as walls are.
            let flat = rng.random_bool(0.5);
            let mut normal = || {
                let z = if flat {
                    rng.random_range(-0.1..0.1)
                } else {
                    rng.random_range(-1.0..1.0)
                };
                let v = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), z);
                Plane::new(Unit::new_normalize(v), 0.0)
            };
            let pairs: Vec<PlanePair> = (0..3)
                .map(|_| {
                    let global = normal();
                    PlanePair {
                        local: global,
                        global,
                    }
                })
                .collect();
            let bound = triplet_rank_bound(&pairs).expect("three pairs");
            let exact = match translation_from_planes(&pairs, 0.0) {
                Ok(_) => {
                    let ata: Matrix3<f64> = pairs
                        .iter()
                        .map(|p| p.global.normal.into_inner() * p.global.normal.transpose())
                        .sum();
                    ata.symmetric_eigenvalues().min().max(0.0).sqrt()
                }
                Err(_) => 0.0,
            };
            assert!(
                bound >= exact * (1.0 - 1e-12),
                "bound {bound} < σ_3 {exact}"
            );
            if bound < 0.05 {
                rejected += 1;
                assert!(translation_from_planes(&pairs, 0.05).is_err());
            }
        }
        assert!(
            rejected > 16,
            "only {rejected} triplets exercised the shortcut"
        );
    }

    #[test]
    fn non_finite_plane_is_named() {
        let truth = Pose::identity();
        let mut pairs = [
            pair(Vector3::x(), 1.0, &truth),
            pair(Vector3::y(), 1.0, &truth),
            pair(Vector3::z(), 1.0, &truth),
        ];
        pairs[1].global.d = f64::NAN;
        let err = solve_planes(&pairs, &SolverConfig::default()).expect_err("NaN");
        assert_eq!(
            err,
            SolveFailure::DegenerateSegment {
                pair: 1,
                side: PairSide::Global,
                reason: "non-finite plane"
            }
        );
    }
}
