//! `[reuse]`: a run that starts from another run's composable policies, their critics and
//! temperatures, frozen or fine-tuned, learns only its own compound task's parts when frozen,
//! records its source, and refuses a source that does not fit in one line, before it makes a
//! run folder.

#[allow(dead_code)]
mod common;

use std::fs;
use std::path::Path;

use common::{hiu, hiu_ok, temp_dir, workspace_root};
use hiu_algo::qnet::QNet;
use hiu_algo::reuse::{AgentNets, ComposablePrefix};
use hiu_algo::tasks::nets_of;
use hiu_algo::{Batch, HiuSac};
use hiu_config::Config;
use hiu_config::Hyper;
use hiu_run::saved::newest_checkpoint_nets;
use hiu_shared::policy::{Composition, PolicyNet};
use hiu_shared::Rng;

/// configs/`file` at 3 iterations of 100 env steps on one learner thread, with `edits`
/// (pairs of text and replacement) and `extra` appended, written to `dir/name.toml`.
fn config(dir: &Path, name: &str, file: &str, edits: &[(&str, &str)], extra: &str) -> String {
    let mut text = fs::read_to_string(workspace_root().join("configs").join(file)).unwrap();
    let common_edits = [
        ("iterations = 100", "iterations = 3"),
        ("learner_threads = 2", "learner_threads = 1"),
        ("random_steps = 1000", "random_steps = 100"),
        ("final_episodes = 100", "final_episodes = 2"),
    ];
    for (from, to) in common_edits.iter().chain(edits) {
        assert!(text.contains(from), "{file} has no {from}");
        text = text.replace(from, to);
    }
    text.push_str(extra);
    fs::create_dir_all(dir).unwrap();
    let path = dir.join(format!("{name}.toml"));
    fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

fn train(config: &str, run_dir: &Path) {
    let run = run_dir.to_str().unwrap();
    hiu_ok(&[
        "train",
        "--quiet",
        "--actors",
        "0",
        "--config",
        config,
        "--run-dir",
        run,
    ]);
}

/// The run's config and the nets of its newest checkpoint.
fn nets(run_dir: &Path) -> (Config, AgentNets) {
    let config = Config::load(&run_dir.join("config.toml")).unwrap();
    let (_, policy, _) = nets_of(&config).unwrap();
    let q = QNet::for_policy(&policy);
    (
        config,
        newest_checkpoint_nets(run_dir, &policy, &q).unwrap().1,
    )
}

/// Whether `a` and `b` are equal, else where they first differ (not thousands of numbers).
fn same(a: &[f32], b: &[f32], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    if let Some(i) = (0..a.len()).find(|&i| a[i].to_bits() != b[i].to_bits()) {
        panic!(
            "{what}: differs at {i} of {}: {} against {}",
            a.len(),
            a[i],
            b[i]
        );
    }
}

fn prefix_of(config: &Config) -> ComposablePrefix {
    let (_, policy, _) = nets_of(config).unwrap();
    ComposablePrefix::of(&policy, &QNet::for_policy(&policy)).unwrap()
}

/// A trained navigation2d-4 source at the corner (-2, -2), and the folder it lies in.
fn source(name: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let dir = temp_dir(name);
    let source = config(&dir, "source", "nav2d_4.toml", &[], "");
    train(&source, &dir.join("source"));
    (dir.clone(), dir.join("source"))
}

#[test]
fn a_frozen_reuse_trains_only_the_new_compound_task_and_records_its_source() {
    let (dir, source_dir) = source("reuse-frozen");
    let corner = [("compound_goal = [-2.0, -2.0]", "compound_goal = [2.0, 2.0]")];
    let reuse = config(
        &dir,
        "reuse",
        "nav2d_4.toml",
        &corner,
        "\n[reuse]\nfrom = \"source\"\n",
    );
    let run = dir.join("frozen");
    train(&reuse, &run);

    let (source_config, before) = nets(&source_dir);
    let (config, after) = nets(&run);
    let p = prefix_of(&config);
    assert_eq!(p, prefix_of(&source_config));
    assert_eq!(p.log_alpha, 4);
    // The composable parts are the source's, bit for bit, after 300 gradient steps.
    same(
        &after.policy[..p.policy],
        &before.policy[..p.policy],
        "policy",
    );
    for i in 0..2 {
        same(&after.q[i][..p.q], &before.q[i][..p.q], "Q");
        same(
            &after.q_target[i][..p.q],
            &before.q_target[i][..p.q],
            "target Q",
        );
    }
    same(&after.log_alpha[..4], &before.log_alpha[..4], "log alpha");
    // The compound task's parts trained: away from both their fresh draw and the source's.
    let (_, policy, _) = nets_of(&config).unwrap();
    let fresh = HiuSac::<f32>::new(policy, 64, config.sac.clone(), &mut Rng::new(610));
    assert!(
        after.policy[p.policy..] != fresh.policy_params[p.policy..],
        "unchanged: {}",
        stringify!(after.policy[p.policy..])
    );
    assert!(
        after.policy[p.policy..] != before.policy[p.policy..],
        "unchanged: {}",
        stringify!(after.policy[p.policy..])
    );
    assert!(
        after.q[0][p.q..] != fresh.q_params[0][p.q..],
        "unchanged: {}",
        stringify!(after.q[0][p.q..])
    );
    assert_ne!(after.log_alpha[4], 0.0);

    let reuse = config.reuse.expect("config.toml records [reuse]");
    assert!(
        reuse.from.is_absolute() && reuse.from.ends_with("source"),
        "{reuse:?}"
    );
    assert!(reuse.freeze);
    let checkpoint = reuse.checkpoint.expect("and the checkpoint");
    assert!(
        checkpoint.starts_with(source_dir.join("checkpoints")),
        "{checkpoint:?}"
    );
    let log = fs::read_to_string(run.join("train.log")).unwrap();
    let line = format!("from {} (frozen)", checkpoint.display());
    assert!(log.contains(&line), "{log}");

    // Resumed (from its own checkpoint, the source untouched), it stays frozen.
    let dir = run.to_str().unwrap();
    hiu_ok(&["train", "--quiet", "--resume", dir, "--steps", "500"]);
    let (_, resumed) = nets(&run);
    same(
        &resumed.policy[..p.policy],
        &before.policy[..p.policy],
        "resumed policy",
    );
    same(&resumed.q[1][..p.q], &before.q[1][..p.q], "resumed Q2");
    assert!(
        resumed.policy[p.policy..] != after.policy[p.policy..],
        "no training after resume"
    );
}

#[test]
fn a_fine_tuned_reuse_starts_from_the_source_and_moves_it() {
    let (dir, source_dir) = source("reuse-fine");
    let reuse = config(
        &dir,
        "reuse",
        "nav2d_4.toml",
        &[(
            "compound_goal = [-2.0, -2.0]",
            "compound_goal = [2.0, -2.0]",
        )],
        &format!(
            "\n[reuse]\nfrom = \"{}\"\nfreeze = false\n",
            source_dir.display()
        ),
    );
    let run = dir.join("fine");
    train(&reuse, &run);
    let (_, before) = nets(&source_dir);
    let (config, after) = nets(&run);
    let p = prefix_of(&config);
    assert!(
        after.policy[..p.policy] != before.policy[..p.policy],
        "not fine-tuned"
    );
    // Fine-tuned from the source, not from a fresh draw: 300 Adam steps of at most ~3e-4
    // each leave every parameter within 0.1 of where it started.
    let moved = after.policy[..p.policy]
        .iter()
        .zip(&before.policy[..p.policy])
        .map(|(a, b)| (a - b).abs())
        .fold(0f32, f32::max);
    assert!(moved < 0.1, "largest move {moved}");
    assert!(!config.reuse.unwrap().freeze);
}

#[test]
fn a_source_that_does_not_fit_is_refused_in_one_line_before_a_run_folder_exists() {
    let (dir, _) = source("reuse-refused");
    let two = config(&dir, "two", "nav2d.toml", &[], "");
    train(&two, &dir.join("two"));
    let sac = config(
        &dir,
        "sac",
        "nav2d_4.toml",
        &[("algo = \"hiusac-2\"", "algo = \"sac\"")],
        "",
    );
    train(&sac, &dir.join("sac"));
    let cases = [
        (
            "two",
            "hidden = 64",
            "its env is navigation2d, this run's navigation2d-4",
        ),
        (
            "sac",
            "hidden = 64",
            "a SAC run, which has no composable policies",
        ),
        (
            "source",
            "hidden = 32",
            "its network.hidden is 64, this run's 32",
        ),
        ("nowhere", "hidden = 64", "cannot read config"),
    ];
    for (i, (from, hidden, why)) in cases.into_iter().enumerate() {
        let name = format!("refused-{i}");
        let extra = format!("\n[reuse]\nfrom = \"{from}\"\n");
        let path = config(
            &dir,
            &name,
            "nav2d_4.toml",
            &[("hidden = 64", hidden)],
            &extra,
        );
        let run = dir.join(&name);
        let out = hiu(&[
            "train",
            "--actors",
            "0",
            "--config",
            &path,
            "--run-dir",
            run.to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
        let from = dir.join(from);
        let expected = format!("error: reuse.from = \"{}\": ", from.display());
        assert!(
            stderr.starts_with(&expected) && stderr.contains(why),
            "{stderr}"
        );
        assert!(!run.exists(), "{name}: a run folder was made");
    }
    // A SAC run has nothing to put composable policies into: refused by the config itself.
    let extra = "\n[reuse]\nfrom = \"source\"\n";
    let sac_reuse = config(
        &dir,
        "sac-reuse",
        "nav2d_4.toml",
        &[("algo = \"hiusac-2\"", "algo = \"sac\"")],
        extra,
    );
    let run = dir.join("sac-reuse");
    let args = [
        "train",
        "--actors",
        "0",
        "--config",
        &sac_reuse,
        "--run-dir",
        run.to_str().unwrap(),
    ];
    let out = hiu(&args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("[reuse] with run.algo = \"sac\""),
        "{stderr}"
    );
    assert!(!run.exists());
}

/// The step itself, without a run: a frozen agent's composable prefixes do not move under
/// updates, and everything after them does.
#[test]
fn freezing_leaves_exactly_the_composable_prefixes_unchanged() {
    let policy = PolicyNet::new(3, 2, 16, 4, Some(Composition::Product)).unwrap();
    let mut agent = HiuSac::<f32>::new(policy, 32, Hyper::default(), &mut Rng::new(7));
    let start = (
        agent.policy_params.clone(),
        agent.q_params.clone(),
        agent.q_target.clone(),
    );
    let alphas = agent.log_alpha.clone();
    agent.freeze_composable();
    let mut rng = Rng::new(8);
    let mut batch = Batch::<f32>::new(32, 3, 2, agent.n_tasks());
    for _ in 0..20 {
        batch.fill_random(&mut rng, 0.1);
        agent.update(&batch);
    }
    let p = ComposablePrefix::of(&agent.policy, &agent.q).unwrap();
    same(
        &agent.policy_params[..p.policy],
        &start.0[..p.policy],
        "policy",
    );
    assert!(agent.policy_params[p.policy..] != start.0[p.policy..]);
    for i in 0..2 {
        same(&agent.q_params[i][..p.q], &start.1[i][..p.q], "Q");
        assert!(agent.q_params[i][p.q..] != start.1[i][p.q..]);
        same(&agent.q_target[i][..p.q], &start.2[i][..p.q], "target Q");
        assert!(agent.q_target[i][p.q..] != start.2[i][p.q..]);
    }
    same(&agent.log_alpha[..4], &alphas[..4], "log alpha");
    assert_ne!(agent.log_alpha[4], alphas[4]);
}

/// The mean of a run's compound returns after iteration 0 (its final return at 3 iterations).
fn final_compound(run_dir: &Path) -> f64 {
    let csv = fs::read_to_string(run_dir.join("progress.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let column = header.iter().position(|&c| c == "return_compound").unwrap();
    let values: Vec<f64> = (csv.lines().skip(2))
        .map(|l| l.split(',').nth(column).unwrap().parse().unwrap())
        .collect();
    values.iter().sum::<f64>() / values.len() as f64
}

#[test]
fn the_report_sets_a_reuse_against_training_the_same_corner_from_scratch() {
    let (dir, _) = source("reuse-report");
    let corner = [("compound_goal = [-2.0, -2.0]", "compound_goal = [2.0, 2.0]")];
    let scratch = config(&dir, "scratch", "nav2d_4.toml", &corner, "");
    train(&scratch, &dir.join("scratch"));
    let frozen = "\n[reuse]\nfrom = \"source\"\n";
    let frozen = config(&dir, "frozen", "nav2d_4.toml", &corner, frozen);
    train(&frozen, &dir.join("frozen"));
    let runs = dir.join("runs");
    fs::create_dir_all(&runs).unwrap();
    for run in ["source", "scratch", "frozen"] {
        fs::rename(dir.join(run), runs.join(run)).unwrap();
    }
    let out = dir.join("report/report.md");
    hiu_ok(&[
        "report",
        runs.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let report = fs::read_to_string(&out).unwrap();
    let rows: Vec<&str> = report
        .lines()
        .filter(|l| l.starts_with("| goal "))
        .collect();
    let row = |goal: &str, start: &str, run: &str| {
        let final_return = format!("{:.2} (n = 1)", final_compound(&runs.join(run)));
        let prefix = format!("| goal {goal} | {start} | 1 | {final_return} | ");
        assert!(
            rows.iter().any(|r| r.starts_with(&prefix)),
            "{prefix}\n{rows:#?}"
        );
    };
    row("[-2.0, -2.0]", "from scratch", "source");
    row("[2.0, 2.0]", "from scratch", "scratch");
    row("[2.0, 2.0]", "reused, frozen", "frozen");
    assert_eq!(rows.len(), 3, "{rows:#?}");
    assert!(report.contains("## navigation2d-4 (300 env steps): reuse"));
}
