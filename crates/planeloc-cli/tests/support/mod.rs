//! Running the `planeloc` binary from the integration tests: one home for the helpers every
//! CLI test file uses.

// Each test file is its own crate and uses a different subset of these helpers.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The binary under test.
pub const BIN: &str = env!("CARGO_BIN_EXE_planeloc");

/// Runs the binary with `args`.
pub fn planeloc(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .expect("the planeloc binary runs")
}

/// Runs the binary and requires success, returning stdout.
pub fn planeloc_ok(args: &[&str]) -> String {
    let out = planeloc(args);
    assert!(
        out.status.success(),
        "planeloc {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Runs the binary, requires failure, returns stderr.
pub fn planeloc_err(args: &[&str]) -> String {
    let out = planeloc(args);
    assert!(!out.status.success(), "planeloc {args:?} should fail");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A fresh, empty scratch folder for one test.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("planeloc-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir
}

/// A fixed linear congruential generator: uniform draws in (0, 1) and Gaussian ones
/// (Box–Muller), so tests draw reproducible noise without a random-number dependency.
pub struct Lcg(pub u64);

impl Lcg {
    /// The next uniform draw in (0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// The next standard normal draw.
    pub fn gaussian(&mut self) -> f64 {
        let (a, b) = (self.uniform(), self.uniform());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

/// `q · v` for a unit quaternion `[qx, qy, qz, qw]`.
pub fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let [x, y, z, w] = q;
    let u = [x, y, z];
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let t = cross(u, v).map(|c| 2.0 * c);
    let ut = cross(u, t);
    std::array::from_fn(|i| v[i] + w * t[i] + ut[i])
}

/// A path as a command-line argument.
pub fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// Runs `planeloc eval` on a results folder against `groundtruth` with `criterion` (its
/// `--criterion` value), prints its table and returns the parsed `eval.json`.
pub fn evaluate(results: &Path, groundtruth: &Path, criterion: &str) -> serde_json::Value {
    println!(
        "{}",
        planeloc_ok(&[
            "eval",
            s(results),
            "--groundtruth",
            s(groundtruth),
            "--criterion",
            criterion
        ])
    );
    serde_json::from_str(&std::fs::read_to_string(results.join("eval.json")).expect("eval.json"))
        .expect("eval.json is JSON")
}

/// `planeloc sim --stereo` of the workshop at 320×240, `frames` of `trajectory` at `rate` Hz,
/// into `dir`.
pub fn simulate_stereo_workshop(
    dir: &Path,
    trajectory: &str,
    frames: &str,
    rate: &str,
    seed: &str,
) {
    planeloc_ok(&[
        "sim",
        "--world",
        "workshop",
        "--stereo",
        "--trajectory",
        trajectory,
        "--frames",
        frames,
        "--rate",
        rate,
        "--width",
        "320",
        "--height",
        "240",
        "--focal",
        "262.5",
        "--seed",
        seed,
        "--out",
        s(dir),
    ]);
}
