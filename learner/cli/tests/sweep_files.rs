//! Sweep files: a malformed one is refused whole, in one line, before any run; the run folders
//! of an external env's grid have no colon.

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::sweeps;

use std::fs;

use common::{temp_dir, workspace_root};
use sweeps::{sweep, sweep_file};

#[test]
fn a_malformed_sweep_file_is_refused_whole_before_any_run() {
    let dir = temp_dir("sweep-bad");
    let cases = [
        (
            "methods = [\"hiusac-1\"]\nseeds = [1]\nseed = 3\n",
            "seed: unknown key (allowed: configs, methods",
        ),
        (
            "methods = [\"hiusac-1\", \"ppo\"]\nseeds = [1]\n",
            "methods[1] = \"ppo\"",
        ),
        (
            "methods = [\"hiusac-1\", \"sac:z\"]\nseeds = [1]\n",
            "sac:z",
        ),
        (
            "methods = [\"hiusac-2\"]\nseeds = \"1\"\n",
            "seeds: must be a non-empty list",
        ),
        (
            "methods = [\"hiusac-2\"]\nseeds = [1]\nsteps = 150\n",
            "steps = 150: must be a positive multiple",
        ),
        (
            "methods = [\"hiusac-2\"]\nseeds = [1]\nactors = -1\n",
            "actors: must be an integer >= 0",
        ),
        (
            "methods = [\"sac\"]\nseeds = [1]\nprecision = \"fp8\"\n",
            "precision: train.precision = \"fp8\": must be one of f32, bf16, auto",
        ),
        (
            "methods = [\"sac\"]\nseeds = [1]\nprecision = [\"f32\"]\n",
            "precision: must be one of f32, bf16, auto (one value for every run)",
        ),
        (
            "methods = \"sac\"\nseeds = [1]\n",
            "methods: must be a non-empty list of strings",
        ),
        (
            "configs = [\"nope.toml\"]\nmethods = [\"sac\"]\nseeds = [1]\n",
            "configs[0] = \"nope.toml\": cannot read config",
        ),
        (
            "methods = [\"sac\"]\nseeds = [1, 2\n",
            "line 4: invalid array",
        ),
        (
            "[[grid]]\nCONFIGS\nmethods = [\"sac\"]\nseeds = [1]\n[[grid]]\nCONFIGS\nmethod = 1\n",
            "grid[1].method: unknown key",
        ),
        (
            "seeds = [1]\n[[grid]]\nmethods = [\"sac\"]\n",
            "configs: unknown key beside [[grid]]",
        ),
    ];
    for (body, expected) in cases {
        let file = sweep_file(&dir, body);
        let out = dir.join("runs");
        let result = sweep(&file, &out);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{body}: {stderr}");
        assert!(
            stderr.contains(expected),
            "{body}: expected '{expected}' in {stderr}"
        );
        assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
        assert!(!out.exists(), "{body}: {} was created", out.display());
    }
    fs::remove_dir_all(&dir).unwrap();
}

/// An external env's id holds a `:` (`gymnasium:Reacher-v5`): its run folders name it with a
/// `-` instead, which scp and every shell take as it is.
#[test]
fn run_folders_of_an_external_env_have_no_colon() {
    let dir = temp_dir("sweep-colon");
    fs::create_dir_all(&dir).unwrap();
    let file = dir.join("gym.toml");
    let config = workspace_root().join("configs/gym_reacher.toml");
    fs::write(
        &file,
        format!(
            "configs = [{:?}]\nmethods = [\"hiusac-2\", \"sac\"]\nseeds = [1]\nactors = 2\n",
            config.display().to_string()
        ),
    )
    .unwrap();
    let runs = hiu_report::sweep::load_grid(&file).unwrap();
    let names: Vec<&str> = runs.iter().map(|r| r.name.as_str()).collect();
    assert!(
        names.contains(&"gymnasium-Reacher-v5-hiusac-2-s1"),
        "{names:?}"
    );
    assert!(names.iter().all(|n| !n.contains(':')), "{names:?}");
    fs::remove_dir_all(&dir).unwrap();
}

/// `precision` sets train.precision of every run, whatever its env config pins, and does not
/// name the run folders.
#[test]
fn a_sweeps_precision_overrides_every_runs_config() {
    let dir = temp_dir("sweep-precision");
    let file = sweep_file(
        &dir,
        "methods = [\"hiusac-2\", \"sac\"]\nseeds = [1]\nprecision = \"f32\"\n",
    );
    let runs = hiu_report::sweep::load_grid(&file).unwrap();
    assert_eq!(runs.len(), 4, "hiusac-2 and sac on x, y and compound");
    for run in &runs {
        assert_eq!(
            run.config.train.precision,
            hiu_config::Precision::F32,
            "{}",
            run.name
        );
        assert!(!run.name.contains("f32"), "{}", run.name);
    }
    fs::remove_dir_all(&dir).unwrap();
}

/// `--only` keeps the runs whose folder name starts with one of its prefixes, in grid order;
/// a prefix no run has is refused, naming the runs there are.
#[test]
fn only_selects_runs_by_the_start_of_their_folder_name() {
    let dir = temp_dir("sweep-only");
    let file = sweep_file(&dir, "methods = [\"hiusac-2\", \"sac\"]\nseeds = [1, 2]\n");
    let runs = || hiu_report::sweep::load_grid(&file).unwrap();
    let only = |prefixes: &[&str]| {
        let prefixes: Vec<String> = prefixes.iter().map(|p| p.to_string()).collect();
        hiu_report::sweep::select(runs(), &prefixes)
    };
    let names = |prefixes: &[&str]| -> Vec<String> {
        only(prefixes)
            .unwrap()
            .into_iter()
            .map(|r| r.name)
            .collect()
    };
    assert_eq!(
        names(&[]).len(),
        8,
        "hiusac-2 and sac on x, y, compound, 2 seeds"
    );
    assert_eq!(
        names(&["navigation2d-sac-x", "navigation2d-hiusac-2-s2"]),
        [
            "navigation2d-hiusac-2-s2",
            "navigation2d-sac-x-s1",
            "navigation2d-sac-x-s2"
        ]
    );
    let refused = only(&["navigation2d-sac", "pusher"]).unwrap_err().0;
    assert!(
        refused.starts_with(
            "--only pusher: no run's folder name starts so (runs: navigation2d-hiusac-2-s1,"
        ),
        "{refused}"
    );
    fs::remove_dir_all(&dir).unwrap();
}
