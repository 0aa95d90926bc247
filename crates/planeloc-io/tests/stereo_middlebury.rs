//! Accuracy and σ_d calibration of the stereo matcher (`planeloc::extract::stereo`) on the
//! real Middlebury 2014 "Motorcycle" pair at quarter resolution (741×500, ndisp 64), and the
//! same σ_d setting on a synthetic pair of `planeloc_sim` (no tuning to one image), both used
//! to fit the σ_d coefficients, and on a held-out synthetic frame that was not.
//!
//! Scores are over every ground-truth pixel (the output is dense: invalid pixels are filled)
//! and over the valid (`consistent`) pixels alone. Bounds were measured on these pairs (see
//! the report of `scripts/stereo_vs_opencv.py`) and carry a margin; the Middlebury test is
//! skipped when the shared data folder is absent.

use planeloc_testdata::{MIDDLEBURY, shared_data};

use planeloc::extract::stereo::{DisparityMap, match_stereo};
use planeloc::{Config, Image};
use planeloc_io::calib::read_middlebury_calib;
use planeloc_io::images::read_rgb;
use planeloc_io::pfm::read_pfm;
use planeloc_sim::{SensorConfig, Simulator, WorldKind};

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

/// Gaussian shares within 1, 2 and 3 σ.
const GAUSSIAN: [f64; 3] = [0.683, 0.954, 0.997];

/// Each σ_d share lies within `tolerance` of a Gaussian's (above the 3 σ one by at most
/// 0.003, its distance to 1).
fn assert_calibrated(name: &str, s: &Scores, tolerance: [f64; 3]) {
    for (k, ((share, gaussian), tol)) in s.within.iter().zip(GAUSSIAN).zip(tolerance).enumerate() {
        assert!(
            (share - gaussian).abs() <= tol,
            "{name}: {} σ_d share {share:.4}, expected {gaussian} ± {tol}",
            k + 1
        );
    }
}

/// Bands of the real pair: its 3 σ_d share stays about 3 % short of a Gaussian's (module doc
/// of `extract::stereo`; 94.7 % before the discontinuity mixture, which this band rejects).
const MOTORCYCLE_BANDS: [f64; 3] = [0.06, 0.045, 0.04];
/// Bands of the synthetic pairs.
const SYNTHETIC_BANDS: [f64; 3] = [0.06, 0.015, 0.008];

#[test]
fn motorcycle_accuracy_and_sigma_calibration() {
    let Some(dir) = shared_data(MIDDLEBURY) else {
        return;
    };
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
    assert_calibrated("motorcycle, all", &all, MOTORCYCLE_BANDS);
    assert_calibrated("motorcycle, valid", &valid, MOTORCYCLE_BANDS);
}

/// Matches frame `frame` of the 90-pose "map" trajectory of `world` (seed 7) and scores it
/// against the rendered depth (disparities below 63 px).
fn synthetic_scores(
    world: WorldKind,
    frame: usize,
) -> Result<(Scores, Scores), Box<dyn std::error::Error>> {
    let sim = Simulator::preset(world, SensorConfig::default(), 7)?;
    let poses = sim.trajectory("map", 90)?;
    let pair = sim.stereo(&poses[frame]);
    let rig = pair.frame.rig;
    let mut config = Config::default().stereo;
    config.max_disparity = 64;
    let map = match_stereo(&pair.frame.left, &pair.frame.right, &config)?;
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
    eprintln!("{world:?} frame {frame}, all GT pixels: {all:?}\n  valid pixels: {valid:?}");
    Ok((all, valid))
}

#[test]
fn synthetic_pair_sigma_calibration() {
    // The pair the σ_d coefficients were fitted on with Motorcycle.
    let (all, valid) = synthetic_scores(WorldKind::Workshop, 0).unwrap();
    // Measured: bad-2.0 0.12 %, MAE 0.12 px.
    assert!(all.bad2 < 0.01, "bad-2.0 {}", all.bad2);
    assert!(all.mae < 0.2, "MAE {}", all.mae);
    assert_calibrated("synthetic, all", &all, SYNTHETIC_BANDS);
    assert_calibrated("synthetic, valid", &valid, SYNTHETIC_BANDS);
}

#[test]
fn held_out_synthetic_pair_sigma_calibration() {
    // Not used for fitting: another frame, further along the trajectory.
    let (all, valid) = synthetic_scores(WorldKind::Workshop, 45).unwrap();
    // Measured: bad-2.0 1.1 %, MAE 0.17 px.
    assert!(all.bad2 < 0.02, "bad-2.0 {}", all.bad2);
    assert!(all.mae < 0.25, "MAE {}", all.mae);
    assert_calibrated("held-out synthetic, all", &all, SYNTHETIC_BANDS);
    assert_calibrated("held-out synthetic, valid", &valid, SYNTHETIC_BANDS);
}
