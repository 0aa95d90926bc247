//! Top views in SVG, shared by `planeloc map draw` and `planeloc eval`: a drawing's frame
//! (the two axes across "up", its scale, a scale bar) and a map's segments seen from above.
//!
//! A segment is drawn by its hull outline projected on the plane across "up", coloured by its
//! normal: walls (normals within 30° of horizontal) as lines whose hue is the direction they
//! face, floors and other upward-facing planes (tables) as light fills, darker the higher they
//! lie, ceilings and other downward-facing planes as dashed outlines (filled they would hide
//! everything under them), slanted planes as grey outlines. "Up" is the map's stored gravity,
//! else the caller's choice (`--up`, or the axis along which a trajectory varies least, turned
//! toward [`upward_area`]).
//!
//! [`write_picture`] writes a drawing and, when asked, a PNG rendering of it beside it (resvg,
//! feature `png`, on by default). Text is drawn with the system's fonts; on a machine without
//! any, the PNG has every line, fill and mark but no labels (the SVG keeps them).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Result;
use planeloc_io::atomic::write_atomic;

use nalgebra::Vector3;
use planeloc::geometry::perpendicular_basis;
use planeloc::map::LocalizationMap;

/// Side of a drawing in pixels (without margins).
pub const SIZE: f64 = 800.0;
/// Margin around a drawing in pixels.
pub const MARGIN: f64 = 40.0;

/// A planar segment counts as a wall when its normal is within this of horizontal (sine).
const WALL_MAX_UP_COMPONENT: f64 = 0.5;

/// The frame of a top view: where a 3-D point lands in the picture.
#[derive(Debug, Clone, PartialEq)]
pub struct TopView {
    /// Picture x axis in 3-D.
    pub u: Vector3<f64>,
    /// Picture y axis in 3-D (up in the picture).
    pub v: Vector3<f64>,
    /// Smallest `(u, v)` coordinates of the drawn extent.
    min: [f64; 2],
    /// Pixels per metre.
    pub scale: f64,
}

impl TopView {
    /// A view along `-up` (unit) fitting every point of `extent`.
    pub fn looking_down(up: &Vector3<f64>, extent: impl IntoIterator<Item = Vector3<f64>>) -> Self {
        let (u, v) = perpendicular_basis(up);
        Self::with_axes(u, v, extent)
    }

    /// A view with picture axes `u`, `v` fitting every point of `extent`.
    pub fn with_axes(
        u: Vector3<f64>,
        v: Vector3<f64>,
        extent: impl IntoIterator<Item = Vector3<f64>>,
    ) -> Self {
        let (min, max) = extent.into_iter().fold(
            ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
            |(lo, hi), p| {
                let (a, b) = (p.dot(&u), p.dot(&v));
                ([lo[0].min(a), lo[1].min(b)], [hi[0].max(a), hi[1].max(b)])
            },
        );
        let (min, span) = if min[0].is_finite() && max[0] >= min[0] {
            (min, (max[0] - min[0]).max(max[1] - min[1]).max(1e-6))
        } else {
            ([0.0; 2], 1.0)
        };
        Self {
            u,
            v,
            min,
            scale: SIZE / span,
        }
    }

    /// The pixel of `p`.
    pub fn px(&self, p: &Vector3<f64>) -> (f64, f64) {
        let x = MARGIN + (p.dot(&self.u) - self.min[0]) * self.scale;
        let y = MARGIN + SIZE - (p.dot(&self.v) - self.min[1]) * self.scale;
        (x, y)
    }

    /// The SVG's opening tag and white background.
    pub fn open(&self) -> String {
        let side = SIZE + 2.0 * MARGIN;
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{side:.0}\" height=\"{side:.0}\" \
             viewBox=\"0 0 {side:.0} {side:.0}\">\n<rect width=\"100%\" height=\"100%\" \
             fill=\"white\"/>\n"
        )
    }

    /// A scale bar of a round length (a power of ten near a quarter of the width) at the
    /// bottom left.
    pub fn scale_bar(&self) -> String {
        let side = SIZE + 2.0 * MARGIN;
        let bar_m = 10f64.powf((SIZE / self.scale / 4.0).log10().floor());
        format!(
            "<line x1=\"{m:.0}\" y1=\"{y:.0}\" x2=\"{x2:.1}\" y2=\"{y:.0}\" stroke=\"black\" \
             stroke-width=\"3\"/><text x=\"{m:.0}\" y=\"{ty:.0}\" font-family=\"sans-serif\" \
             font-size=\"14\">{bar_m} m</text>\n",
            m = MARGIN,
            y = side - 12.0,
            x2 = MARGIN + bar_m * self.scale,
            ty = side - 18.0,
        )
    }
}

/// The map's up direction: against its stored gravity.
pub fn map_up(map: &LocalizationMap) -> Option<Vector3<f64>> {
    map.gravity.map(|g| -g.down.into_inner())
}

