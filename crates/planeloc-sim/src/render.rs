//! Ray casting of a [`World`] into noise-free depth, plane labels, colour and the cosine of
//! the incidence angle.
//!
//! Object-order ray casting with a depth buffer: for each view every primitive is moved into
//! the camera frame, back faces are dropped, its hull is clipped against a near plane and
//! projected to a pixel rectangle (frustum culling and a screen-space bounding box in one),
//! and only the rays through that rectangle are intersected with it. The ray through pixel
//! `(u, v)` is `((u − c_x)/f_x, (v − c_y)/f_y, 1)`, so the hit parameter is the depth `z`.
//! A second pass shades the surviving hits (texture × Lambertian shading from
//! [`crate::texture`]). Buffers are allocated once per view, never per pixel.

use nalgebra::{Point3, Vector3};
use planeloc::{DepthImage, Image, PinholeCamera, Pose, RgbImage};

use crate::shape::{Caster, Shape};
use crate::texture::to_u8;
use crate::world::World;

/// Rays closer than this (metres) are not rendered; hulls are clipped against it.
const NEAR: f64 = 0.05;
/// Marks a pixel that no primitive covers.
const NO_HIT: u32 = u32::MAX;

/// Everything a view of a world yields, noise-free.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderedView {
    /// Exact depth along the optical axis in metres; 0 where no surface is hit.
    pub depth: DepthImage,
    /// Ground-truth plane id of the visible surface; 0 for non-planar surfaces or nothing.
    pub labels: Image<u16>,
    /// Shaded colour; black where nothing is hit.
    pub rgb: RgbImage,
    /// `|n · r̂|`: cosine of the angle between the viewing ray and the surface normal
    /// (1 head-on, 0 grazing); 0 where nothing is hit.
    pub cos_incidence: Image<f32>,
}

/// Inclusive pixel rectangle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct PixelBounds {
    u0: usize,
    u1: usize,
    v0: usize,
    v1: usize,
}

/// Renders `world` seen by `camera` at pose `t_world_cam`.
pub fn render(world: &World, camera: &PinholeCamera, t_world_cam: &Pose) -> RenderedView {
    let (width, height) = (camera.width as usize, camera.height as usize);
    let xs: Vec<f64> = (0..width)
        .map(|u| (u as f64 - camera.cx) / camera.fx)
        .collect();
    let ys: Vec<f64> = (0..height)
        .map(|v| (v as f64 - camera.cy) / camera.fy)
        .collect();
    let t_cam_world = t_world_cam.inverse();
    let shapes: Vec<Shape> = world
        .primitives
        .iter()
        .map(|p| p.shape.in_camera(&t_cam_world))
        .collect();
    let mut zbuf = vec![f64::INFINITY; width * height];
    let mut hits = vec![NO_HIT; width * height];
    for (index, shape) in shapes.iter().enumerate() {
        if !shape.faces_origin() {
            continue;
        }
        if let Some(bounds) = pixel_bounds(shape, camera) {
            let index = index as u32;
            let target = ScanTarget {
                xs: &xs,
                ys: &ys,
                width,
                zbuf: &mut zbuf,
                hits: &mut hits,
            };
            match shape.caster() {
                Caster::Rect(r) => target.scan(bounds, index, |x, y| r.depth(x, y)),
                Caster::Sphere(s) => target.scan(bounds, index, |x, y| s.depth(x, y)),
                cylinder => target.scan(bounds, index, |x, y| cylinder.depth(x, y)),
            }
        }
    }
    shade(
        world,
        &shapes,
        camera,
        t_cam_world.rotation * world.lighting.to_light_in_world,
        &xs,
        &ys,
        &zbuf,
        &hits,
    )
}

/// The depth buffer and the ray tables a shape is cast into.
struct ScanTarget<'a> {
    xs: &'a [f64],
    ys: &'a [f64],
    width: usize,
    zbuf: &'a mut [f64],
    hits: &'a mut [u32],
}

