//! Accuracy and σ_d calibration of the stereo matcher (`planeloc::extract::stereo`) on the
//! real Middlebury 2014 "Motorcycle" pair at quarter resolution (741×500, ndisp 64).
//!
//! Bounds were measured on this pair (see the report of `scripts/stereo_vs_opencv.py`) and
//! carry a margin; the test is skipped when the shared data folder is absent.

use std::path::Path;

use planeloc::extract::stereo::match_stereo;
use planeloc::{Config, Image};
use planeloc_io::calib::read_middlebury_calib;
use planeloc_io::images::read_rgb;
use planeloc_io::pfm::read_pfm;

const DATA: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../../shared/data/middlebury-motorcycle-quarter"
);

/// Share of GT pixels with error > 2 px, mean absolute error, and the shares of GT pixels
/// whose error is within 1, 2 and 3 σ_d.
struct Scores {
    bad2: f64,
    mae: f64,
    within: [f64; 3],
}

fn score(disparity: &Image<f32>, sigma: &Image<f32>, truth: &Image<f32>) -> Scores {
    let (mut n, mut bad, mut abs, mut within) = (0usize, 0usize, 0.0f64, [0usize; 3]);
    for ((&d, &s), &t) in disparity.data.iter().zip(&sigma.data).zip(&truth.data) {
        if !t.is_finite() {
            continue;
        }
        let e = f64::from((d - t).abs());
        n += 1;
        bad += usize::from(e > 2.0);
        abs += e;
        for (k, w) in within.iter_mut().enumerate() {
            *w += usize::from(e <= (k + 1) as f64 * f64::from(s));
        }
    }
    let n = n as f64;
    Scores {
        bad2: bad as f64 / n,
        mae: abs / n,
        within: within.map(|w| w as f64 / n),
    }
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
    let s = score(&map.disparity, &map.sigma, &truth);
    eprintln!(
        "bad-2.0 {:.4}, MAE {:.3} px, within 1/2/3 σ_d {:?}",
        s.bad2, s.mae, s.within
    );
    // Measured with the default configuration: bad-2.0 0.092, MAE 1.95 px, 80/93/95 %.
    assert!(s.bad2 < 0.105, "bad-2.0 {}", s.bad2);
    assert!(s.mae < 2.2, "MAE {}", s.mae);
    assert!(
        (0.70..0.90).contains(&s.within[0]),
        "1 σ_d share {}",
        s.within[0]
    );
    assert!(s.within[1] > 0.90, "2 σ_d share {}", s.within[1]);
    assert!(s.within[2] > 0.93, "3 σ_d share {}", s.within[2]);
}
