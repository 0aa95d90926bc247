//! Partial localization (ours; the future work named in [RAS19] §6 and [ACC22] §VII): a
//! local map whose planes leave one translation direction free — a corridor's walls, floor
//! and ceiling — is localized in the five degrees of freedom it does fix.
//!
//! - **When.** The local map leaves the axis `u` free when every local normal `n` has
//!   `|n·u| ≤ localize.partial.max_axis_component`, `u` being the weakest direction of the
//!   normals' scatter `Σ n nᵀ`, and the normals span two directions (so the rotation is
//!   fixed: two non-parallel one-sided normals determine it). Such a local map can give no
//!   full pose: every triplet fails the solver's rank test. A local map whose normals are all
//!   parallel frees a rotation as well and is not localized partially: its planes (a floor, a
//!   table top) fit at every place that has them.
//! - **Minimal sets.** Two compatible candidate pairs ([`super::triplets::enumerate_pairs`],
//!   the triplets' pairwise tests) instead of three. [`solve_partial`] fits the rotation to
//!   the normals ([RAS19] eq. 8–12; its ambiguity test rejects every set of normals in a
//!   plane, so here the two largest eigenvalues must differ instead) and the translation across `u`
//!   to the plane distances (least squares in the plane ⟂ `u`, rank 2 required); along `u`
//!   it puts the local map where the matched segments' centroids coincide on average
//!   (weighted by the local hull areas), so that the hull overlaps of the evaluation and the
//!   fail-safe checks are measured where the segments meet.
//! - **Weights.** PlaneLoc's ([RAS19] eq. 21) on the hypotheses' poses as they are, so two
//!   hypotheses that place the same local segment at different points along `u` (a long
//!   wall mapped in pieces) do not discount each other's occurrence.
//! - **Density and checks.** The density leaves `u` out of every kernel distance
//!   ([`super::density`]), the distinct second maximum too; the fail-safe checks are those of
//!   a full answer ([`super::decision`]), with the translation constraint measured across `u`
//!   ([`super::checks::translation_constraint_across`]); the re-estimated pose and the
//!   point-to-plane refinement, which need all six degrees of freedom, are skipped.
//! - **Answer.** [`super::Localization::Partial`]: the pose, its free axis in the map frame,
//!   and the density's covariance with the variance `L²/12` added along the free axis, `L`
//!   the global map's extent along it (a uniform position over the map's length).

use nalgebra::{Matrix2, Matrix3, Point3, Translation3, Unit, Vector2, Vector3};

use crate::config::SolverConfig;
use crate::geometry::{Pose, perpendicular_basis};

use super::pose::SolveFailure;
use super::pose::planes::{PlanePair, check_finite, rotation_from_coplanar_normals};

/// Fewest matched pairs of a partial pose: two non-parallel planes fix the rotation and two
/// translation components.
pub const MIN_PARTIAL_PAIRS: usize = 2;

/// The translation axis that unit `normals` (one per local segment) leave free, when they
/// leave one (module doc); its sign makes its largest component positive, so the same
/// normals always give the same axis.
pub fn free_translation_axis(
    normals: &[Vector3<f64>],
    max_axis_component: f64,
) -> Option<Unit<Vector3<f64>>> {
    let scatter: Matrix3<f64> = normals.iter().map(|n| n * n.transpose()).sum();
    if !scatter.iter().all(|v| v.is_finite()) {
        return None;
    }
    let eigen = scatter.symmetric_eigen();
    let mut order = [0, 1, 2];
    order.sort_by(|&a, &b| eigen.eigenvalues[a].total_cmp(&eigen.eigenvalues[b]));
    let [weakest, middle, _] = order;
    let axis = eigen.eigenvectors.column(weakest).into_owned();
    let largest = axis.iamax();
    let axis = Unit::new_normalize(if axis[largest] < 0.0 { -axis } else { axis });
    let leaves_free = normals
        .iter()
        .all(|n| n.dot(&axis).abs() <= max_axis_component);
    let spans_two = eigen.eigenvalues[middle] >= max_axis_component.powi(2);
    (leaves_free && spans_two).then_some(axis)
}