impl ScanTarget<'_> {
    /// Intersects the rays of `bounds` with one shape (`depth` of the ray `(x, y, 1)`) and
    /// keeps the nearer hits, marked with `index`.
    #[inline(always)]
    fn scan(self, bounds: PixelBounds, index: u32, depth: impl Fn(f64, f64) -> Option<f64>) {
        let xrow = &self.xs[bounds.u0..=bounds.u1];
        for (v, &y) in self
            .ys
            .iter()
            .enumerate()
            .take(bounds.v1 + 1)
            .skip(bounds.v0)
        {
            let row = v * self.width;
            let zrow = &mut self.zbuf[row + bounds.u0..=row + bounds.u1];
            let hrow = &mut self.hits[row + bounds.u0..=row + bounds.u1];
            for ((z_best, hit), &x) in zrow.iter_mut().zip(hrow.iter_mut()).zip(xrow) {
                if let Some(z) = depth(x, y)
                    && z >= NEAR
                    && z < *z_best
                {
                    *z_best = z;
                    *hit = index;
                }
            }
        }
    }
}

/// Pixel rectangle covering the shape's hull clipped to `z ≥ NEAR`, or `None` if the hull
/// is entirely behind the near plane or outside the image.
fn pixel_bounds(shape: &Shape, camera: &PinholeCamera) -> Option<PixelBounds> {
    let (points, edges) = shape.hull();
    let mut lo = (f64::INFINITY, f64::INFINITY);
    let mut hi = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    let mut add = |p: &Point3<f64>| {
        let u = camera.fx * p.x / p.z + camera.cx;
        let v = camera.fy * p.y / p.z + camera.cy;
        lo = (lo.0.min(u), lo.1.min(v));
        hi = (hi.0.max(u), hi.1.max(v));
    };
    for p in points.iter().filter(|p| p.z >= NEAR) {
        add(p);
    }
    for &(a, b) in edges {
        let (pa, pb) = (points[a], points[b]);
        if (pa.z - NEAR) * (pb.z - NEAR) < 0.0 {
            let t = (NEAR - pa.z) / (pb.z - pa.z);
            add(&(pa + (pb - pa) * t));
        }
    }
    let (w, h) = (f64::from(camera.width), f64::from(camera.height));
    if lo.0 > hi.0 || hi.0 < 0.0 || hi.1 < 0.0 || lo.0 > w - 1.0 || lo.1 > h - 1.0 {
        return None;
    }
    Some(PixelBounds {
        u0: lo.0.floor().max(0.0) as usize,
        u1: hi.0.ceil().min(w - 1.0) as usize,
        v0: lo.1.floor().max(0.0) as usize,
        v1: hi.1.ceil().min(h - 1.0) as usize,
    })
}

/// Second pass: depth, labels, colour and incidence from the depth buffer.
#[allow(clippy::too_many_arguments)]
fn shade(
    world: &World,
    shapes: &[Shape],
    camera: &PinholeCamera,
    to_light_in_cam: Vector3<f64>,
    xs: &[f64],
    ys: &[f64],
    zbuf: &[f64],
    hits: &[u32],
) -> RenderedView {
    let (w, h) = (camera.width, camera.height);
    let mut view = RenderedView {
        depth: Image::filled(w, h, 0.0),
        labels: Image::filled(w, h, 0),
        rgb: Image::filled(w, h, [0; 3]),
        cos_incidence: Image::filled(w, h, 0.0),
    };
    let pixels = ys.iter().flat_map(|&y| xs.iter().map(move |&x| (x, y)));
    for (i, ((&z, &hit), (x, y))) in zbuf.iter().zip(hits).zip(pixels).enumerate() {
        let (Some(primitive), Some(shape)) =
            (world.primitives.get(hit as usize), shapes.get(hit as usize))
        else {
            continue;
        };
        let ray = Vector3::new(x, y, 1.0);
        let point = Point3::from(ray * z);
        let surface = shape.surface_point(&point);
        let ray_dir = ray.normalize();
        let albedo = primitive
            .material
            .albedo(surface.coordinates.0, surface.coordinates.1);
        let light = world
            .lighting
            .shade(&surface.normal, &ray_dir, &to_light_in_cam);
        view.depth.data[i] = z as f32;
        view.labels.data[i] = primitive.label;
        view.rgb.data[i] = albedo.map(|c| to_u8(c * light));
        view.cos_incidence.data[i] = surface.normal.dot(&ray_dir).abs() as f32;
    }
    view
}
