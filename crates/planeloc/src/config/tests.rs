use super::reference::one_line;
use super::toml_io::{join_key, table_at};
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
    config.extract.descriptor_model = Some("models/descriptor.pldesc".into());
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
        markdown.contains("| `min_score` | float | `0.0` | `12700000.0` | >= 0 |"),
        "{markdown}"
    );
    assert!(markdown.contains("| `max_kernels` | integer >= 0, or absent | `unset` | `1000` |"));
    assert!(markdown.contains("| `kind` | one of: \"appearance\" \"descriptor\" \"learned\" |"));
}
