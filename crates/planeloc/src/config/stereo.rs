//! Parameters of depth from stereo with per-pixel uncertainty ([RAL22]; [ACC22] §IV-A; SPEC §5):
//! [`StereoConfig`], the `[stereo]` table. Besides the papers' values it holds those of our
//! classical semi-global-matching substitute for their learned cost volume.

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
