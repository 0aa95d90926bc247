//! Every tunable parameter of the pipeline, with its paper symbol, in one [`Config`]
//! (SPEC.md §1–§6 and the reference-code values of §10).
//!
//! Sections follow the data flow: [`ExtractConfig`] (RGB-D segmentation, [RAS19] §3.1),
//! [`MergedMapConfig`] (PlaneLoc map, [RAS19] §3.2–3.4), [`ViewMapConfig`] (PlaneLoc2 map,
//! [ACC22] §V-A), [`StereoConfig`] (depth with uncertainty, [RAL22], [ACC22] §IV-A) and
//! [`LocalizeConfig`] ([ECMR17] §IV–V, [RAS19] §4, [ACC22] §V-B) with one sub-section per
//! localization stage. Two presets reproduce the papers: [`Config::planeloc`] ([RAS19]; equal
//! to `Config::default()`) and [`Config::planeloc2`] ([ACC22], with the reference code's
//! launch-file values where the paper and the code disagree; each such field says so).
//!
//! # TOML
//! A file holds any subset of the keys, grouped in tables named after the sections
//! (`[localize.solver]`), plus an optional top-level `preset = "planeloc" | "planeloc2"`
//! (default `"planeloc"`) naming the preset the file overrides. Unknown keys, values of the
//! wrong type and values out of range are errors naming the full dotted key, e.g.
//! `localize.solver.max_rms_residual must be > 0, got -1.0`. [`Config::to_toml_string`] writes
//! every key, so its output reads back to the same configuration. TOML has no "none": an
//! optional field (only [`DensityConfig::max_kernels`]) that is unset is simply absent, which
//! reads back as the `planeloc` preset's `None`.
//!
//! # One source of truth
//! Each leaf section is declared once through the `section!` macro below: for every field its
//! doc comment (meaning, paper symbol, section), type, PlaneLoc default and allowed range.
//! From that single declaration the macro generates the struct (its rustdoc gets a generated
//! "Default / Allowed" line, so the stated default can never drift from the code), its
//! `Default` impl, and a static table of [`FieldSpec`]s. That table drives the TOML key and
//! type checks, [`Config::validate`] and [`reference_markdown`] (a Markdown configuration
//! reference with both presets' values, rendered from the presets themselves). Tests check
//! that the table and the serde layout agree and that every value in which PlaneLoc2 differs
//! from PlaneLoc is mentioned in the field's doc.
//!
//! # Deliberate differences
//! - The evaluation criterion (SPEC §7, "correct if ‖log‖² ≤ 0.16" / "0.5 m and 10°") lives in
//!   [`crate::eval::Criterion`], its one home, not here.
//! - The stereo matcher's own parameters (`max_disparity`, census window, SGM penalties,
//!   softmax temperature) are not in the papers, which use a learned cost volume (PSMNet-style,
//!   [RAL22]); they configure our classical semi-global-matching substitute.
//! - The histogram uses hue *and* saturation (the reference code histograms hue twice, SPEC §9).

// Paper citations such as [RAS19] are plain text, not intra-doc links.
#![allow(rustdoc::broken_intra_doc_links)]

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// One field of a leaf section, as declared in this module: what the configuration reference,
/// the TOML key check and the range validation are generated from.
#[derive(Debug, Clone, Copy)]
pub struct FieldSpec {
    /// Field name, i.e. the last component of its dotted TOML key.
    pub name: &'static str,
    /// The value's type as written in TOML (see [`TomlType`]).
    pub toml_type: &'static str,
    /// The field's doc comment (meaning, paper symbol and section), one line per doc line.
    pub doc: &'static str,
    /// Allowed values (checked for every number, element-wise for arrays).
    pub range: Range,
    /// Checks that a TOML value has the field's type; the error says what was expected.
    check_type: fn(&toml::Value) -> Result<(), String>,
}

/// How values of a field type are written in TOML, as shown in the configuration reference.
pub trait TomlType {
    /// Short description, e.g. `float` or `one of: "hull" "centroid"`.
    const TOML_TYPE: &'static str;
}

impl TomlType for f64 {
    const TOML_TYPE: &'static str = "float";
}

impl TomlType for usize {
    const TOML_TYPE: &'static str = "integer >= 0";
}

impl TomlType for i32 {
    const TOML_TYPE: &'static str = "integer";
}

impl TomlType for bool {
    const TOML_TYPE: &'static str = "boolean";
}

impl TomlType for [f64; 6] {
    const TOML_TYPE: &'static str = "array of 6 floats";
}

impl TomlType for Option<usize> {
    const TOML_TYPE: &'static str = "integer >= 0, or absent";
}

/// Allowed values of a numeric field (integers are compared as `f64`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    /// Any value of the field's type.
    Any,
    /// Strictly greater than the bound.
    Gt(f64),
    /// Greater than or equal to the bound.
    Ge(f64),
    /// Within the closed interval.
    Within(f64, f64),
}

impl Range {
    /// Whether `value` is allowed (NaN never is, except under [`Range::Any`]).
    pub fn contains(&self, value: f64) -> bool {
        match *self {
            Self::Any => true,
            Self::Gt(bound) => value > bound,
            Self::Ge(bound) => value >= bound,
            Self::Within(low, high) => (low..=high).contains(&value),
        }
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Any => write!(f, "any value"),
            Self::Gt(bound) => write!(f, "> {bound}"),
            Self::Ge(bound) => write!(f, ">= {bound}"),
            Self::Within(low, high) => write!(f, "in [{low}, {high}]"),
        }
    }
}

/// Translates the range syntax of `section!` (`[> 0.0]`, `[>= 1.0]`, `[0.0 ..= 1.0]`, `[any]`).
macro_rules! range {
    (any) => {
        Range::Any
    };
    (> $bound:literal) => {
        Range::Gt($bound)
    };
    (>= $bound:literal) => {
        Range::Ge($bound)
    };
    ($low:literal ..= $high:literal) => {
        Range::Within($low, $high)
    };
}

