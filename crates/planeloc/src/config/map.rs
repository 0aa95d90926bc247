//! Parameters of the two segment maps: [`MergedMapConfig`] for PlaneLoc's merged map ([RAS19]
//! §3.2–3.4, SPEC §3; the `[merged_map]` table) and [`ViewMapConfig`] for PlaneLoc2's view map
//! ([ACC22] §V-A, SPEC §4; the `[view_map]` table).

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
