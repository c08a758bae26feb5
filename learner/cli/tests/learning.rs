//! Learning itself: Navigation2D with `configs/nav2d.toml` (the paper's 100 iterations of 100
//! env steps, training from uniform starts after 1000 random steps) must reach the return
//! thresholds of the foundation issue: compound >= -195, each composable task >= -140.
//!
//! A seed's score per task is the mean of its last 10 evaluations. HIU-SAC must meet all three
//! thresholds on at least 9 of 10 seeds (101-110): a composable task failing on one seed in
//! three, as HIUSAC-1's did from the paper's start alone (docs/reproduction/hiusac1_asymmetry.md),
//! fails this. SAC's compound task is judged by the median over the paper's five seeds. Every
//! seed's scores are printed (run with --nocapture to see them). Each method is checked with its
//! products in f32 and in bf16 (skipped, saying why, where no bf16 kernel runs), at the same
//! thresholds.

use std::path::{Path, PathBuf};

use hiu_config::{Algo, Config, Precision};
use hiu_envs::Navigation2D;
use hiu_run::train::{no_pictures, train, Display};
use hiu_shared::nn::bf16::Bf16Kernel;

const PAPER_SEEDS: [u64; 5] = [610, 710, 810, 910, 1010];
const CHECK_SEEDS: [u64; 10] = [101, 102, 103, 104, 105, 106, 107, 108, 109, 110];
const COMPOUND_MIN: f64 = Navigation2D::LEARNED_COMPOUND;
const COMPOSABLE_MIN: f64 = Navigation2D::LEARNED_COMPOSABLE;

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(|a, b| a.partial_cmp(b).unwrap());
    xs[xs.len() / 2]
}

/// Per seed, the mean of the last 10 evaluations of each env task [x, y, compound].
fn scores(algo: Algo, precision: Precision, seeds: &[u64]) -> Vec<Vec<f64>> {
    let root = &Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut config = Config::load(&root.join("configs/nav2d.toml")).unwrap();
    config.run.algo = algo;
    config.train.precision = precision;
    // The tests run side by side on the machine's cores: one learner thread each (results are
    // identical to two).
    config.train.learner_threads = 1;
    // The deterministic in-process loop; tests/multiprocess_*.rs train with actor processes.
    config.actors.count = 0;
    seeds
        .iter()
        .map(|&seed| {
            config.run.seed = seed;
            let dir: PathBuf = std::env::temp_dir().join(format!(
                "hiu-learning-{}-{}-{}-{seed}",
                std::process::id(),
                algo.name(),
                precision.name()
            ));
            let outcome = train(&config, &dir, Display::Quiet, no_pictures).unwrap();
            std::fs::remove_dir_all(&dir).unwrap();
            assert_eq!(outcome.evaluations.len(), 101);
            let last = &outcome.evaluations[outcome.evaluations.len() - 10..];
            let score: Vec<f64> = (0..3)
                .map(|t| last.iter().map(|e| e[t]).sum::<f64>() / 10.0)
                .collect();
            eprintln!(
                "{} {} seed {seed}: compound {:.1}, task x {:.1}, task y {:.1}",
                algo.name(),
                precision.name(),
                score[2],
                score[0],
                score[1]
            );
            score
        })
        .collect()
}

/// Whether `precision` can run here; prints why not.
fn runs_here(test: &str, precision: Precision) -> bool {
    if precision == Precision::Bf16 && Bf16Kernel::best().is_none() {
        eprintln!("SKIPPED {test}: no bf16 kernel runs on this machine");
        return false;
    }
    true
}

fn check_hiusac(algo: Algo, precision: Precision) {
    if !runs_here(algo.name(), precision) {
        return;
    }
    let s = scores(algo, precision, &CHECK_SEEDS);
    let failing: Vec<u64> = CHECK_SEEDS
        .iter()
        .zip(&s)
        .filter(|(_, x)| x[2] < COMPOUND_MIN || x[0] < COMPOSABLE_MIN || x[1] < COMPOSABLE_MIN)
        .map(|(&seed, _)| seed)
        .collect();
    eprintln!(
        "{} {}: {} of {} seeds meet the thresholds",
        algo.name(),
        precision.name(),
        CHECK_SEEDS.len() - failing.len(),
        CHECK_SEEDS.len()
    );
    assert!(
        failing.len() <= 1,
        "{} {}: seeds {failing:?} miss compound >= {COMPOUND_MIN} or a composable task >= {COMPOSABLE_MIN}",
        algo.name(),
        precision.name()
    );
}

fn check_sac(precision: Precision) {
    if !runs_here("sac", precision) {
        return;
    }
    let s = scores(Algo::Sac, precision, &PAPER_SEEDS);
    let compound = median(s.iter().map(|x| x[2]).collect());
    eprintln!("sac {}: median compound {compound:.1}", precision.name());
    assert!(
        compound >= COMPOUND_MIN,
        "sac {}: median compound score {compound:.1} < {COMPOUND_MIN}",
        precision.name()
    );
}

#[test]
fn hiusac1_learns_navigation2d() {
    check_hiusac(Algo::HiuSac1, Precision::F32);
}

#[test]
fn hiusac2_learns_navigation2d() {
    check_hiusac(Algo::HiuSac2, Precision::F32);
}

#[test]
fn sac_learns_the_navigation2d_compound_task() {
    check_sac(Precision::F32);
}

#[test]
fn hiusac1_learns_navigation2d_in_bf16() {
    check_hiusac(Algo::HiuSac1, Precision::Bf16);
}

#[test]
fn hiusac2_learns_navigation2d_in_bf16() {
    check_hiusac(Algo::HiuSac2, Precision::Bf16);
}

#[test]
fn sac_learns_the_navigation2d_compound_task_in_bf16() {
    check_sac(Precision::Bf16);
}