/// Declares one leaf section: the struct (with generated default/range docs), its `Default`
/// and its [`FieldSpec`] table. See the module doc.
macro_rules! section {
    (
        $(#[doc = $sdoc:literal])*
        $name:ident {
            $(
                $(#[doc = $doc:literal])*
                $field:ident : $ty:ty = $default:expr, [$($range:tt)*];
            )*
        }
    ) => {
        $(#[doc = $sdoc])*
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct $name {
            $(
                $(#[doc = $doc])*
                #[doc = ""]
                #[doc = concat!(
                    "Default (PlaneLoc): `", stringify!($default),
                    "`. Allowed: `", stringify!($($range)*), "`."
                )]
                pub $field: $ty,
            )*
        }

        impl Default for $name {
            fn default() -> Self {
                Self { $($field: $default,)* }
            }
        }

        impl $name {
            /// The section's doc comment.
            pub const DOC: &'static str = concat!($($sdoc, "\n",)*);
            /// The section's fields in declaration order.
            pub const FIELDS: &'static [FieldSpec] = &[
                $(
                    FieldSpec {
                        name: stringify!($field),
                        toml_type: <$ty as TomlType>::TOML_TYPE,
                        doc: concat!($($doc, "\n",)*),
                        range: range!($($range)*),
                        check_type: |value| {
                            value.clone().try_into::<$ty>().map(|_| ()).map_err(|e| e.to_string())
                        },
                    },
                )*
            ];

            /// The section's spec when it sits at the dotted TOML `path`.
            pub const fn spec(path: &'static str) -> SectionSpec {
                SectionSpec { path, doc: Self::DOC, fields: Self::FIELDS }
            }
        }
    };
}

/// Declares a configuration enum written in TOML as a lower-case string.
macro_rules! config_enum {
    (
        $(#[doc = $doc:literal])*
        $name:ident { $( $(#[doc = $vdoc:literal])* $variant:ident = $text:literal, )* }
    ) => {
        $(#[doc = $doc])*
        #[doc = ""]
        #[doc = concat!("In TOML one of:", $(" `\"", $text, "\"`",)* ".")]
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
        pub enum $name {
            $(
                $(#[doc = $vdoc])*
                #[serde(rename = $text)]
                $variant,
            )*
        }

        impl TomlType for $name {
            const TOML_TYPE: &'static str = concat!("one of:", $(" \"", $text, "\"",)*);
        }
    };
}

section! {
    /// Planar segment extraction from RGB-D frames ([RAS19] §3.1, SPEC §1 and §10).
    ExtractConfig {
        /// Nearest valid depth in metres ([RAS19] §3.1, SPEC §1.1).
        depth_min: f64 = 0.2, [> 0.0];
        /// Farthest valid depth in metres ([RAS19] §3.1, SPEC §1.1); must exceed `depth_min`.
        depth_max: f64 = 4.0, [> 0.0];
        /// σ in pixels of the Gaussian blur applied to grey and depth images before
        /// segmentation (reference code, SPEC §10).
        blur_sigma: f64 = 0.8, [>= 0.0];
        /// Side in pixels of the square cells on which the graph segmentation, patches,
        /// merge and hull work (not in the papers, for speed; 1: every pixel, as the paper).
        /// A cell is the exact moments of its valid pixels; masks stay per pixel, colour
        /// histograms sample the middle pixel row of each cell row. 3 (the default) extracts
        /// a TUM frame 6–10× faster than every pixel (benchmark runs) and passes the
        /// purity/recall/normal gates in every simulated world, the TUM cabinet test and the
        /// RGB-D localization tests (simulated workshop 80 %, office 96 %, 0 incorrect). The
        /// PlaneLoc2 preset keeps 1: with cells its calibrated stereo localization gave one
        /// incorrect pose (see `extract::rgbd`). 4 loses surfaces of ~3000 px.
        cell_size: usize = 3, [>= 1.0];
        /// Felzenszwalb–Huttenlocher scale `k` (IJCV 2004; reference code, SPEC §10).
        fh_k: f64 = 20.0, [> 0.0];
        /// `c`, weight of the depth term in the edge weight
        /// `ω = 0.5·|I_i − I_j| + 0.5·c·|D_i − D_j|/D` ([RAS19] eq. 1; the division by depth
        /// is the reference code's).
        fh_depth_weight: f64 = 64.0, [>= 0.0];
        /// Smallest Felzenszwalb component in pixels; smaller ones are merged into a neighbour
        /// (reference code, SPEC §10).
        fh_min_component: usize = 200, [>= 1.0];
        /// Side in pixels of the majority filter smoothing the label image (reference code).
        label_filter_size: usize = 5, [>= 1.0];
        /// Largest depth change in metres between neighbours for the integral-image per-pixel
        /// normals that decide the normal sign (reference code, SPEC §10).
        normal_max_depth_change: f64 = 0.02, [> 0.0];
        /// Smoothing window size in pixels of the integral-image normals (reference code).
        normal_smoothing: f64 = 20.0, [> 0.0];
        /// τ_eppts in [RAS19] §3.1: a patch needs more points than this.
        patch_min_points: usize = 50, [>= 3.0];
        /// Inlier distance in metres of the RANSAC plane fitted to each patch before the
        /// flatness tests (reference code, SPEC §1.3).
        patch_ransac_threshold: f64 = 0.025, [> 0.0];
        /// τ_ecurv in [RAS19] §3.1: largest curvature `λ3/(λ1+λ2+λ3)` of a flat patch (the
        /// reference code's `curvThresh` 0.03 with patches allowed twice that).
        patch_max_curvature: f64 = 0.06, [0.0 ..= 1.0];
        /// τ_eig in [RAS19] §3.1: largest `λ3/λ2` and `λ3/λ1` of a flat patch (λ3 smallest).
        patch_max_eigen_ratio: f64 = 0.4, [0.0 ..= 1.0];
        /// `c` of the axial depth noise `σ_z = c·z²` (m⁻¹; Khoshelham & Elberink 2012, the
        /// model [RAS19] §3.1 uses for segment covariances). Not in the papers: the patch and
        /// segment flatness tests discount the noise variance it predicts along the normal;
        /// 0 gives the paper's fixed thresholds.
        depth_noise_coefficient: f64 = 1.425e-3, [>= 0.0];
        /// κ, not in the papers: the flatness tests (`patch_max_curvature`,
        /// `patch_max_eigen_ratio` and the segment curvature, [RAS19] §3.1) compare
        /// `max(0, λ3 − κ σ̄_n²)` instead of `λ3`, with `σ̄_n²` the mean depth-noise variance
        /// along the fitted normal (truncated to the RANSAC band); 0 gives the paper's tests.
        flatness_noise_allowance: f64 = 1.0, [>= 0.0];
        /// Two patches are adjacent when they share more than this many neighbouring pixel
        /// pairs (SPEC §1.4).
        adjacency_min_pixels: usize = 50, [>= 1.0];
        /// Flood-fill merge: smallest dot product of neighbouring patch normals
        /// (`normalThresh`, [RAS19] §3.1, SPEC §1.4).
        merge_normal_dot: f64 = 0.95, [-1.0 ..= 1.0];
        /// Flood-fill merge: largest step `|Δμ·n|` in metres between patches, both ways
        /// (`stepThresh`, [RAS19] §3.1, SPEC §1.4).
        merge_max_step: f64 = 0.05, [> 0.0];
        /// τ_espts in [RAS19] §3.1: a merged segment needs at least this many points.
        segment_min_points: usize = 1500, [>= 3.0];
        /// Voxel size in metres applied to the projected points before the alpha shape
        /// ([RAS19] §3.1, SPEC §1.6). Our extractor traces the outline of the segment's pixel
        /// mask instead and uses the alpha shape only for fragmented masks (largest connected
        /// part under 90 % of the pixels).
        hull_voxel: f64 = 0.01, [> 0.0];
        /// α in metres of the alpha shape forming the hull of fragmented masks ([RAS19] §3.1,
        /// SPEC §1.6).
        hull_alpha: f64 = 0.05, [> 0.0];
        /// Polygon simplification stops when removing a vertex changes the area by more than
        /// this, in m² (reference code's 0.05², SPEC §10).
        hull_simplify_stop: f64 = 0.0025, [>= 0.0];
        /// Hulls smaller than this area in m² are dropped (`areaThresh`, SPEC §1.6, §10).
        hull_min_area: f64 = 0.05, [>= 0.0];
        /// Hue bins of the HSV appearance histogram `h` ([RAS19] §3.4 eq. 7, SPEC §1.7).
        hist_hue_bins: usize = 32, [>= 1.0];
        /// Saturation bins of the HSV appearance histogram `h` ([RAS19] §3.4, SPEC §1.7).
        hist_sat_bins: usize = 32, [>= 1.0];
        /// Voxel size in metres of the points a segment keeps ([RAS19] §3.3).
        points_voxel: f64 = 0.01, [> 0.0];
    }
}

section! {
    /// Merged segment map of PlaneLoc ([RAS19] §3.2–3.4, Algorithm 1; SPEC §3). The depth range
    /// of the visibility test is `extract.depth_min..extract.depth_max`.
    MergedMapConfig {
        /// τ_mpix in [RAS19] §3.2: a map segment is visible when seen at more than this many
        /// pixels of the depth buffer.
        min_visible_pixels: usize = 1000, [>= 1.0];
        /// Hull polygons are clipped at this camera depth in metres before projection into the
        /// depth buffer ([RAS19] §3.2, SPEC §3).
        visibility_near_clip: f64 = 0.2, [> 0.0];
        /// A segment counts at a pixel when within this many metres behind the nearest
        /// intersection ([RAS19] §3.2, SPEC §3).
        visibility_depth_tolerance: f64 = 0.2, [>= 0.0];
        /// τ_mnorm in [RAS19] §3.4: largest angle in degrees between the normals of matched
        /// segments (the reference code's dot 0.707).
        max_normal_angle_deg: f64 = 45.0, [0.0 ..= 180.0];
        /// τ_mmet in [RAS19] §3.4: largest point-to-plane metric `f` (eq. 5), both directions,
        /// for map matching.
        max_plane_metric: f64 = 0.02, [> 0.0];
        /// τ_mhist in [RAS19] §3.4: largest L1 histogram difference `h` (eq. 7) for map
        /// matching.
        max_hist_distance: f64 = 4.5, [> 0.0];
        /// τ_marea in [RAS19] §3.4: smallest ratio of hull intersection area to hull area, for
        /// one of the two segments.
        min_overlap: f64 = 0.3, [0.0 ..= 1.0];
        /// l_init in [RAS19] §3.2: end-of-life counter of a new segment or pending association.
        eol_init: i32 = 4, [>= 1.0];
        /// l_inc in [RAS19] §3.2: counter increment when matched.
        eol_inc: i32 = 2, [>= 0.0];
        /// l_dec in [RAS19] §3.2: counter decrement when visible but unmatched (and per frame
        /// for pending associations).
        eol_dec: i32 = 1, [>= 0.0];
        /// l_exe in [RAS19] §3.2: a pending association is merged once its counter exceeds this.
        eol_execute: i32 = 6, [>= 1.0];
        /// Frames accumulated into one local map ([RAS19] §5: 50).
        local_map_frames: usize = 50, [>= 1.0];
        /// Local maps keep only segments whose counter is at least this (reference code).
        local_min_eol: i32 = 6, [>= 0.0];
        /// Frames between full map merge passes (reference code, SPEC §10); a last pass also
        /// runs when the map is frozen.
        full_merge_interval: usize = 50, [>= 1.0];
        /// Coplanar segments whose outlines, projected on one plane, come within this many
        /// metres of each other match even without the τ_marea overlap, and their merged outline
        /// bridges gaps this wide (not in [RAS19]: pieces of one wall split by a shelf board
        /// or seen from disjoint viewpoints).
        touch_max_gap: f64 = 0.1, [>= 0.0];
        /// The stricter point-to-plane metric `f` ([RAS19] eq. 5, both ways, m²) such touching
        /// segments need (not in the papers): about 3 cm RMS, so a face a few centimetres in
        /// front of a wall stays apart.
        touch_max_plane_metric: f64 = 0.001, [>= 0.0];
    }
}

section! {
    /// View-based segment map of PlaneLoc2 ([ACC22] §V-A, SPEC §4 and §10). Unused by the
    /// PlaneLoc preset, so its defaults are the PlaneLoc2 values.
    ViewMapConfig {
        /// Voxel size in metres of a view's points; the lowest-variance point per voxel is kept
        /// ([ACC22] §V-A).
        view_voxel: f64 = 0.05, [> 0.0];
        /// w_r in [ACC22] eq. 7: weight of the rotation angle (radians) against translation
        /// (metres) when choosing the view closest to the current pose (5° ≈ 0.5 m).
        rotation_weight: f64 = 5.0, [>= 0.0];
        /// Only views with at least this fraction of the segment's largest view area are chosen
        /// (reference code, SPEC §4).
        min_view_area_ratio: f64 = 0.5, [0.0 ..= 1.0];
        /// τ_g in [ACC22] eq. 8: largest RMS Mahalanobis distance `sqrt(e_{c,v}(I, 0))`, both
        /// ways, for a new view to join a segment.
        max_mahalanobis_rms: f64 = 2.0, [> 0.0];
        /// A segment is potentially visible when seen at more than this many pixels (reference
        /// code, SPEC §10).
        min_visible_pixels: usize = 500, [>= 1.0];
        /// The counter is decremented only when the segment is visible at more than this many
        /// pixels (reference code, SPEC §10).
        eol_min_visible_pixels: usize = 1000, [>= 1.0];
        /// Initial end-of-life counter of a segment ([ACC22] §V-A).
        eol_init: i32 = 4, [>= 1.0];
        /// Counter increment per added view ([ACC22] §V-A).
        eol_inc: i32 = 2, [>= 0.0];
        /// Counter decrement when visible but not observed ([ACC22] §V-A).
        eol_dec: i32 = 1, [>= 0.0];
        /// Segments whose counter reaches this are mature and no longer decremented (reference
        /// code: decrement only below 10; the [ACC22] §V-A text says "higher than 8").
        eol_mature: i32 = 10, [>= 1.0];
        /// Time horizon in seconds of the views kept in a local map ([ACC22] §V-A).
        local_horizon_s: f64 = 2.0, [> 0.0];
        /// A saved global map keeps segments whose counter is at least this (reference code).
        global_min_eol: i32 = 4, [>= 0.0];
        /// When the map is frozen, segments whose measured aggregates are coplanar within
        /// `touch_max_plane_metric` and whose outlines come within this many metres of each
        /// other are joined, the outline bridging the gap (as `merged_map.touch_max_gap`; not in
        /// [ACC22]: eq. 8 never joins pieces of a wall that no single view spans).
        touch_max_gap: f64 = 0.1, [>= 0.0];
        /// The point-to-plane metric `f` ([RAS19] eq. 5, both ways, m²) below which two
        /// touching segments count as coplanar (as `merged_map.touch_max_plane_metric`; not in
        /// the papers).
        touch_max_plane_metric: f64 = 0.001, [>= 0.0];
    }
}

section! {
    /// Depth from stereo with per-pixel uncertainty and the camera-agnostic space ([RAL22];
    /// [ACC22] §IV-A; SPEC §5).
    StereoConfig {
        /// `a` of the disparity-normalised space `ũ = u/d, ṽ = v/d, d̃ = a/d` ([RAL22] eq. 4).
        normalized_space_scale: f64 = 320.0, [> 0.0];
        /// Relative inlier threshold of the RANSAC re-estimating a plane's distance on its
        /// disparity points ([RAL22], SPEC §5).
        plane_distance_ransac_threshold: f64 = 0.05, [> 0.0];
        /// Standard deviation in metres along X and Y of the per-point covariance
        /// `diag(0.05², 0.05², σ_z²)` ([ACC22] eq. 5).
        point_sigma_xy: f64 = 0.05, [> 0.0];
        /// Smallest planar detection in pixels (the DNN exporter's 500, SPEC §5).
        min_detection_pixels: usize = 500, [>= 1.0];
        /// Disparities searched, in pixels (PSMNet's 192 in [RAL22]; our matcher, see module
        /// doc).
        max_disparity: usize = 192, [>= 1.0];
        /// Radius in pixels of the census transform window of our matcher (not in the papers).
        census_radius: usize = 3, [>= 1.0];
        /// Semi-global matching penalty for a one-pixel disparity change (not in the papers).
        sgm_p1: f64 = 8.0, [>= 0.0];
        /// Semi-global matching penalty for larger disparity jumps (not in the papers).
        sgm_p2: f64 = 32.0, [>= 0.0];
        /// Temperature T per SGM path of `p(d) ∝ exp(−S(d)/T)` turning aggregated costs into
        /// the disparity distribution whose spread around the winner is σ_d ([ACC22] eq. 3;
        /// our matcher takes its Laplace approximation `σ² = T/κ`, κ the cost curvature; the
        /// value is not in the papers: calibrated on the Middlebury "Motorcycle" pair and a
        /// synthetic pair).
        cost_softmax_temperature: f64 = 0.5, [> 0.0];
        /// Temperature per SGM path of the outlier mixture of σ_d: the best disparity outside
        /// ±3 of the winner gets weight `q/(1 + q)`, `q = exp(−ΔS/T_o)` (ours, not in the
        /// papers; calibrated with `cost_softmax_temperature`).
        outlier_temperature: f64 = 2.75, [> 0.0];
        /// Radius in pixels of the window of σ_d's discontinuity mixture: a valid pixel's σ_d²
        /// gains the mean of `(d_q − d̂)²` over the neighbours `q` of this window more than one
        /// disparity away (ours, not in the papers; 3 = the census window, chosen among 2–6 on
        /// the Middlebury "Motorcycle" pair and a synthetic pair, see `extract::stereo`; 0
        /// turns it off).
        discontinuity_radius: usize = 3, [>= 0.0];
        /// Floor in pixels added in quadrature to σ_d for sub-pixel quantisation of our
        /// matcher (not in the papers).
        min_disparity_sigma: f64 = 0.05, [>= 0.0];
        /// Uniqueness margin of our matcher: a winner whose best rival more than one
        /// disparity away costs less than `S_min/(1 − ratio)` is not valid (OpenCV's
        /// `uniquenessRatio`/100; not in the papers).
        uniqueness_ratio: f64 = 0.1, [0.0 ..= 0.99];
        /// Speckle removal of our matcher: valid regions (4-connected, neighbours within
        /// `speckle_range`) smaller than this many pixels are not valid (not in the papers).
        speckle_window: usize = 100, [>= 0.0];
        /// Largest disparity step in pixels inside one speckle region (not in the papers).
        speckle_range: f64 = 2.0, [>= 0.0];
    }
}

config_enum! {
    /// How candidate (local, global) segment pairs are found (SPEC §6a).
    CandidateKind {
        /// Colour histogram distance ([RAS19] §4.1).
        Appearance = "appearance",
        /// Nearest neighbours of learned descriptors ([ACC22] §V-B, [IROS21]).
        Descriptor = "descriptor",
    }
}

section! {
    /// Candidate segment pairs ([RAS19] §4.1, [ACC22] §V-B; SPEC §6a).
    CandidateConfig {
        /// Which candidate search runs (SPEC §6a). PlaneLoc2 preset: `descriptor`.
        kind: CandidateKind = CandidateKind::Appearance, [any];
        /// τ_hist in [RAS19] eq. 7: largest histogram distance `h` of a candidate pair.
        max_hist_distance: f64 = 2.5, [> 0.0];
        /// Only this many most similar pairs are kept ([RAS19] §4.1).
        max_pairs: usize = 275, [>= 1.0];
        /// Each local segment keeps only its this many most similar global segments before the
        /// `max_pairs` cap (ours, not in [RAS19]: a few textureless local segments otherwise
        /// take most of the 275 pairs and the triplets grow to ~10⁵); unset = no per-segment
        /// cap, as in the paper.
        max_pairs_per_local: Option<usize> = None, [>= 1.0];
        /// k nearest global views per local view in descriptor space (reference code).
        knn: usize = 5, [>= 1.0];
        /// Largest relative descriptor distance `‖d_q − d_m‖/‖d_q‖` ([ACC22] §VI-B, reference
        /// code).
        max_relative_descriptor_distance: f64 = 0.52, [> 0.0];
    }
}

config_enum! {
    /// Distance between two global segments of a triplet (SPEC §6c).
    SegmentDistanceKind {
        /// Smallest distance between the hulls ([RAS19] §4.1).
        Hull = "hull",
        /// Distance between the centroids (PlaneLoc2 reference code).
        Centroid = "centroid",
    }
}

section! {
    /// Triplets of candidate pairs ([RAS19] §4.1; SPEC §6c).
    TripletConfig {
        /// τ_lang in [RAS19] §4.1: largest difference in degrees between corresponding pairwise
        /// plane angles on the local and global sides. PlaneLoc2 preset: 0.227 rad ≈ 13.0°
        /// (launch value).
        max_angle_difference_deg: f64 = 15.0, [0.0 ..= 180.0];
        /// τ_dist in [RAS19] §4.1: largest distance in metres between global segments of a
        /// triplet. PlaneLoc2 preset: 15 m (launch value).
        max_segment_distance: f64 = 5.0, [> 0.0];
        /// How that distance is measured (SPEC §6c). PlaneLoc2 preset: `centroid`.
        distance_kind: SegmentDistanceKind = SegmentDistanceKind::Hull, [any];
    }
}

config_enum! {
    /// Pose solver for a set of matched segments (SPEC §6b).
    SolverKind {
        /// Infinite planes: quaternion eigen-problem and least-squares translation ([ECMR17]
        /// eq. 2–8, [RAS19] eq. 8–15).
        InfinitePlanes = "infinite_planes",
        /// Virtual points against segment Gaussians with Gauss–Newton refinement ([ACC22]
        /// eq. 9–15).
        VirtualPoints = "virtual_points",
    }
}

section! {
    /// Pose from matched segments ([ECMR17] §IV, [RAS19] §4.2, [ACC22] §V-B; SPEC §6b).
    SolverConfig {
        /// Which solver runs (SPEC §6b). PlaneLoc2 preset: `virtual_points`.
        kind: SolverKind = SolverKind::InfinitePlanes, [any];
        /// Infinite planes: the rotation is ambiguous when `|λ_max + λ_i| <` this for another
        /// eigenvalue λ_i of D ([RAS19] §4.2, reference code).
        rotation_ambiguity_eps: f64 = 0.03, [>= 0.0];
        /// Infinite planes: singular values of the translation system below this count as zero;
        /// rank 3 is required ([RAS19] §4.2, reference code).
        translation_min_singular_value: f64 = 0.05, [>= 0.0];
        /// K in [ACC22] eq. 11: virtual points lie at `μ ± K·sqrt(λ_k)·v_k` (reference code:
        /// one standard deviation; the paper uses K = 2).
        virtual_point_scale: f64 = 1.0, [> 0.0];
        /// Gauss–Newton iterations after the linear solution ([ACC22] §V-B).
        gauss_newton_iterations: usize = 5, [>= 0.0];
        /// Gauss–Newton stops early when the increment norm `|δ|` falls below this (reference
        /// code).
        gauss_newton_stop: f64 = 1e-3, [>= 0.0];
        /// τ_svd,r in [ACC22] §V-B: smallest third singular value of `J_rᵀJ_r` of a constrained
        /// fit (reference code).
        min_rotation_singular_value: f64 = 284.0, [>= 0.0];
        /// τ_svd,t in [ACC22] §V-B: smallest third singular value of `J_tᵀJ_t` of a constrained
        /// fit (reference code).
        min_translation_singular_value: f64 = 100.0, [>= 0.0];
        /// τ_e in [ACC22] §V-B: largest RMS residual of an accepted fit (reference code).
        max_rms_residual: f64 = 2.0, [> 0.0];
    }
}

section! {
    /// Evaluation of a triplet's transform by PlaneLoc ([RAS19] §4.3 eq. 16–18; SPEC §6c).
    EvaluationConfig {
        /// τ_imet in [RAS19] eq. 16: largest metric `f`, both directions, after the transform
        /// (`planeEqDiffThresh`).
        max_plane_metric: f64 = 0.02, [> 0.0];
        /// τ_area in [RAS19] eq. 18: smallest `area(∩)/min(area)` of every pair's hulls.
        min_overlap: f64 = 0.3, [0.0 ..= 1.0];
    }
}

config_enum! {
    /// Weight of a pose hypothesis (SPEC §6d).
    WeightKind {
        /// Hull area times occurrence factor times `exp(−h)` ([RAS19] eq. 19–21).
        OccurrenceArea = "occurrence_area",
        /// Sum of the local views' image areas in pixels ([ACC22] eq. 2).
        ImageArea = "image_area",
    }
}

config_enum! {
    /// How the second-best maximum of the density is kept apart from the best (SPEC §6d).
    SeparationKind {
        /// Hypotheses within `suppress_log_sq` of a better one are suppressed (PlaneLoc code).
        LogSquared = "log_squared",
        /// At least `second_min_translation` or `second_min_angle_deg` away (PlaneLoc2 code).
        TranslationOrAngle = "translation_or_angle",
    }
}

section! {
    /// Pose density over hypotheses and its maxima ([ECMR17] §V, [RAS19] §4.4–4.5 eq. 19–23,
    /// [ACC22] eq. 2; SPEC §6d).
    DensityConfig {
        /// How hypotheses are weighted (SPEC §6d). PlaneLoc2 preset: `image_area`.
        weights: WeightKind = WeightKind::OccurrenceArea, [any];
        /// Diagonal of the kernel information matrix `I_a` ([RAS19] eq. 23), translation first.
        /// PlaneLoc2 preset: `[1/0.367 ×3, 1/0.102 ×3]` (reference code).
        kernel_information: [f64; 6] = [10.0; 6], [> 0.0];
        /// Whether kernels are normalised Gaussians (PlaneLoc2 preset: true, reference code).
        normalized: bool = false, [any];
        /// Only this many hypotheses of largest weight become kernels; unset = all.
        /// PlaneLoc2 preset: 1000 (reference code).
        max_kernels: Option<usize> = None, [>= 1.0];
        /// How the second-best maximum is separated (SPEC §6d). PlaneLoc2 preset:
        /// `translation_or_angle`.
        separation: SeparationKind = SeparationKind::LogSquared, [any];
        /// Second best at least this far in metres from the best (PlaneLoc2 reference code).
        second_min_translation: f64 = 1.0, [>= 0.0];
        /// ... or at least this far in degrees (PlaneLoc2 reference code).
        second_min_angle_deg: f64 = 10.0, [>= 0.0];
        /// Hypotheses with `‖log(T_b⁻¹T_a)‖²` below this of a better one are suppressed
        /// (PlaneLoc reference code).
        suppress_log_sq: f64 = 0.11, [>= 0.0];
    }
}

config_enum! {
    /// Which consistency checks guard the best pose besides the score tests (SPEC §6e).
    CheckKind {
        /// Distinct matched planes and point-cloud fitness ([RAS19] §4.5).
        Fitness = "fitness",
        /// Matched-area ratio over visible views and distinct matched pairs ([ACC22] §V-B).
        MatchedArea = "matched_area",
    }
}

section! {
    /// Fail-safe checks: a pose is reported only if all pass ([ECMR17] §V, [RAS19] §4.5
    /// eq. 24–25, [ACC22] §V-B; SPEC §6e).
    CheckConfig {
        /// Which consistency checks run (SPEC §6e). PlaneLoc2 preset: `matched_area`.
        kind: CheckKind = CheckKind::Fitness, [any];
        /// τ_prob in [RAS19] eq. 24: smallest density `p̃(x*)` of the best pose. PlaneLoc2
        /// preset: 1.27e7 (tuned launch value; reference default 1.0).
        min_score: f64 = 1.0, [>= 0.0];
        /// τ_pd in [ECMR17] §V: smallest `p̃(x1) − p̃(x2)` between the best and second best.
        min_score_difference: f64 = 0.2, [>= 0.0];
        /// Largest ratio `p̃(x2)/p̃(x1)` of the distinct second best to the best (ours, not in
        /// the papers): τ_pd is an absolute difference, which repeated rooms and symmetric
        /// layouts pass easily once scores are large (office: 16.7 vs 12.6; 180° symmetry:
        /// ratios 0.64–0.87), so two comparable distinct places also make the answer unknown.
        /// 0.5 follows [ACC22] §VI-B's rule: the smallest ratio of a wrong answer seen in the
        /// simulated worlds (0.64) over the safety factor 1.2, rounded down. A second best
        /// whose own matches fail the distinct and fitness / matched-area checks is no rival
        /// and does not count (see `localize::localizer`).
        max_second_ratio: f64 = 0.5, [0.0 ..= 1.0];
        /// τ_div in [RAS19] §4.5 (distinct matched planes) and τ_d in [ACC22] §V-B (distinct
        /// matched pairs): the count must reach this (the reference codes' `≥`; the papers
        /// write `>`). PlaneLoc2 preset: 4 (tuned launch value; reference default 6).
        min_distinct: usize = 6, [>= 0.0];
        /// Coplanar segments (metric `f` below this) count as one distinct plane
        /// ([RAS19] §4.5, reference code's union-find).
        coplanar_max_plane_metric: f64 = 0.02, [> 0.0];
        /// τ_res in [RAS19] eq. 25: largest mean squared nearest-neighbour distance in m² of
        /// the transformed local segment points to the global ones (mean as in the code).
        max_fitness: f64 = 0.07, [> 0.0];
        /// Each squared nearest-neighbour distance of the fitness score is capped at the square
        /// of this, in m (ours, not in the papers): local maps see surfaces the global map
        /// never observed (simulated workshop: the floor near the mapping loop's centre and
        /// faces seen only from the query path lie 0.4–1.6 m from any map point, so correct
        /// poses scored 0.08–0.25 against τ_res = 0.07), and such unobserved parts say nothing
        /// about misalignment. With 0.5 m a pose still fails when more than
        /// `max_fitness / 0.25` = 28 % of the local points are 0.5 m or more off the map.
        fitness_max_distance: f64 = 0.5, [> 0.0];
        /// The fitness score is evaluated on every this-many-th point of each local segment
        /// (ours, not in the papers; 1 uses every point). With 8 the simulated workshop's
        /// scores move by at most 0.23 % of τ_res (see `localize::checks`).
        fitness_sample_stride: usize = 8, [>= 1.0];
        /// τ_r in [ACC22] §V-B: smallest matched-area ratio `min(α_m^l/α_t^l, α_m^g/α_t^g)`.
        /// PlaneLoc2 preset: 0.44 (tuned launch value; reference default 0.75).
        min_matched_ratio: f64 = 0.75, [0.0 ..= 1.0];
        /// Global views count as visible from a local view's pose above this many pixels
        /// (PlaneLoc2 reference code).
        min_visible_pixels: usize = 1600, [>= 1.0];
        /// Whether the final pose is re-estimated from all matches under `x*` ([ACC22] §V-B).
        /// PlaneLoc2 preset: true.
        refine_final_pose: bool = false, [any];
        /// Re-estimation needs at least this many matches (PlaneLoc2 reference code).
        refine_min_matches: usize = 3, [>= 3.0];
    }
}

/// Localization parameters, one sub-section per stage ([ECMR17] §IV–V, [RAS19] §4,
/// [ACC22] §V-B; SPEC §6).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LocalizeConfig {
    /// Candidate pairs (SPEC §6a).
    pub candidates: CandidateConfig,
    /// Triplets (SPEC §6c).
    pub triplets: TripletConfig,
    /// Pose solver (SPEC §6b).
    pub solver: SolverConfig,
    /// PlaneLoc's evaluation of a triplet's transform (SPEC §6c).
    pub evaluation: EvaluationConfig,
    /// Weights and density (SPEC §6d).
    pub density: DensityConfig,
    /// Fail-safe checks (SPEC §6e).
    pub checks: CheckConfig,
}

/// Every parameter of the pipeline; see the module doc for TOML files and presets.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// RGB-D segmentation (SPEC §1).
    pub extract: ExtractConfig,
    /// PlaneLoc merged map (SPEC §3).
    pub merged_map: MergedMapConfig,
    /// PlaneLoc2 view map (SPEC §4).
    pub view_map: ViewMapConfig,
    /// Stereo depth and uncertainty (SPEC §5).
    pub stereo: StereoConfig,
    /// Localization (SPEC §6).
    pub localize: LocalizeConfig,
}

config_enum! {
    /// A named preset, selected in TOML by the top-level `preset` key.
    Preset {
        /// [`Config::planeloc`].
        PlaneLoc = "planeloc",
        /// [`Config::planeloc2`].
        PlaneLoc2 = "planeloc2",
    }
}

impl Preset {
    /// The preset's configuration.
    pub fn config(self) -> Config {
        match self {
            Self::PlaneLoc => Config::planeloc(),
            Self::PlaneLoc2 => Config::planeloc2(),
        }
    }
}

/// A leaf section of [`Config`]: its dotted TOML path, doc and fields.
#[derive(Debug, Clone, Copy)]
pub struct SectionSpec {
    /// Dotted TOML path of the section, e.g. `localize.solver`.
    pub path: &'static str,
    /// The section's doc comment.
    pub doc: &'static str,
    /// The section's fields.
    pub fields: &'static [FieldSpec],
}

/// Every leaf section in the order of [`Config`]; the layout test checks it against serde.
pub const SECTIONS: &[SectionSpec] = &[
    ExtractConfig::spec("extract"),
    MergedMapConfig::spec("merged_map"),
    ViewMapConfig::spec("view_map"),
    StereoConfig::spec("stereo"),
    CandidateConfig::spec("localize.candidates"),
    TripletConfig::spec("localize.triplets"),
    SolverConfig::spec("localize.solver"),
    EvaluationConfig::spec("localize.evaluation"),
    DensityConfig::spec("localize.density"),
    CheckConfig::spec("localize.checks"),
];

/// Why a configuration could not be read, parsed or accepted.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read configuration file {}: {error}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        error: std::io::Error,
    },
    /// An error in the named file.
    #[error("{}: {error}", path.display())]
    InFile {
        /// The file.
        path: PathBuf,
        /// What is wrong in it.
        error: Box<ConfigError>,
    },
    /// The text is not valid TOML (the message names line and column).
    #[error("invalid TOML: {message}")]
    Syntax {
        /// The parser's message.
        message: String,
    },
    /// A key that no section or field has.
    #[error("unknown key `{key}`; expected one of: {expected}")]
    UnknownKey {
        /// Full dotted key.
        key: String,
        /// The keys allowed at that place.
        expected: String,
    },
    /// A value of the wrong type or an unknown enum variant (or a table where a value belongs,
    /// or the reverse).
    #[error("`{key}` is invalid: {message}")]
    InvalidValue {
        /// Full dotted key.
        key: String,
        /// What was expected.
        message: String,
    },
    /// The `preset` key names no preset.
    #[error("`preset` must be \"planeloc\" or \"planeloc2\", got {value}")]
    UnknownPreset {
        /// The value found.
        value: String,
    },
    /// A value outside its allowed range.
    #[error("{key} must be {range}, got {value}")]
    OutOfRange {
        /// Full dotted key (with `[index]` for an array element).
        key: String,
        /// The allowed range.
        range: Range,
        /// The value found.
        value: String,
    },
    /// Two values that contradict each other.
    #[error("{key} must be {requirement}, got {value}")]
    Inconsistent {
        /// Full dotted key of the offending value.
        key: String,
        /// The requirement, naming the other key.
        requirement: String,
        /// The value found.
        value: String,
    },
    /// The configuration could not be turned into TOML.
    #[error("cannot write configuration as TOML: {message}")]
    Serialize {
        /// The serializer's message.
        message: String,
    },
}

impl Config {
    /// PlaneLoc ([RAS19]) with the reference code's values where the paper is silent
    /// (SPEC §10); the same as `Config::default()`.
    pub fn planeloc() -> Self {
        Self::default()
    }

    /// PlaneLoc2 ([ACC22]): view map, descriptor candidates, virtual-point solver, image-area
    /// weights and matched-area checks, with the reference code's launch-file values (SPEC
    /// §10) where the paper gives none or differs: triplet angle 0.227 rad and centroid
    /// distance 15 m, normalised kernels `diag(1/0.367 ×3, 1/0.102 ×3)` over the top 1000
    /// hypotheses, and the tuned fail-safe thresholds 1.27e7 / 4 / 0.44. Extraction keeps
    /// every pixel (`cell_size` 1, the paper's pipeline): with the default cells of 3 the
    /// calibrated stereo localization test gave one incorrect pose (see `extract::rgbd`).
    pub fn planeloc2() -> Self {
        let mut config = Self::default();
        config.extract.cell_size = 1;
        let localize = &mut config.localize;
        localize.candidates.kind = CandidateKind::Descriptor;
        localize.triplets.max_angle_difference_deg = 0.227_f64.to_degrees();
        localize.triplets.max_segment_distance = 15.0;
        localize.triplets.distance_kind = SegmentDistanceKind::Centroid;
        localize.solver.kind = SolverKind::VirtualPoints;
        localize.density.weights = WeightKind::ImageArea;
        localize.density.kernel_information = [
            1.0 / 0.367,
            1.0 / 0.367,
            1.0 / 0.367,
            1.0 / 0.102,
            1.0 / 0.102,
            1.0 / 0.102,
        ];
        localize.density.normalized = true;
        localize.density.max_kernels = Some(1000);
        localize.density.separation = SeparationKind::TranslationOrAngle;
        localize.checks.kind = CheckKind::MatchedArea;
        localize.checks.min_score = 1.27e7;
        localize.checks.min_distinct = 4;
        localize.checks.min_matched_ratio = 0.44;
        localize.checks.refine_final_pose = true;
        config
    }

    /// Reads a TOML file; errors name the file (see [`Config::from_toml_str`]).
    pub fn from_toml_file(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Read {
            path: path.to_path_buf(),
            error,
        })?;
        Self::from_toml_str(&text).map_err(|error| ConfigError::InFile {
            path: path.to_path_buf(),
            error: Box::new(error),
        })
    }

    /// Parses TOML text: the keys present override the preset named by the optional top-level
    /// `preset` key (default `"planeloc"`); the result is validated.
    ///
    /// ```
    /// use planeloc::config::{Config, SolverKind};
    ///
    /// let text = "preset = \"planeloc2\"\n[localize.checks]\nmin_score = 2.5e6\n";
    /// let config = Config::from_toml_str(text)?;
    /// assert_eq!(config.localize.solver.kind, SolverKind::VirtualPoints);
    /// assert_eq!(config.localize.checks.min_score, 2.5e6);
    ///
    /// let error = Config::from_toml_str("[localize.solver]\nmax_rms_residual = -1")
    ///     .unwrap_err();
    /// assert_eq!(
    ///     error.to_string(),
    ///     "localize.solver.max_rms_residual must be > 0, got -1.0"
    /// );
    /// # Ok::<(), planeloc::config::ConfigError>(())
    /// ```
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let mut overrides: toml::Table =
            text.parse()
                .map_err(|e: toml::de::Error| ConfigError::Syntax {
                    message: e.to_string(),
                })?;
        let preset = match overrides.remove("preset") {
            None => Preset::PlaneLoc,
            Some(value) => value
                .clone()
                .try_into()
                .map_err(|_| ConfigError::UnknownPreset {
                    value: value.to_string(),
                })?,
        };
        check_keys(&overrides, "")?;
        let mut merged = preset.config().to_table()?;
        merge_tables(&mut merged, overrides);
        let config: Self =
            toml::Value::Table(merged)
                .try_into()
                .map_err(|e: toml::de::Error| ConfigError::InvalidValue {
                    key: "(configuration)".to_owned(),
                    message: e.to_string(),
                })?;
        config.validate()?;
        Ok(config)
    }

    /// Writes every key as TOML; [`Config::from_toml_str`] reads it back to `self`.
    pub fn to_toml_string(&self) -> Result<String, ConfigError> {
        toml::to_string(self).map_err(|e| ConfigError::Serialize {
            message: e.to_string(),
        })
    }

    /// The keys in which `self` differs from `preset`, under a top-level `preset = "…"` line:
    /// a minimal overlay (e.g. calibrated thresholds) that [`Config::from_toml_str`] reads
    /// back to `self`. An optional key the preset sets and `self` leaves unset cannot be
    /// written (TOML has no "none") and is an error naming the key.
    pub fn to_overlay_toml(&self, preset: Preset) -> Result<String, ConfigError> {
        let serialize = |e: toml::ser::Error| ConfigError::Serialize {
            message: e.to_string(),
        };
        let mut overlay = table_difference(&self.to_table()?, &preset.config().to_table()?, "")?;
        overlay.insert(
            "preset".to_owned(),
            toml::Value::try_from(preset).map_err(serialize)?,
        );
        toml::to_string(&overlay).map_err(serialize)
    }

    /// Checks every value against its declared range, and that `extract.depth_min` is below
    /// `extract.depth_max`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let table = self.to_table()?;
        for section in SECTIONS {
            let Some(values) = table_at(&table, section.path) else {
                continue;
            };
            for field in section.fields {
                if let Some(value) = values.get(field.name) {
                    check_range(
                        &format!("{}.{}", section.path, field.name),
                        field.range,
                        value,
                    )?;
                }
            }
        }
        if self.extract.depth_min >= self.extract.depth_max {
            return Err(ConfigError::Inconsistent {
                key: "extract.depth_min".to_owned(),
                requirement: format!("< extract.depth_max ({})", self.extract.depth_max),
                value: self.extract.depth_min.to_string(),
            });
        }
        Ok(())
    }

    fn to_table(&self) -> Result<toml::Table, ConfigError> {
        toml::Table::try_from(self).map_err(|e| ConfigError::Serialize {
            message: e.to_string(),
        })
    }
}

