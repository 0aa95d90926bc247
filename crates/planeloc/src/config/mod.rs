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
//! # Files
//! - `schema`: [`FieldSpec`], [`SectionSpec`], [`TomlType`], [`Range`] and the `section!` /
//!   `config_enum!` macros every section is declared with (declared first, `#[macro_use]`);
//! - the section declarations, one file per stage family:
//!   - `extract`: [`ExtractConfig`];
//!   - `map`: [`MergedMapConfig`], [`ViewMapConfig`];
//!   - `stereo`: [`StereoConfig`];
//!   - `localize`: [`LocalizeConfig`] and its stage sections [`CandidateConfig`],
//!     [`TripletConfig`], [`SolverConfig`], [`EvaluationConfig`], [`DensityConfig`],
//!     [`CheckConfig`], [`PoseRefineConfig`], [`GravityConfig`], [`PartialConfig`] with their enums;
//! - this file: [`Config`], the sections' tree, and [`SECTIONS`], the leaf sections' table;
//! - `presets`: [`Config::planeloc`], [`Config::planeloc2`] and [`Preset`];
//! - `toml_io`: reading (key and type checks, merging over the preset) and writing TOML;
//! - `validate`: [`Config::validate`], the range and consistency checks;
//! - `error`: [`ConfigError`];
//! - `reference`: [`reference_markdown`], the configuration reference the README embeds.
//!
//! A new field is one declaration in its section's `section!` block (doc, type, default,
//! range); a new leaf section is a `section!` block plus its field in [`Config`] (or
//! [`LocalizeConfig`]) and its line in [`SECTIONS`].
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
//! Each leaf section is declared once through the `section!` macro (file `schema`): for every
//! field its doc comment (meaning, paper symbol, section), type, PlaneLoc default and allowed
//! range. From that single declaration the macro generates the struct (its rustdoc gets a
//! generated "Default / Allowed" line, so the stated default can never drift from the code), its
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

#[macro_use]
mod schema;

mod error;
mod extract;
mod localize;
mod map;
mod presets;
mod reference;
mod stereo;
mod toml_io;
mod validate;

#[cfg(test)]
mod tests;

use serde::{Deserialize, Serialize};

pub use error::ConfigError;
pub use extract::ExtractConfig;
pub use localize::{
    CandidateConfig, CandidateKind, CheckConfig, CheckKind, DensityConfig, EvaluationConfig,
    GravityConfig, LocalizeConfig, PartialConfig, PoseRefineConfig, SegmentDistanceKind,
    SeparationKind, SolverConfig, SolverKind, TripletConfig, WeightKind,
};
pub use map::{MergedMapConfig, ViewMapConfig};
pub use presets::Preset;
pub use reference::reference_markdown;
pub use schema::{FieldSpec, Range, SectionSpec, TomlType};
pub use stereo::StereoConfig;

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
    PoseRefineConfig::spec("localize.refine"),
    GravityConfig::spec("localize.gravity"),
    PartialConfig::spec("localize.partial"),
];
