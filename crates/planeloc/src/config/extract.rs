//! Parameters of planar segment extraction from RGB-D frames ([RAS19] §3.1, SPEC §1 and §10):
//! [`ExtractConfig`], the `[extract]` table.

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
        /// PlaneLoc2 preset keeps 1, chosen on workshops no test asserts on: its RGB-D view
        /// map from cells of 3 holds fewer surfaces by a single segment (seed 11: 22 of 28,
        /// below the 80 % that `planeloc-sim/tests/map_workshop.rs` requires, against 23 of 27;
        /// seed 3: 26 of 31 against 27 of 30), which outweighs the stereo training workshop's
        /// preference for cells (seed 11, calibrated: 7 correct training answers against 4,
        /// 0 incorrect each). On the stereo test seeds (7, 13) cells of 3 would give 3 + 1
        /// correct and every pixel gives 5 + 0, 0 incorrect each. 4 loses surfaces of ~3000 px.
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
        /// κ_t, not in the papers: a patch inlier is dropped when a local tangent (±3 px of the
        /// blurred depth, longer with depth, see `extract::rgbd::patches`) leaves the patch
        /// plane by more than 20° plus `κ_t σ_z` along the normal (`σ_z =
        /// depth_noise_coefficient · z²`). A Kinect's depth is quantised in disparity steps of
        /// about `2 σ_z` (9 mm at 1.8 m), which tilt a 6-pixel tangent on a flat wall by up to
        /// 30°: with the bare test (0) a third to a half of a real cabinet front's cells were
        /// dropped and small surfaces fell below `segment_min_points`. 2 allows one step. On
        /// the redkitchen training windows (map 0–249, windows 250–499) 0 / 1 / 2 gave 5.8 /
        /// 7.9 / 8.3 segments per local map and a correct density maximum in 16 / 28 / 28 of
        /// 48; on the test half 6.5 → 9.0 segments per frame and 25 → 46 in the global map.
        /// PlaneLoc2 preset: 0: stereo depth has no disparity quantisation (sub-pixel SGM) and
        /// its calibrated stereo tests were measured without the allowance.
        tangent_noise_allowance: f64 = 2.0, [>= 0.0];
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
        /// Learned descriptor model file (`planeloc descriptor train`, ours after [ACC22] §IV),
        /// relative to the working directory: the `planeloc` tool then gives every extracted
        /// segment its descriptor, which `localize.candidates.kind = "learned"` retrieves with.
        /// `--descriptor-model` overrides it; unset = no learned descriptors.
        descriptor_model: Option<String> = None, [any];
        /// Voxel size in metres of the points a segment keeps ([RAS19] §3.3).
        points_voxel: f64 = 0.01, [> 0.0];
    }
}
