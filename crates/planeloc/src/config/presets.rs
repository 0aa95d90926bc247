//! The two presets reproducing the papers: [`Config::planeloc`] ([RAS19]; equal to
//! `Config::default()`) and [`Config::planeloc2`] ([ACC22], with the reference code's launch-file
//! values where the paper and the code disagree), and [`Preset`], their name in TOML.

use super::{
    CandidateKind, CheckKind, Config, SegmentDistanceKind, SeparationKind, SolverKind, WeightKind,
};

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
    /// hypotheses, and the tuned fail-safe thresholds 1.27e7 / 0.2 / 4 / 0.44 (PlaneLoc's
    /// explained-area check off, its matched-area ratio plays that part). Extraction keeps
    /// every pixel (`cell_size` 1, the paper's pipeline, chosen on training scenes: see
    /// [`crate::config::ExtractConfig`]'s `cell_size`). `min_translation_constraint` is
    /// PlaneLoc's 0.02, derived from normal noise, not from a scene (see
    /// [`crate::config::CheckConfig`]): a pose whose matched planes leave a direction of the
    /// translation free rests on hull overlaps along it, and a matched-area ratio stays high
    /// along a uniform corridor. On six stereo workshops (seeds 7, 11, 13, 17, 19, 23) it
    /// changed no answer.
    pub fn planeloc2() -> Self {
        let mut config = Self::default();
        config.extract.cell_size = 1;
        config.extract.tangent_noise_allowance = 0.0;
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
        localize.checks.min_score_difference = 0.2;
        localize.checks.min_distinct = 4;
        localize.checks.min_explained_ratio = 0.0;
        localize.checks.min_matched_ratio = 0.44;
        localize.checks.refine_final_pose = true;
        config
    }
}