/// A Markdown reference of every key: type, both presets' values, allowed range and meaning,
/// generated from the section declarations of this module and from the presets themselves.
pub fn reference_markdown() -> Result<String, ConfigError> {
    let planeloc = Config::planeloc().to_table()?;
    let planeloc2 = Config::planeloc2().to_table()?;
    let mut out = String::from(
        "# Configuration reference\n\n\
         Generated by `planeloc::config::reference_markdown()` from the declarations in \
         `crates/planeloc/src/config.rs`. A TOML file sets any subset of these keys in tables \
         named after the sections; an optional top-level `preset = \"planeloc\"` or \
         `\"planeloc2\"` (default `\"planeloc\"`) names the preset it overrides.\n",
    );
    for section in SECTIONS {
        out.push_str(&format!(
            "\n## `[{}]`\n\n{}\n\n",
            section.path,
            one_line(section.doc)
        ));
        out.push_str("| key | TOML type | PlaneLoc | PlaneLoc2 | allowed | meaning |\n");
        out.push_str("|---|---|---|---|---|---|\n");
        for field in section.fields {
            let value_in = |table: &toml::Table| {
                table_at(table, section.path)
                    .and_then(|values| values.get(field.name))
                    .map_or_else(|| "unset".to_owned(), toml::Value::to_string)
            };
            out.push_str(&format!(
                "| `{}` | {} | `{}` | `{}` | {} | {} |\n",
                field.name,
                field.toml_type,
                value_in(&planeloc),
                value_in(&planeloc2),
                field.range,
                one_line(field.doc).replace('|', "\\|"),
            ));
        }
    }
    Ok(out)
}

