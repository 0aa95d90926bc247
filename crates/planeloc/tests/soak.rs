//! Long runs and concurrent callers (issue 23): one [`Localizer`] answers [`SOAK_QUERIES`]
//! local maps in one process with resident memory flat (at most 5 % growth from the end of a
//! warm-up to the end) and every answer identical to the one a fresh localizer gave first;
//! and it is `Send + Sync`, answering 8 threads at once exactly as one.
//!
//! The maps are the synthetic segment worlds of `localize_synthetic.rs` (16 rectangles, local
//! maps of 10), so that 5 000 localizations take seconds: the run checks the localizer's own
//! state and allocations, which do not depend on the map's realism. Resident memory is read
//! from `/proc/self/statm` (Linux; elsewhere only the answers are checked).

#[path = "support/synthetic_maps.rs"]
mod synthetic_maps;

use nalgebra::Point3;
use planeloc::config::Config;
use planeloc::localize::{Localization, Localizer};
use planeloc::map::LocalizationMap;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use synthetic_maps::{local_map, map_of, random_pose, random_scene};

/// Localizations of the soak.
const SOAK_QUERIES: usize = 5_000;
/// Localizations before the resident memory is first read.
const WARM_UP: usize = 500;
/// Largest growth of resident memory after the warm-up.
const MAX_GROWTH: f64 = 0.05;

/// The global map and local maps seen from several poses in it (some recognizable, some of
/// another world).
fn scene() -> (LocalizationMap, Vec<LocalizationMap>) {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let t_world_cam = random_pose(&mut rng, 3.0);
    let eye = Point3::from(t_world_cam.translation.vector);
    let global = map_of(random_scene(&mut rng, 16, &eye));
    let foreign = map_of(random_scene(&mut rng, 16, &eye));
    let mut locals = Vec::new();
    for k in 0..6 {
        let ids: Vec<usize> = (k..k + 10).collect();
        let t = random_pose(&mut rng, 0.5) * t_world_cam;
        locals.push(local_map(&global, &ids, &t));
        locals.push(local_map(&foreign, &ids, &t));
    }
    (global, locals)
}

/// Resident memory in bytes, where the system tells.
fn resident_bytes() -> Option<u64> {
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: u64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4096)
}

#[test]
fn five_thousand_localizations_keep_memory_flat_and_answers_equal() {
    let config = Config::planeloc();
    let (global, locals) = scene();
    let first: Vec<Localization> = locals
        .iter()
        .map(|l| Localizer::new(&config, &global).localize(l))
        .collect();
    assert!(
        first.iter().any(|r| r.pose().is_some()),
        "some queries are recognizable"
    );
    let localizer = Localizer::new(&config, &global);
    let mut after_warm_up = None;
    for i in 0..SOAK_QUERIES {
        let k = i % locals.len();
        assert_eq!(localizer.localize(&locals[k]), first[k], "query {i}");
        if i + 1 == WARM_UP {
            after_warm_up = resident_bytes();
        }
    }
    if let (Some(before), Some(after)) = (after_warm_up, resident_bytes()) {
        let growth = after as f64 / before as f64 - 1.0;
        println!(
            "{SOAK_QUERIES} localizations: resident {:.1} MB after {WARM_UP}, {:.1} MB at the end",
            before as f64 / 1e6,
            after as f64 / 1e6
        );
        assert!(
            growth <= MAX_GROWTH,
            "resident memory grew by {:.1} %",
            100.0 * growth
        );
    }
}

#[test]
fn eight_threads_get_the_answers_of_one() {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<Localizer<'_>>();
    let config = Config::planeloc();
    let (global, locals) = scene();
    let localizer = Localizer::new(&config, &global);
    let alone: Vec<Localization> = locals.iter().map(|l| localizer.localize(l)).collect();
    std::thread::scope(|scope| {
        let workers: Vec<_> = (0..8)
            .map(|t| {
                let (localizer, locals) = (&localizer, &locals);
                scope.spawn(move || {
                    // each thread starts at another query, so they overlap differently
                    (0..locals.len())
                        .map(|i| (i + t) % locals.len())
                        .map(|k| (k, localizer.localize(&locals[k])))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        for worker in workers {
            for (k, answer) in worker.join().expect("no panic") {
                assert_eq!(answer, alone[k], "query {k}");
            }
        }
    });
}
