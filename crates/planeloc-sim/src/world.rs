//! A synthetic world: primitives with materials and ground-truth plane labels, the list of
//! planar surfaces, lighting and named camera trajectories; and the builder the presets use.
//!
//! Frame convention: the world frame has z up and the floor at z = 0 (TUM's ground-truth
//! frames are arbitrary, so nothing downstream depends on this).
//!
//! Plane labels: every rectangle gets a ground-truth plane id (`u16 ≥ 1`). Coplanar faces of
//! *different* objects get *different* ids (two table tops at the same height are two planes;
//! a cabinet's back and the wall behind it too), because the segment-level tests match
//! segments to physical surfaces. The only sharing is by construction: the pieces of one wall
//! around a door opening, or the two halves of a floor, are one surface and share one id.
//! Non-planar shapes (cylinders — including their small top cap — and spheres) get label 0.

use nalgebra::{Point3, Rotation3, Vector3};
use planeloc::Plane;

use crate::shape::{Cylinder, Rect, Shape, Sphere};
use crate::texture::{Lighting, Material};
use crate::trajectory::TrajectorySpec;

/// A shape with its appearance and ground-truth label (0 = not a planar surface).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Primitive {
    /// Geometry in the world frame.
    pub shape: Shape,
    /// Appearance.
    pub material: Material,
    /// Ground-truth plane id, 0 for non-planar shapes.
    pub label: u16,
}

/// One ground-truth planar surface (a rectangle) for other stages' tests. Several entries
/// may share an `id` when they are pieces of one physical surface (a wall with a door).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarSurface {
    /// Ground-truth plane id (`≥ 1`), as written in label images.
    pub id: u16,
    /// The plane in the world frame, normal towards the visible side.
    pub plane: Plane,
    /// The rectangle's corners in the world frame, counter-clockwise seen from the front.
    pub corners: [Point3<f64>; 4],
    /// Mean colour.
    pub colour: [u8; 3],
}

/// A world ready to render.
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    /// Preset name.
    pub name: String,
    /// All primitives.
    pub primitives: Vec<Primitive>,
    /// Lighting.
    pub lighting: Lighting,
    /// Named camera trajectories, all in this world's frame.
    pub trajectories: Vec<TrajectorySpec>,
}

impl World {
    /// The ground-truth planar surfaces (one per rectangle).
    pub fn surfaces(&self) -> Vec<PlanarSurface> {
        self.primitives
            .iter()
            .filter_map(|p| match p.shape {
                Shape::Rect(r) if p.label > 0 => Some(PlanarSurface {
                    id: p.label,
                    plane: r.plane(),
                    corners: r.corners(),
                    colour: p.material.mean_colour(),
                }),
                _ => None,
            })
            .collect()
    }

    /// The plane of ground-truth id `id` in the world frame, if it exists.
    pub fn plane(&self, id: u16) -> Option<Plane> {
        self.primitives.iter().find_map(|p| match p.shape {
            Shape::Rect(r) if p.label == id && id > 0 => Some(r.plane()),
            _ => None,
        })
    }

    /// The trajectory named `name`.
    pub fn trajectory(&self, name: &str) -> Option<&TrajectorySpec> {
        self.trajectories.iter().find(|t| t.name == name)
    }

    /// Names of this world's trajectories.
    pub fn trajectory_names(&self) -> Vec<&str> {
        self.trajectories.iter().map(|t| t.name.as_str()).collect()
    }
}

/// Which faces of a box to leave out (faces nobody can see).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct HiddenFaces {
    /// Leave out the bottom face (box stands on the floor).
    pub bottom: bool,
    /// Leave out the top face (box touches the ceiling).
    pub top: bool,
}

impl HiddenFaces {
    /// Only the bottom face is hidden.
    pub const ON_FLOOR: Self = Self {
        bottom: true,
        top: false,
    };
    /// Floor-to-ceiling.
    pub const FLOOR_TO_CEILING: Self = Self {
        bottom: true,
        top: true,
    };
}

/// Incrementally builds a [`World`], handing out plane ids.
#[derive(Debug, Clone)]
pub struct WorldBuilder {
    name: String,
    primitives: Vec<Primitive>,
    next_id: u16,
}

impl WorldBuilder {
    /// An empty world.
    pub fn new(name: &str) -> Self {
        Self {
            name: name.to_owned(),
            primitives: Vec::new(),
            next_id: 1,
        }
    }

    /// A fresh plane id.
    pub fn new_id(&mut self) -> u16 {
        let id = self.next_id;
        self.next_id = self.next_id.saturating_add(1);
        id
    }

    /// Adds a rectangle `origin + [0,1]·side_u + [0,1]·side_v`, visible from the side of
    /// `side_u × side_v`, with plane id `id`. Degenerate rectangles are skipped.
    pub fn rect_with_id(
        &mut self,
        origin: Point3<f64>,
        side_u: Vector3<f64>,
        side_v: Vector3<f64>,
        material: Material,
        id: u16,
    ) {
        if let Some(rect) = Rect::from_sides(origin, side_u, side_v) {
            self.primitives.push(Primitive {
                shape: Shape::Rect(rect),
                material,
                label: id,
            });
        }
    }

    /// Adds a rectangle with a fresh plane id and returns the id.
    pub fn rect(
        &mut self,
        origin: Point3<f64>,
        side_u: Vector3<f64>,
        side_v: Vector3<f64>,
        material: Material,
    ) -> u16 {
        let id = self.new_id();
        self.rect_with_id(origin, side_u, side_v, material, id);
        id
    }