/// Joins doc-comment lines into one line.
fn one_line(doc: &str) -> String {
    doc.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The table at a dotted path, if present.
fn table_at<'a>(table: &'a toml::Table, path: &str) -> Option<&'a toml::Table> {
    path.split('.').try_fold(table, |table, key| {
        table.get(key).and_then(toml::Value::as_table)
    })
}

fn join_key(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_owned()
    } else {
        format!("{prefix}.{key}")
    }
}

/// The keys allowed directly under `prefix` that lead to sections.
fn child_tables(prefix: &str) -> Vec<&'static str> {
    let mut children: Vec<&'static str> = SECTIONS
        .iter()
        .filter_map(|section| {
            let rest = if prefix.is_empty() {
                Some(section.path)
            } else {
                section.path.strip_prefix(prefix)?.strip_prefix('.')
            };
            rest.and_then(|rest| rest.split('.').next())
        })
        .collect();
    children.dedup();
    children
}

fn expect_table<'a>(value: &'a toml::Value, key: &str) -> Result<&'a toml::Table, ConfigError> {
    value.as_table().ok_or_else(|| ConfigError::InvalidValue {
        key: key.to_owned(),
        message: format!("expected a table `[{key}]`, got {}", value.type_str()),
    })
}

/// Rejects keys that name no section or field, and field values of the wrong type.
fn check_keys(table: &toml::Table, prefix: &str) -> Result<(), ConfigError> {
    for (key, value) in table {
        let path = join_key(prefix, key);
        if let Some(section) = SECTIONS.iter().find(|section| section.path == path) {
            check_fields(section, expect_table(value, &path)?)?;
        } else if child_tables(prefix).contains(&key.as_str()) {
            check_keys(expect_table(value, &path)?, &path)?;
        } else {
            let mut expected = child_tables(prefix);
            if prefix.is_empty() {
                expected.insert(0, "preset");
            }
            return Err(ConfigError::UnknownKey {
                key: path,
                expected: expected.join(", "),
            });
        }
    }
    Ok(())
}