/// The signed area `Σ a (n · up)` of the segments whose normal lies within 30° of `±up`: a
/// camera sees floors and table tops from above, so it is positive along the true up, while
/// opposite walls cancel.
pub fn upward_area(map: &LocalizationMap, up: &Vector3<f64>) -> f64 {
    let near = 30f64.to_radians().cos();
    map.segments
        .iter()
        .map(|s| (s.segment.plane.normal.dot(up), s.segment.area_m2()))
        .filter(|(along, area)| along.abs() > near && area.is_finite())
        .map(|(along, area)| along * area)
        .sum()
}

/// Every hull vertex of the map's segments, for a view's extent.
pub fn map_extent(map: &LocalizationMap) -> Vec<Vector3<f64>> {
    map.segments
        .iter()
        .flat_map(|s| s.segment.hull.vertices_3d())
        .map(|p| p.coords)
        .collect()
}

/// How a segment is drawn from above.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    /// Facing up, at this height.
    Upward(f64),
    /// Facing down.
    Downward,
    /// Vertical, facing this azimuth (radians in the picture).
    Wall(f64),
    /// Neither.
    Slanted,
}

/// The map's segments seen from above in `view` (unit `up`), as SVG elements: upward fills
/// first (lowest first), then slanted and downward outlines, then walls (module doc).
pub fn map_layer(view: &TopView, map: &LocalizationMap, up: &Vector3<f64>) -> String {
    let mut drawn: Vec<(Kind, String)> = map
        .segments
        .iter()
        .filter_map(|s| {
            let n = s.segment.plane.normal.into_inner();
            let vertices = s.segment.hull.vertices_3d();
            if vertices.len() < 2 {
                return None;
            }
            let points: Vec<String> = vertices
                .iter()
                .map(|p| {
                    let (x, y) = view.px(&p.coords);
                    format!("{x:.1},{y:.1}")
                })
                .collect();
            let along_up = n.dot(up);
            let kind = if along_up.abs() < WALL_MAX_UP_COMPONENT {
                Kind::Wall(n.dot(&view.v).atan2(n.dot(&view.u)))
            } else if along_up > 1.0 - WALL_MAX_UP_COMPONENT {
                Kind::Upward(s.segment.stats.mean.coords.dot(up))
            } else if along_up < WALL_MAX_UP_COMPONENT - 1.0 {
                Kind::Downward
            } else {
                Kind::Slanted
            };
            Some((kind, points.join(" ")))
        })
        .collect();
    let heights: Vec<f64> = drawn
        .iter()
        .filter_map(|(k, _)| match k {
            Kind::Upward(h) => Some(*h),
            _ => None,
        })
        .collect();
    let lowest = heights.iter().copied().fold(f64::INFINITY, f64::min);
    let highest = heights.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let order = |k: &Kind| match k {
        Kind::Upward(h) => (0, *h),
        Kind::Slanted => (1, 0.0),
        Kind::Downward => (2, 0.0),
        Kind::Wall(_) => (3, 0.0),
    };
    drawn.sort_by(|(a, _), (b, _)| {
        let (ka, ha) = order(a);
        let (kb, hb) = order(b);
        ka.cmp(&kb).then(ha.total_cmp(&hb))
    });
    let mut svg = String::new();
    for (kind, points) in drawn {
        let _ = match kind {
            Kind::Upward(h) => {
                let t = if highest > lowest {
                    (h - lowest) / (highest - lowest)
                } else {
                    0.0
                };
                let grey = (235.0 - 75.0 * t).round() as u8;
                writeln!(
                    svg,
                    r##"<polygon points="{points}" fill="rgb({grey},{grey},{grey})" stroke="#999" stroke-width="0.5"/>"##
                )
            }
            Kind::Downward => writeln!(
                svg,
                r##"<polygon points="{points}" fill="none" stroke="#bbb" stroke-width="0.8" stroke-dasharray="3 3"/>"##
            ),
            Kind::Slanted => writeln!(
                svg,
                r##"<polygon points="{points}" fill="none" stroke="#888" stroke-width="1"/>"##
            ),
            Kind::Wall(azimuth) => {
                let hue = azimuth.to_degrees().rem_euclid(360.0);
                writeln!(
                    svg,
                    r#"<polygon points="{points}" fill="none" stroke="hsl({hue:.0},70%,40%)" stroke-width="2"/>"#
                )
            }
        };
    }
    svg
}

/// The legend of [`map_layer`] as one text line at `y` pixels.
pub fn map_legend(y: f64) -> String {
    format!(
        r##"<text x="{m:.0}" y="{y:.0}" font-family="sans-serif" font-size="13">map from above: walls coloured by the direction they face, floors and tables grey (darker higher), ceilings dashed</text>
"##,
        m = MARGIN
    )
}