/// A matched pair of segments for [`solve_partial`]: their planes, their centroids and the
/// weight of the pair in the placement along the free axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnchoredPair {
    /// The two planes.
    pub planes: PlanePair,
    /// Centroid of the local segment, local frame.
    pub local_centroid: Point3<f64>,
    /// Centroid of the global segment, global frame.
    pub global_centroid: Point3<f64>,
    /// Weight in the placement along the free axis (the local hull area).
    pub weight: f64,
}

/// `t_global_local` from matched planes that leave `free_axis_local` free (module doc), or
/// why not.
pub fn solve_partial(
    pairs: &[AnchoredPair],
    free_axis_local: &Unit<Vector3<f64>>,
    config: &SolverConfig,
) -> Result<Pose, SolveFailure> {
    if pairs.len() < MIN_PARTIAL_PAIRS {
        return Err(SolveFailure::TooFewPairs {
            got: pairs.len(),
            need: MIN_PARTIAL_PAIRS,
        });
    }
    let planes: Vec<PlanePair> = pairs.iter().map(|p| p.planes).collect();
    check_finite(&planes)?;
    let rotation = rotation_from_coplanar_normals(&planes, config.rotation_ambiguity_eps)?;
    let axis = rotation * free_axis_local.into_inner();
    let (e1, e2) = perpendicular_basis(&axis);
    // least squares over n_g · t = d_g − d_l with t = a e1 + b e2
    let (normal_matrix, rhs) =
        planes
            .iter()
            .fold((Matrix2::zeros(), Vector2::zeros()), |(m, r), p| {
                let row = Vector2::new(p.global.normal.dot(&e1), p.global.normal.dot(&e2));
                (
                    m + row * row.transpose(),
                    r + row * (p.global.d - p.local.d),
                )
            });
    let smallest = normal_matrix.symmetric_eigenvalues().min().max(0.0).sqrt();
    let min = config.translation_min_singular_value;
    let coefficients = normal_matrix
        .try_inverse()
        .filter(|_| smallest >= min)
        .ok_or(SolveFailure::RankDeficientTranslation {
            smallest_singular_value: smallest,
            min,
        })?
        * rhs;
    let across_axis = e1 * coefficients.x + e2 * coefficients.y;
    let along = placement_along(pairs, &rotation, &across_axis, &axis);
    Ok(Pose::from_parts(
        Translation3::from(across_axis + axis * along),
        rotation,
    ))
}

/// The translation along `axis` that makes the matched centroids coincide on average
/// (weighted; unweighted when no weight is positive).
fn placement_along(
    pairs: &[AnchoredPair],
    rotation: &nalgebra::UnitQuaternion<f64>,
    across_axis: &Vector3<f64>,
    axis: &Vector3<f64>,
) -> f64 {
    let gap = |p: &AnchoredPair| {
        (p.global_centroid.coords - rotation * p.local_centroid.coords - across_axis).dot(axis)
    };
    let total: f64 = pairs.iter().map(|p| p.weight.max(0.0)).sum();
    if total > 0.0 {
        pairs
            .iter()
            .map(|p| p.weight.max(0.0) * gap(p))
            .sum::<f64>()
            / total
    } else {
        pairs.iter().map(gap).sum::<f64>() / pairs.len() as f64
    }
}