fn check_fields(section: &SectionSpec, table: &toml::Table) -> Result<(), ConfigError> {
    for (key, value) in table {
        let path = join_key(section.path, key);
        let field = section
            .fields
            .iter()
            .find(|field| field.name == key)
            .ok_or_else(|| ConfigError::UnknownKey {
                key: path.clone(),
                expected: section
                    .fields
                    .iter()
                    .map(|field| field.name)
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
        (field.check_type)(value).map_err(|message| ConfigError::InvalidValue {
            key: path,
            message: format!("expected {} ({})", field.toml_type, one_line(&message)),
        })?;
    }
    Ok(())
}

/// Overwrites `base` with `overrides`, recursing into tables present in both.
fn merge_tables(base: &mut toml::Table, overrides: toml::Table) {
    for (key, value) in overrides {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(base_table)), toml::Value::Table(table)) => {
                merge_tables(base_table, table);
            }
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

/// The entries of `own` that differ from `base` (tables compared key by key, empty ones
/// left out); a key of `base` missing from `own` is an error.
fn table_difference(
    own: &toml::Table,
    base: &toml::Table,
    prefix: &str,
) -> Result<toml::Table, ConfigError> {
    if let Some(key) = base.keys().find(|key| !own.contains_key(*key)) {
        return Err(ConfigError::Serialize {
            message: format!(
                "{} is unset but the preset sets it; an overlay cannot unset a key",
                join_key(prefix, key)
            ),
        });
    }
    let mut difference = toml::Table::new();
    for (key, value) in own {
        match (value, base.get(key)) {
            (toml::Value::Table(table), Some(toml::Value::Table(base_table))) => {
                let nested = table_difference(table, base_table, &join_key(prefix, key))?;
                if !nested.is_empty() {
                    difference.insert(key.clone(), toml::Value::Table(nested));
                }
            }
            (value, base_value) if base_value != Some(value) => {
                difference.insert(key.clone(), value.clone());
            }
            _ => {}
        }
    }
    Ok(difference)
}

fn check_range(key: &str, range: Range, value: &toml::Value) -> Result<(), ConfigError> {
    let number = match value {
        toml::Value::Float(number) => *number,
        // Integers are compared as floats; exact for every count this configuration holds.
        toml::Value::Integer(number) => *number as f64,
        toml::Value::Array(items) => {
            return items
                .iter()
                .enumerate()
                .try_for_each(|(i, item)| check_range(&format!("{key}[{i}]"), range, item));
        }
        _ => return Ok(()),
    };
    if range.contains(number) {
        Ok(())
    } else {
        Err(ConfigError::OutOfRange {
            key: key.to_owned(),
            range,
            value: value.to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overlay_holds_only_the_changed_keys_and_reads_back() {
        let mut config = Config::planeloc2();
        config.localize.checks.min_score = 2.5e6;
        config.localize.solver.max_rms_residual = 1.5;
        let text = config.to_overlay_toml(Preset::PlaneLoc2).expect("overlay");
        assert_eq!(Config::from_toml_str(&text).expect("reads back"), config);
        assert!(text.starts_with("preset = \"planeloc2\""), "{text}");
        assert_eq!(text.matches(" = ").count(), 3, "{text}");
        let unchanged = Config::planeloc2()
            .to_overlay_toml(Preset::PlaneLoc2)
            .expect("overlay");
        assert_eq!(unchanged.trim(), "preset = \"planeloc2\"");
        // PlaneLoc2 sets max_kernels, PlaneLoc leaves it unset: no overlay can say that.
        assert!(
            Config::planeloc()
                .to_overlay_toml(Preset::PlaneLoc2)
                .is_err()
        );
    }

    fn error_of(text: &str) -> ConfigError {
        match Config::from_toml_str(text) {
            Ok(config) => panic!("accepted {text:?} as {config:?}"),
            Err(error) => error,
        }
    }

    /// Every dotted leaf key of a serialized configuration.
    fn leaf_keys(table: &toml::Table, prefix: &str, keys: &mut Vec<String>) {
        for (key, value) in table {
            let path = join_key(prefix, key);
            match value {
                toml::Value::Table(inner) => leaf_keys(inner, &path, keys),
                _ => keys.push(path),
            }
        }
    }

    #[test]
    fn presets_validate_and_default_is_planeloc() {
        Config::planeloc().validate().unwrap();
        Config::planeloc2().validate().unwrap();
        assert_eq!(Config::default(), Config::planeloc());
        assert_ne!(Config::planeloc(), Config::planeloc2());
    }

    #[test]
    fn presets_round_trip_through_toml() {
        let mut without_kernel_cap = Config::planeloc2();
        without_kernel_cap.localize.density.max_kernels = None;
        for config in [Config::planeloc(), Config::planeloc2(), without_kernel_cap] {
            let text = config.to_toml_string().unwrap();
            assert_eq!(Config::from_toml_str(&text).unwrap(), config, "{text}");
        }
    }

    #[test]
    fn empty_text_and_preset_key_select_presets() {
        assert_eq!(Config::from_toml_str("").unwrap(), Config::planeloc());
        let planeloc2 = Config::from_toml_str("preset = \"planeloc2\"").unwrap();
        assert_eq!(planeloc2, Config::planeloc2());
        let planeloc = Config::from_toml_str("preset = \"planeloc\"").unwrap();
        assert_eq!(planeloc, Config::planeloc());
    }

    #[test]
    fn partial_file_overrides_only_its_keys() {
        let text = "preset = \"planeloc2\"\n\
                    [localize.checks]\nmin_score = 5\n\
                    [extract]\nfh_k = 30.5\n";
        let config = Config::from_toml_str(text).unwrap();
        let mut expected = Config::planeloc2();
        expected.localize.checks.min_score = 5.0;
        expected.extract.fh_k = 30.5;
        assert_eq!(config, expected);

        let dotted = Config::from_toml_str("localize.solver.kind = \"virtual_points\"").unwrap();
        let mut expected = Config::planeloc();
        expected.localize.solver.kind = SolverKind::VirtualPoints;
        assert_eq!(dotted, expected);
    }

    #[test]
    fn unknown_keys_are_named_in_full() {
        for (text, key) in [
            (
                "[localize.solver]\nmax_rms_residul = 1.0",
                "localize.solver.max_rms_residul",
            ),
            (
                "[localize.solvers]\nkind = \"virtual_points\"",
                "localize.solvers",
            ),
            ("[localise]", "localise"),
            ("depth_min = 0.3", "depth_min"),
        ] {
            let error = error_of(text);
            assert!(
                matches!(&error, ConfigError::UnknownKey { key: k, .. } if k == key),
                "{text:?}: {error}"
            );
            assert!(error.to_string().contains(key), "{error}");
        }
        let message = error_of("[extract]\nfh_kk = 1").to_string();
        assert!(
            message.contains("fh_min_component"),
            "lists the allowed keys: {message}"
        );
    }

    #[test]
    fn out_of_range_values_name_key_and_range() {
        let error = error_of("[localize.solver]\nmax_rms_residual = -1");
        assert_eq!(
            error.to_string(),
            "localize.solver.max_rms_residual must be > 0, got -1.0"
        );
        let error = error_of("[localize.checks]\nmin_matched_ratio = 1.5");
        assert_eq!(
            error.to_string(),
            "localize.checks.min_matched_ratio must be in [0, 1], got 1.5"
        );
        let error = error_of("[localize.density]\nkernel_information = [1, -1, 1, 1, 1, 1]");
        assert!(
            error
                .to_string()
                .starts_with("localize.density.kernel_information[1] must be > 0"),
            "{error}"
        );
        let error = error_of("[localize.density]\nmax_kernels = 0");
        assert!(
            error
                .to_string()
                .starts_with("localize.density.max_kernels must be >= 1")
        );
    }

    #[test]
    fn wrong_types_and_inconsistent_values_are_named() {
        for (text, key) in [
            ("[extract]\nfh_k = \"twenty\"", "extract.fh_k"),
            (
                "[extract]\nfh_min_component = -5",
                "extract.fh_min_component",
            ),
            (
                "[localize.candidates]\nkind = \"colour\"",
                "localize.candidates.kind",
            ),
            (
                "[localize.density]\nkernel_information = [1.0, 2.0]",
                "localize.density.kernel_information",
            ),
            ("extract = 3", "extract"),
            ("localize = { solver = 1 }", "localize.solver"),
        ] {
            let error = error_of(text);
            assert!(
                matches!(&error, ConfigError::InvalidValue { key: k, .. } if k == key),
                "{text:?}: {error}"
            );
        }
        let error = error_of("[extract]\ndepth_min = 5.0");
        assert_eq!(
            error.to_string(),
            "extract.depth_min must be < extract.depth_max (4), got 5"
        );
        assert!(matches!(
            error_of("preset = \"planeloc3\""),
            ConfigError::UnknownPreset { .. }
        ));
        assert!(matches!(error_of("[extract\n"), ConfigError::Syntax { .. }));
    }

    #[test]
    fn validate_rejects_nan() {
        let mut config = Config::planeloc();
        config.localize.evaluation.max_plane_metric = f64::NAN;
        let error = config.validate().unwrap_err().to_string();
        assert!(
            error.starts_with("localize.evaluation.max_plane_metric must be > 0"),
            "{error}"
        );
    }

    #[test]
    fn file_errors_name_the_file() {
        let dir = std::env::temp_dir().join(format!("planeloc-config-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bad.toml");
        std::fs::write(&path, "[localize.triplets]\nmax_segment_distance = 0\n").unwrap();
        let error = Config::from_toml_file(&path).unwrap_err().to_string();
        std::fs::write(&path, "preset = \"planeloc2\"\n").unwrap();
        let good = Config::from_toml_file(&path);
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(
            error,
            format!(
                "{}: localize.triplets.max_segment_distance must be > 0, got 0.0",
                path.display()
            )
        );
        assert_eq!(good.unwrap(), Config::planeloc2());
        let missing = Config::from_toml_file(dir.join("missing.toml")).unwrap_err();
        assert!(matches!(missing, ConfigError::Read { .. }));
        assert!(missing.to_string().contains("missing.toml"));
    }

    #[test]
    fn sections_table_matches_serde_layout() {
        // Every optional field set, so that serde writes every key.
        let mut config = Config::planeloc2();
        config.localize.candidates.max_pairs_per_local = Some(8);
        let mut from_serde = Vec::new();
        leaf_keys(&config.to_table().unwrap(), "", &mut from_serde);
        let mut from_specs: Vec<String> = SECTIONS
            .iter()
            .flat_map(|s| {
                s.fields
                    .iter()
                    .map(move |f| format!("{}.{}", s.path, f.name))
            })
            .collect();
        from_specs.sort();
        from_serde.sort();
        assert_eq!(from_serde, from_specs);
    }

    #[test]
    fn every_field_is_documented_and_planeloc2_values_are_mentioned() {
        let planeloc = Config::planeloc().to_table().unwrap();
        let planeloc2 = Config::planeloc2().to_table().unwrap();
        for section in SECTIONS {
            assert!(
                !section.doc.trim().is_empty(),
                "{} has no doc",
                section.path
            );
            let (one, two) = (
                table_at(&planeloc, section.path).unwrap(),
                table_at(&planeloc2, section.path).unwrap(),
            );
            for field in section.fields {
                let key = format!("{}.{}", section.path, field.name);
                let doc = one_line(field.doc);
                let cites = [
                    "[RAS19]",
                    "[ACC22]",
                    "[RAL22]",
                    "[ECMR17]",
                    "reference code",
                    "not in the papers",
                    "SPEC §",
                ]
                .iter()
                .any(|source| doc.contains(source));
                assert!(cites, "{key}: doc cites no source: {:?}", field.doc);
                if one.get(field.name) != two.get(field.name) {
                    assert!(
                        field.doc.contains("PlaneLoc2"),
                        "{key}: doc omits PlaneLoc2 value"
                    );
                }
            }
        }
    }

    #[test]
    fn reference_markdown_lists_every_key_with_both_presets() {
        let markdown = reference_markdown().unwrap();
        for section in SECTIONS {
            assert!(markdown.contains(&format!("## `[{}]`", section.path)));
            for field in section.fields {
                assert!(
                    markdown.contains(&format!("| `{}` |", field.name)),
                    "{}",
                    field.name
                );
            }
        }
        assert!(
            markdown.contains("| `min_score` | float | `1.0` | `12700000.0` | >= 0 |"),
            "{markdown}"
        );
        assert!(
            markdown.contains("| `max_kernels` | integer >= 0, or absent | `unset` | `1000` |")
        );
        assert!(markdown.contains("| `kind` | one of: \"appearance\" \"descriptor\" |"));
    }
}