/// Writes `svg` to `path` and, with `png`, its rendering to `path` with the extension `.png`;
/// both atomically. Returns the files written.
pub fn write_picture(path: &Path, svg: &str, png: bool) -> Result<Vec<PathBuf>> {
    write_atomic(path, svg.as_bytes())?;
    let mut written = vec![path.to_path_buf()];
    if png {
        let png_path = path.with_extension("png");
        write_atomic(&png_path, &render_png(svg, path)?)?;
        written.push(png_path);
    }
    Ok(written)
}

/// The drawing rendered at its own pixel size (`path` names it in errors).
#[cfg(feature = "png")]
fn render_png(svg: &str, path: &Path) -> Result<Vec<u8>> {
    use anyhow::Context;
    use resvg::{tiny_skia, usvg};
    let fonts = usvg::FontdbResolver::system();
    let resolvers = usvg::Resolvers {
        font: &fonts,
        ..usvg::Resolvers::default()
    };
    let tree = usvg::Tree::from_str(svg, &usvg::Options::default(), &resolvers)
        .with_context(|| format!("{}: cannot render the drawing", path.display()))?;
    let size = tree.size().to_int_size();
    let mut pixmap = tiny_skia::Pixmap::new(size.width(), size.height())
        .with_context(|| format!("{}: empty drawing", path.display()))?;
    pixmap.fill(tiny_skia::Color::WHITE);
    resvg::render(&tree, tiny_skia::Transform::default(), &mut pixmap.as_mut());
    pixmap
        .encode_png()
        .with_context(|| format!("{}: cannot encode the PNG", path.display()))
}

/// Without the `png` feature there is no renderer.
#[cfg(not(feature = "png"))]
fn render_png(_svg: &str, path: &Path) -> Result<Vec<u8>> {
    anyhow::bail!(
        "{}: --png needs planeloc built with the `png` feature (on by default)",
        path.display()
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Unit};
    use planeloc::extract::descriptor::ColorHistogram;
    use planeloc::geometry::{Plane, PointStats, SegmentHull};
    use planeloc::map::MapSegment;
    use planeloc::segment::{PixelMask, Segment};

    /// A rectangle from `corner` spanned by `a` and `b`, its normal along `a × b`.
    fn rectangle(corner: Point3<f64>, a: Vector3<f64>, b: Vector3<f64>) -> Segment {
        let points: Vec<Point3<f64>> = (0..=20)
            .flat_map(|i| {
                (0..=20).map(move |j| corner + a * (i as f64 / 20.0) + b * (j as f64 / 20.0))
            })
            .collect();
        let plane = Plane::from_normal_and_point(Unit::new_normalize(a.cross(&b)), &corner);
        Segment {
            stats: PointStats::from_points(&points),
            plane,
            hull: SegmentHull::from_points(&plane, &points, 0.0, 10.0, 0.0).expect("hull"),
            points,
            histogram: ColorHistogram::from_colors([[128, 128, 128]], 2, 2),
            image_area_px: 0,
            mask: PixelMask::from_indices(1, 1, &[]),
            descriptor: None,
        }
    }

    /// A 4×3 m floor at z = 0, a wall at y = 3 facing −y, a ceiling at z = 2.5 facing down.
    fn room() -> LocalizationMap {
        let (x, y, z) = (Vector3::x(), Vector3::y(), Vector3::z());
        let segments = [
            rectangle(Point3::origin(), x * 4.0, y * 3.0),
            rectangle(Point3::new(0.0, 3.0, 0.0), z * 2.5, x * 4.0),
            rectangle(Point3::new(0.0, 0.0, 2.5), y * 3.0, x * 4.0),
        ];
        LocalizationMap {
            segments: segments
                .into_iter()
                .zip(0..)
                .map(|(segment, id)| MapSegment {
                    id,
                    segment,
                    views: Vec::new(),
                })
                .collect(),
            gravity: None,
        }
    }

    #[test]
    fn floors_fill_walls_stroke_ceilings_dash() {
        let map = room();
        let up = Vector3::z();
        let view = TopView::looking_down(&up, map_extent(&map));
        let svg = map_layer(&view, &map, &up);
        assert_eq!(svg.matches("<polygon").count(), 3, "{svg}");
        assert_eq!(svg.matches("fill=\"rgb(").count(), 1, "{svg}");
        assert_eq!(svg.matches("stroke-dasharray").count(), 1, "{svg}");
        assert_eq!(svg.matches("hsl(").count(), 1, "{svg}");
        // the floor is drawn first, under the rest
        assert!(
            svg.lines().next().is_some_and(|l| l.contains("rgb(")),
            "{svg}"
        );
        // 4 m across 800 px
        assert!((view.scale - SIZE / 4.0).abs() < 1e-9, "{}", view.scale);
        assert!(view.scale_bar().contains(">1 m<"));
    }
}