/// The variance `L²/12` of a position uniform over the extent `L` of `points` along unit
/// `axis` (0 without points).
pub fn extent_variance<'a>(
    points: impl IntoIterator<Item = &'a Point3<f64>>,
    axis: &Vector3<f64>,
) -> f64 {
    let (low, high) = points
        .into_iter()
        .map(|p| p.coords.dot(axis))
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if high >= low {
        (high - low).powi(2) / 12.0
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Plane;
    use nalgebra::UnitQuaternion;

    /// A corridor along x: walls at y = 0 and y = 2 facing in, a floor at z = 0.
    fn corridor_planes() -> Vec<Plane> {
        vec![
            Plane::from_normal_and_point(Vector3::y_axis(), &Point3::origin()),
            Plane::from_normal_and_point(-Vector3::y_axis(), &Point3::new(0.0, 2.0, 0.0)),
            Plane::from_normal_and_point(Vector3::z_axis(), &Point3::origin()),
        ]
    }

    fn truth() -> Pose {
        Pose::from_parts(
            Translation3::new(7.0, 0.9, 1.3),
            UnitQuaternion::from_euler_angles(0.1, -0.2, 0.7),
        )
    }

    /// The corridor's planes and centroids seen from `truth()`, paired with the map's.
    fn anchored(centroids_x: [f64; 3]) -> Vec<AnchoredPair> {
        let t_local_global = truth().inverse();
        corridor_planes()
            .into_iter()
            .zip(centroids_x)
            .map(|(global, x)| {
                let n = global.normal;
                let global_centroid = Point3::new(x, 1.0 - n.y, 0.5 * (1.0 - n.z));
                AnchoredPair {
                    planes: PlanePair {
                        local: global.transformed(&t_local_global),
                        global,
                    },
                    local_centroid: t_local_global * global_centroid,
                    global_centroid,
                    weight: 1.0,
                }
            })
            .collect()
    }

    #[test]
    fn a_corridor_leaves_its_axis_free() {
        let normals: Vec<Vector3<f64>> = corridor_planes()
            .iter()
            .map(|p| truth().inverse().rotation * p.normal.into_inner())
            .collect();
        let axis = free_translation_axis(&normals, 0.05).expect("free axis");
        let in_map = truth().rotation * axis.into_inner();
        assert!((in_map.x.abs() - 1.0).abs() < 1e-9, "{in_map}");
        // a third direction, or a single one, leaves no single axis free
        let mut room = normals.clone();
        room.push(truth().inverse().rotation * Vector3::x());
        assert_eq!(free_translation_axis(&room, 0.05), None);
        assert_eq!(free_translation_axis(&normals[..1], 0.05), None);
        assert_eq!(free_translation_axis(&[], 0.05), None);
    }

    #[test]
    fn partial_pose_fixes_all_but_the_axis() {
        let pairs = anchored([3.0, 3.0, 3.0]);
        let axis_local = Unit::new_normalize(truth().inverse().rotation * Vector3::x());
        let pose = solve_partial(&pairs[1..], &axis_local, &SolverConfig::default())
            .expect("wall and floor");
        let rotation_error = pose.rotation.angle_to(&truth().rotation);
        assert!(rotation_error < 1e-9, "{rotation_error}");
        // across the axis: the true position; along it: where the centroids meet (they
        // were all put at x = 3 in the map, the same points in the local map)
        let t = pose.translation.vector;
        assert!((t - truth().translation.vector).yz().norm() < 1e-9, "{t}");
        assert!((t.x - truth().translation.vector.x).abs() < 1e-9, "{t}");
    }

    #[test]
    fn placement_follows_the_weighted_centroids() {
        let mut pairs = anchored([3.0, 3.0, 3.0]);
        // the map's floor segment is centred 4 m further along than the local one
        pairs[2].global_centroid.x += 4.0;
        pairs[2].weight = 3.0;
        let axis_local = Unit::new_normalize(truth().inverse().rotation * Vector3::x());
        let pose = solve_partial(&pairs, &axis_local, &SolverConfig::default()).expect("pose");
        // the two walls (weight 1 each) say 0, the floor (weight 3) says 4: 3·4 / 5
        let shift = pose.translation.vector.x - truth().translation.vector.x;
        assert!((shift - 2.4).abs() < 1e-9, "{shift}");
    }

    #[test]
    fn parallel_planes_alone_are_refused() {
        let pairs = anchored([3.0, 3.0, 3.0]);
        let axis_local = Unit::new_normalize(truth().inverse().rotation * Vector3::x());
        let walls = solve_partial(&pairs[..2], &axis_local, &SolverConfig::default());
        assert!(
            matches!(walls, Err(SolveFailure::UnfixedRotation { .. })),
            "{walls:?}"
        );
        let one = solve_partial(&pairs[..1], &axis_local, &SolverConfig::default());
        assert!(matches!(
            one,
            Err(SolveFailure::TooFewPairs { got: 1, need: 2 })
        ));
    }

    #[test]
    fn extent_variance_is_that_of_a_uniform_position() {
        let points = [Point3::new(2.0, 5.0, 1.0), Point3::new(14.0, -1.0, 0.0)];
        let variance = extent_variance(&points, &Vector3::x());
        assert!((variance - 12.0).abs() < 1e-12, "{variance}");
        assert_eq!(extent_variance(&[], &Vector3::x()), 0.0);
    }
}
