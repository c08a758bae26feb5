//! `hiu report` of made-up runs: it averages the last ten evaluations, quotes final
//! evaluations, lists unfinished runs, gives runs that differ in a setting sections of their
//! own; and the committed reproduction report is what `hiu report` writes from the committed
//! runs.

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::sweeps;

use std::fs;
use std::path::Path;

use common::{temp_dir, workspace_root};
use sweeps::report;

/// A run folder `name` in `dir` of `algo` (and SAC `task`) with 12 iterations, and, unless
/// `rows` is 0, a progress.csv of its first `rows` rows: return_compound = scale x iteration,
/// success_compound 1 from iteration 6 on when `success`.
fn fake_run(
    dir: &Path,
    name: &str,
    algo: &str,
    task: Option<&str>,
    rows: usize,
    scale: f64,
    success: bool,
) {
    let mut config =
        hiu_config::Config::load(&workspace_root().join("configs/nav2d.toml")).unwrap();
    config.run.algo = <hiu_config::Algo as clap::ValueEnum>::from_str(algo, false).unwrap();
    config.run.task = task.map(str::to_string);
    config.train.iterations = 12;
    let run = dir.join(name);
    fs::create_dir_all(&run).unwrap();
    fs::write(run.join("config.toml"), config.to_toml()).unwrap();
    if rows == 0 {
        return;
    }
    let mut csv =
        String::from("iteration,env_steps,wall_s,return_compound,return_task_0,return_task_1");
    csv.push_str(if success { ",success_compound\n" } else { "\n" });
    for i in 0..rows {
        let s = scale * i as f64;
        csv.push_str(&format!(
            "{i},{},{:.3},{s},{s},{s}",
            i * 100,
            i as f64 * 1.5
        ));
        csv.push_str(&if success {
            format!(",{}\n", (i >= 6) as u8)
        } else {
            "\n".into()
        });
    }
    fs::write(run.join("progress.csv"), csv).unwrap();
}

