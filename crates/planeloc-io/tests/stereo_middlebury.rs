//! Accuracy and σ_d calibration of the stereo matcher (`planeloc::extract::stereo`) on the
//! real Middlebury 2014 "Motorcycle" pair at quarter resolution (741×500, ndisp 64), and the
//! same σ_d setting on a synthetic pair of `planeloc_sim` (no tuning to one image).
//!
//! Scores are over every ground-truth pixel (the output is dense: invalid pixels are filled)
//! and over the valid (`consistent`) pixels alone. Bounds were measured on these pairs (see
//! the report of `scripts/stereo_vs_opencv.py`) and carry a margin; the Middlebury test is
//! skipped when the shared data folder is absent.

use std::path::Path;

use planeloc::extract::stereo::{DisparityMap, match_stereo};
use planeloc::{Config, Image};
use planeloc_io::calib::read_middlebury_calib;
use planeloc_io::images::read_rgb;
use planeloc_io::pfm::read_pfm;
use planeloc_sim::{SensorConfig, Simulator, WorldKind};

const DATA: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../../shared/data/middlebury-motorcycle-quarter"
);

/// Scores over one set of pixels: share with error > 2 px, mean absolute error, and the
/// shares whose error is within 1, 2 and 3 σ_d.
#[derive(Debug)]
struct Scores {
    pixels: usize,
    bad2: f64,
    mae: f64,
    within: [f64; 3],
}

impl Scores {
    fn new(errors: &[(f64, f64)]) -> Self {
        let n = errors.len().max(1) as f64;
        let share = |f: &dyn Fn(f64, f64) -> bool| {
            errors.iter().filter(|&&(e, s)| f(e, s)).count() as f64 / n
        };
        Self {
            pixels: errors.len(),
            bad2: share(&|e, _| e > 2.0),
            mae: errors.iter().map(|e| e.0).sum::<f64>() / n,
            within: [1.0, 2.0, 3.0].map(|k| share(&|e, s| e <= k * s)),
        }
    }
}

/// Scores over all ground-truth pixels (finite `truth`) and over the valid ones.
fn score(map: &DisparityMap, truth: &Image<f32>) -> (Scores, Scores) {
    let pixels = map
        .disparity
        .data
        .iter()
        .zip(&map.sigma.data)
        .zip(&map.consistent.data)
        .zip(&truth.data)
        .filter(|(_, t)| t.is_finite());
    let (mut all, mut valid) = (Vec::new(), Vec::new());
    for (((&d, &s), &ok), &t) in pixels {
        let pair = (f64::from((d - t).abs()), f64::from(s));
        all.push(pair);
        if ok {
            valid.push(pair);
        }
    }
    (Scores::new(&all), Scores::new(&valid))
}

/// The σ_d shares are close to a Gaussian's 68.3 / 95.4 / 99.7 %.
fn assert_calibrated(name: &str, s: &Scores) {
    let [one, two, three] = s.within;
    assert!((0.62..0.78).contains(&one), "{name}: 1 σ_d share {one}");
    assert!((0.86..0.99).contains(&two), "{name}: 2 σ_d share {two}");
    assert!(three > 0.93, "{name}: 3 σ_d share {three}");
}

#[test]
fn motorcycle_accuracy_and_sigma_calibration() {
    let dir = Path::new(DATA);
    if !dir.exists() {
        eprintln!("skipping: {} not found", dir.display());
        return;
    }
    let calib = read_middlebury_calib(&dir.join("calib.txt")).unwrap();
    let left = read_rgb(&dir.join("im0.png")).unwrap();
    let right = read_rgb(&dir.join("im1.png")).unwrap();
    let truth = read_pfm(&dir.join("disp0GT.pfm")).unwrap();
    let mut config = Config::default().stereo;
    config.max_disparity = calib.ndisp.unwrap_or(64);
    let map = match_stereo(&left, &right, &config).unwrap();
    let (all, valid) = score(&map, &truth);
    eprintln!("motorcycle, all GT pixels: {all:?}\nmotorcycle, valid pixels: {valid:?}");
    // Measured: bad-2.0 8.5 %, MAE 1.36 px (OpenCV StereoSGBM, row-filled: 9.6 %, 1.59 px).
    assert!(all.bad2 < 0.092, "bad-2.0 {}", all.bad2);
    assert!(all.mae < 1.5, "MAE {}", all.mae);
    assert!(
        valid.pixels as f64 > 0.8 * all.pixels as f64,
        "valid {}",
        valid.pixels
    );
    assert_calibrated("motorcycle, all", &all);
    assert_calibrated("motorcycle, valid", &valid);
}

#[test]
fn synthetic_pair_sigma_calibration() {
    let sim = Simulator::preset(WorldKind::Workshop, SensorConfig::default(), 7).unwrap();
    let poses = sim.trajectory("map", 90).unwrap();
    let pair = sim.stereo(&poses[0]);
    let rig = pair.frame.rig;
    let mut config = Config::default().stereo;
    config.max_disparity = 64;
    let map = match_stereo(&pair.frame.left, &pair.frame.right, &config).unwrap();
    let truth = Image {
        width: pair.depth_truth.width,
        height: pair.depth_truth.height,
        data: pair
            .depth_truth
            .data
            .iter()
            .map(|&z| {
                let d = rig.camera.fx * rig.baseline / f64::from(z);
                if z > 0.0 && d < 63.0 {
                    d as f32
                } else {
                    f32::INFINITY
                }
            })
            .collect(),
    };
    let (all, valid) = score(&map, &truth);
    eprintln!("synthetic, all GT pixels: {all:?}\nsynthetic, valid pixels: {valid:?}");
    // Measured: bad-2.0 0.12 %, MAE 0.12 px.
    assert!(all.bad2 < 0.01, "bad-2.0 {}", all.bad2);
    assert!(all.mae < 0.2, "MAE {}", all.mae);
    assert_calibrated("synthetic, all", &all);
    assert_calibrated("synthetic, valid", &valid);
}
