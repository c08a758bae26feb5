//! `hiu plot` and the pictures a run draws at its end: learning curves of seeded runs per
//! method (SAC runs of different tasks apart) and Q contours, drawn again from the run's last
//! checkpoint.

// Not every helper of the shared test module serves these tests.
// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::train_nav;

use common::{hiu, temp_dir};
use hiu_report::plots::q_contours::{MARGIN_LEFT, MARGIN_TOP, PANEL, POSITIONS, SAMPLE_COLOUR};
use train_nav::train_nav;

/// `hiu plot RUNS --out png`, which must succeed; the picture it drew.
fn plot(runs: &[String], png: &std::path::Path) -> image::RgbImage {
    let mut args = vec!["plot".to_string()];
    args.extend(runs.iter().cloned());
    args.extend(["--out".to_string(), png.to_str().unwrap().to_string()]);
    let out = hiu(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    image::open(png).unwrap().to_rgb8()
}

#[test]
fn plot_combines_seeded_runs_per_method_into_learning_curves() {
    let dir = temp_dir("plot");
    let mut runs = Vec::new();
    for algo in ["hiusac-1", "hiusac-2", "sac"] {
        for seed in ["1", "2", "3"] {
            let run = dir.join(format!("{algo}-{seed}"));
            train_nav(&run, &["--algo", algo, "--seed", seed, "--steps", "300"]);
            // Every run draws its own curves at the end, and its Q contours: a row per policy.
            assert!(run.join("plots/learning_curves.png").exists());
            let rows = if algo == "sac" { 1 } else { 3 };
            let contours = image::image_dimensions(run.join("plots/q_contours.png")).unwrap();
            assert_eq!(contours.1, MARGIN_TOP + rows * PANEL.1);
            runs.push(run.to_str().unwrap().to_string());
        }
    }
    let picture = plot(&runs, &dir.join("curves.png"));
    assert_eq!(
        picture.dimensions(),
        (3 * 560, 460),
        "one panel per task: compound, task 0, task 1"
    );
    let drawn = picture.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    assert!(drawn > 20_000, "only {drawn} non-white pixels");
    // Each method's mean line is drawn in its own colour.
    for algo in ["hiusac-1", "hiusac-2", "sac"] {
        let c = hiu_report::plots::curves::method_colour(algo);
        assert!(
            picture.pixels().any(|p| p.0 == [c.0, c.1, c.2]),
            "{algo}'s curve is missing"
        );
    }
    // A folder that holds no run is refused.
    let out = hiu(&["plot", &runs[0], "no/such/run"]);
    assert_eq!(out.status.code(), Some(1));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn plot_keeps_sac_runs_of_different_tasks_apart() {
    // `hiu plot` once averaged SAC trained on x with SAC trained on y as if they were seeds.
    let dir = temp_dir("plot-sac");
    let mut runs = Vec::new();
    for task in ["x", "y"] {
        let run = dir.join(format!("sac-{task}"));
        train_nav(&run, &["--algo", "sac", "--task", task, "--steps", "300"]);
        runs.push(run.to_str().unwrap().to_string());
    }
    let picture = plot(&runs, &dir.join("curves.png"));
    let sac = hiu_report::plots::curves::method_colour("sac");
    let further = hiu_report::plots::curves::SAC_FURTHER_TASKS[0];
    for (c, which) in [(sac, "SAC on x"), (further, "SAC on y")] {
        assert!(
            picture.pixels().any(|p| p.0 == [c.0, c.1, c.2]),
            "{which} has no curve of its own"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn q_contours_are_drawn_at_the_end_of_a_run_and_again_by_plot() {
    let run = temp_dir("q-contours");
    train_nav(&run, &["--steps", "300"]);
    let png = run.join("plots/q_contours.png");
    let picture = image::open(&png).unwrap().to_rgb8();
    // One row per policy (compound, x, y), one column per position.
    let size = (
        MARGIN_LEFT + POSITIONS.len() as u32 * PANEL.0,
        MARGIN_TOP + 3 * PANEL.1,
    );
    assert_eq!(picture.dimensions(), size);
    let drawn = picture.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    let share = drawn as f64 / (size.0 * size.1) as f64;
    assert!(
        share > 0.5,
        "only {:.0}% of the picture is drawn",
        share * 100.0
    );
    // Heat maps: many colours; sampled actions: in every one of the 15 panels.
    let colours: std::collections::HashSet<[u8; 3]> = picture.pixels().map(|p| p.0).collect();
    assert!(colours.len() > 200, "only {} colours", colours.len());
    let panels_with_samples = (0..3u32)
        .flat_map(|r| (0..POSITIONS.len() as u32).map(move |c| (r, c)))
        .filter(|&(r, c)| {
            let (x0, y0) = (MARGIN_LEFT + c * PANEL.0, MARGIN_TOP + r * PANEL.1);
            (x0..x0 + PANEL.0)
                .flat_map(|x| (y0..y0 + PANEL.1).map(move |y| (x, y)))
                .any(|(x, y)| {
                    picture.get_pixel(x, y).0 == [SAMPLE_COLOUR.0, SAMPLE_COLOUR.1, SAMPLE_COLOUR.2]
                })
        })
        .count();
    assert_eq!(panels_with_samples, 15);

    // `hiu plot` draws it again from the run's last checkpoint: the same picture, so the
    // checkpoint holds the Q nets exactly.
    let first = std::fs::read(&png).unwrap();
    std::fs::remove_file(&png).unwrap();
    let out = hiu(&["plot", run.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains(png.to_str().unwrap()));
    assert_eq!(std::fs::read(&png).unwrap(), first);
    std::fs::remove_dir_all(&run).unwrap();
}