#[test]
fn the_report_averages_the_last_ten_evaluations_quotes_final_evaluations_and_lists_unfinished_runs()
{
    let dir = temp_dir("report");
    fake_run(&dir, "a", "hiusac-2", None, 13, 1.0, true);
    fake_run(&dir, "b", "hiusac-2", None, 13, 3.0, true);
    fake_run(&dir, "c", "hiusac-2", None, 5, 1.0, true);
    fake_run(&dir, "d", "hiusac-2", None, 0, 1.0, true);
    fake_run(&dir, "e", "sac", Some("compound"), 13, 2.0, false);
    // Final evaluations: a scores 15 (succeeding twice), b 40 (once in two), the partial c is
    // left out, and e's damaged file is named.
    let final_eval = |run: &str, text: &str| {
        fs::write(dir.join(run).join("final_eval_episodes.csv"), text).unwrap();
    };
    let episodes = |(r0, s0), (r1, s1)| {
        ["x", "y", "compound"]
            .iter()
            .map(|t| format!("{t},0,{r0},{s0}\n{t},1,{r1},{s1}\n"))
            .collect::<String>()
    };
    final_eval(
        "a",
        &format!(
            "task,episode,return,success\n{}",
            episodes((10, 1), (20, 1))
        ),
    );
    final_eval(
        "b",
        &format!(
            "task,episode,return,success\n{}",
            episodes((30, 1), (50, 0))
        ),
    );
    final_eval(
        "c",
        &format!("task,episode,return,success\n{}", episodes((0, 0), (0, 0))),
    );
    final_eval("e", "task,return,success\nx,1\n");
    let md = report(&dir, &dir.join("report.md"));
    // Iterations 3..=12 average to 7.5 per unit of scale: runs a and b give 7.5 and 22.5, a
    // sample std of 7.5 sqrt(2) = 10.61; the one SAC run has no spread.
    let expected = [
        "| compound | hiusac-2 | 2 | 15.00 ± 10.61 | – | 0.70 ± 0.00 | 1.000 |",
        "| compound | sac (trained on compound) | 1 | 15.00 (n = 1) | – | – | – |",
        "| compound | untrained (iteration 0) | 3 | 0.00 ± 0.00 | – | – | – |",
        "| x | hiusac-2 | 2 | 15.00 ± 10.61 | – | – | – |",
        // Written here without `run.version`: no commit to name.
        "| `c` | partial (4/12 iterations) | 400 | 6.0 | **no commit** |",
        "| `d` | not started | – | – | **no commit** |",
        "| `e` | complete | 1200 | 18.0 | **no commit** |",
        "5 of 5 runs record no commit (their `hiu` predates the stamp): the code they ran cannot be named.",
        // Means 15 and 40, successes 1 and 0.5: sample stds 12.5 sqrt(2), 0.25 sqrt(2).
        "| compound | hiusac-2 | 2 | 2 | 27.50 ± 17.68 | – | 0.75 ± 0.35 |",
        "| y | hiusac-2 | 2 | 2 | 27.50 ± 17.68 | – | 0.75 ± 0.35 |",
    ];
    for line in expected {
        assert!(md.lines().any(|l| l == line), "no line {line} in:\n{md}");
    }
    assert!(
        md.contains("Not complete, left out of the figure and table: `c`, `d`."),
        "{md}"
    );
    let damaged = format!(
        "- {}: line 2: 2 cells, the header has 3",
        dir.join("e/final_eval_episodes.csv").display()
    );
    assert!(
        md.lines().any(|l| l == damaged),
        "no line {damaged} in:\n{md}"
    );
    assert!(
        !md.contains("| compound | sac (trained on compound) | 1 | 2 |"),
        "{md}"
    );
    assert!(dir.join("figures/navigation2d-1200.png").is_file());
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_report_gives_runs_that_differ_in_a_setting_sections_of_their_own() {
    let dir = temp_dir("report-settings");
    fake_run(&dir, "a", "hiusac-2", None, 13, 1.0, true);
    fake_run(&dir, "b", "hiusac-2", None, 13, 3.0, true);
    fake_run(&dir, "g", "hiusac-2", None, 13, 2.0, true);
    // g differs from a and b in its discount and its seed; the seed is not a setting.
    let path = dir.join("g/config.toml");
    let mut config = hiu_config::Config::load(&path).unwrap();
    config.sac.gamma = 0.995;
    config.run.seed += 1;
    fs::write(&path, config.to_toml()).unwrap();
    let md = report(&dir, &dir.join("report.md"));
    let expected = [
        "## navigation2d (1200 env steps), setting 1: sac.gamma = 0.99",
        "| compound | hiusac-2 | 2 | 15.00 ± 10.61 | – | 0.70 ± 0.00 | – |",
        "| `a` | complete | 1200 | 18.0 | **no commit** |",
        "## navigation2d (1200 env steps), setting 2: sac.gamma = 0.995",
        "| compound | hiusac-2 | 1 | 15.00 (n = 1) | – | 0.70 (n = 1) | – |",
        "| `g` | complete | 1200 | 18.0 | **no commit** |",
    ];
    let mut lines = md.lines();
    for line in expected {
        assert!(
            lines.any(|l| l == line),
            "no line {line} in order in:\n{md}"
        );
    }
    for n in [1, 2] {
        assert!(dir
            .join(format!("figures/navigation2d-1200-setting-{n}.png"))
            .is_file());
    }
    assert!(!dir.join("figures/navigation2d-1200.png").exists());
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_committed_report_is_what_hiu_report_writes_from_the_committed_runs() {
    // Run from the workspace root, as docs/reproduction/README.md gives the command.
    let dir = temp_dir("committed-report");
    fs::create_dir_all(&dir).unwrap();
    let written = report(Path::new("results/reproduction"), &dir.join("report.md"));
    let committed =
        fs::read_to_string(workspace_root().join("docs/reproduction/report.md")).unwrap();
    assert!(
        written == committed,
        "docs/reproduction/report.md is stale: regenerate it with `hiu report \
         results/reproduction --out docs/reproduction/report.md`"
    );
    fs::remove_dir_all(&dir).unwrap();
}