    /// Adds a box standing on `base_centre` (centre of its bottom face) with the given size
    /// `(length along its x, depth along its y, height)` and rotated by `yaw` about world z.
    /// Each visible face gets its own id; faces in `hidden` are left out. Texture axes turn
    /// with the box, so rotated copies look identical.
    pub fn cuboid(
        &mut self,
        base_centre: Point3<f64>,
        size: Vector3<f64>,
        yaw: f64,
        material: Material,
        hidden: HiddenFaces,
    ) {
        let rot = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw);
        let ex = rot * Vector3::x() * size.x;
        let ey = rot * Vector3::y() * size.y;
        let ez = Vector3::z() * size.z;
        let lo = base_centre - 0.5 * ex - 0.5 * ey;
        let hi = lo + ex + ey + ez;
        // Each face: corner, side_u, side_v with side_u × side_v pointing outwards.
        let faces = [
            (lo, ex, ez, false),          // front (−y)
            (lo, ez, ey, false),          // left (−x)
            (hi, -ez, -ex, false),        // back (+y)
            (hi, -ey, -ez, false),        // right (+x)
            (hi, -ex, -ey, !hidden.top),  // top (+z)
            (lo, ey, ex, !hidden.bottom), // bottom (−z)
        ];
        for (i, (corner, su, sv, show)) in faces.into_iter().enumerate() {
            if i < 4 || show {
                self.rect(corner, su, sv, material);
            }
        }
    }

    /// Adds an upright cylinder (label 0).
    pub fn cylinder(&mut self, base: Point3<f64>, radius: f64, height: f64, material: Material) {
        self.primitives.push(Primitive {
            shape: Shape::Cylinder(Cylinder::upright(base, radius, height)),
            material,
            label: 0,
        });
    }

    /// Adds a sphere (label 0).
    pub fn sphere(&mut self, centre: Point3<f64>, radius: f64, material: Material) {
        self.primitives.push(Primitive {
            shape: Shape::Sphere(Sphere { centre, radius }),
            material,
            label: 0,
        });
    }

    /// Adds a vertical wall from `from` to `to` (floor points, z = 0) of height `height`,
    /// visible from the left of the direction `from → to` (seen from above), with door
    /// openings given as `(offset along the wall, width, height)`. All pieces share one id,
    /// which is returned.
    pub fn wall(
        &mut self,
        from: Point3<f64>,
        to: Point3<f64>,
        height: f64,
        doors: &[(f64, f64, f64)],
        material: Material,
    ) -> u16 {
        let id = self.new_id();
        let along = to - from;
        let length = along.norm();
        let dir = along / length;
        let up = Vector3::z();
        let mut start = 0.0;
        for &(offset, width, door_height) in doors {
            // Piece left of the door, then the lintel above it.
            self.rect_with_id(
                from + dir * start,
                up * height,
                dir * (offset - start),
                material,
                id,
            );
            self.rect_with_id(
                from + dir * offset + up * door_height,
                up * (height - door_height),
                dir * width,
                material,
                id,
            );
            start = offset + width;
        }
        self.rect_with_id(
            from + dir * start,
            up * height,
            dir * (length - start),
            material,
            id,
        );
        id
    }

    /// Adds a horizontal rectangle at height `z` over `[x0, x1] × [y0, y1]`, facing up
    /// (`up = true`, a floor) or down (a ceiling), with a fresh id.
    pub fn horizontal(
        &mut self,
        x: (f64, f64),
        y: (f64, f64),
        z: f64,
        up: bool,
        material: Material,
    ) -> u16 {
        let origin = Point3::new(x.0, y.0, z);
        let sx = Vector3::x() * (x.1 - x.0);
        let sy = Vector3::y() * (y.1 - y.0);
        if up {
            self.rect(origin, sx, sy, material)
        } else {
            self.rect(origin, sy, sx, material)
        }
    }

    /// Finishes the world with its trajectories.
    pub fn build(self, lighting: Lighting, trajectories: Vec<TrajectorySpec>) -> World {
        World {
            name: self.name,
            primitives: self.primitives,
            lighting,
            trajectories,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cuboid_faces_point_outwards() {
        let mut b = WorldBuilder::new("t");
        let centre = Point3::new(1.0, 2.0, 0.0);
        let size = Vector3::new(0.6, 0.4, 0.9);
        b.cuboid(
            centre,
            size,
            0.3,
            Material::plain([0.5; 3], 1),
            HiddenFaces::default(),
        );
        let world = b.build(Lighting::default(), Vec::new());
        let surfaces = world.surfaces();
        assert_eq!(surfaces.len(), 6);
        let box_centre = centre + Vector3::z() * 0.45;
        for s in &surfaces {
            assert!(
                s.plane.signed_distance(&box_centre) < -0.19,
                "face {} points inwards",
                s.id
            );
            for c in &s.corners {
                assert!(s.plane.signed_distance(c).abs() < 1e-12);
            }
        }
        let ids: std::collections::BTreeSet<u16> = surfaces.iter().map(|s| s.id).collect();
        assert_eq!(ids.len(), 6);
    }

    #[test]
    fn wall_with_door_shares_one_id() {
        let mut b = WorldBuilder::new("t");
        let id = b.wall(
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(4.0, 0.0, 0.0),
            2.5,
            &[(1.0, 1.0, 2.0)],
            Material::plain([0.5; 3], 1),
        );
        let world = b.build(Lighting::default(), Vec::new());
        let surfaces = world.surfaces();
        assert_eq!(surfaces.len(), 3);
        assert!(surfaces.iter().all(|s| s.id == id));
        // Visible from +y (left of +x seen from above).
        assert!(surfaces[0].plane.normal.y > 0.99);
    }
}
