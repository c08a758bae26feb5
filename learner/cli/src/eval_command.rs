//! `hiu eval`: a run's policy (or one of its checkpoints) over N episodes per task, as a table;
//! an external env's by the run's evaluator process.

use std::io::Write;
use std::path::PathBuf;

use hiu_algo::lanes::Lanes;
use hiu_algo::qnet::QNet;
use hiu_algo::tasks::build_policy;
use hiu_config::Config;
use hiu_run::console;
use hiu_run::distributed::{evaluate_external, Scoring};
use hiu_run::eval::{eval_spec, report_title, EvalSpec, EvaluationReport};
use hiu_run::policy_file::{load_policy, POLICY_FILE};
use hiu_run::saved::checkpoint_nets;

/// `hiu eval`'s arguments.
#[derive(clap::Args)]
pub struct EvalArgs {
    /// The run folder (holds config.toml and policy.safetensors).
    pub run_dir: PathBuf,
    /// Rollouts per task (default: the config's eval.episodes).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Policy weights to evaluate instead of RUN_DIR/policy.safetensors: a policy file or
    /// a checkpoint folder (RUN_DIR/checkpoints/iter-...).
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Act with actions drawn from each policy (the exploration training sees, seeded)
    /// instead of the deterministic tanh(mean): a diagnostic, not the protocol.
    #[arg(long)]
    pub sampled: bool,
    /// Also write one row per episode (task, seed, steps, return, success, gate-open steps,
    /// where the object ended) to this CSV.
    #[arg(long, value_name = "FILE")]
    pub episodes_csv: Option<PathBuf>,
}

/// `hiu eval`: every task's evaluation as a table.
pub fn evaluate_run(args: &EvalArgs) -> Result<String, String> {
    let run = args.run_dir.as_path();
    let config = Config::load(&run.join("config.toml")).map_err(|e| e.to_string())?;
    let episodes = args.episodes.unwrap_or(config.eval.episodes);
    if episodes == 0 {
        return Err("--episodes 0: must be at least 1".into());
    }
    if config.env.external && args.sampled {
        return Err(
            "--sampled: an external env's evaluator acts with the deterministic policy only".into(),
        );
    }
    let spec = config.env.spec().map_err(|e| e.to_string())?;
    let (policy, tasks) = build_policy(&config, &spec).map_err(|e| e.to_string())?;
    let weights = args
        .checkpoint
        .clone()
        .unwrap_or_else(|| run.join(POLICY_FILE));
    let params = if weights.is_dir() {
        let q = QNet::for_policy(&policy);
        checkpoint_nets(&weights, &policy, &q)?.policy
    } else {
        load_policy(&weights, &policy)?
    };
    let eval = EvalSpec {
        sampled: args.sampled,
        ..eval_spec(&config, episodes)
    };
    // Refused before the evaluation, not after it.
    let csv_file = args
        .episodes_csv
        .as_ref()
        .map(|path| {
            std::fs::File::create(path)
                .map(|file| (path, file))
                .map_err(|e| format!("cannot write {}: {e}", path.display()))
        })
        .transpose()?;
    let title = report_title(&config, &spec, &weights, args.sampled);
    let report = match config.env.external {
        true => {
            let scoring = Scoring {
                spec: &spec,
                eval: &eval,
                tasks: &tasks,
                policy: &policy,
            };
            let records = evaluate_external(run, &config, &scoring, &params, &mut |line| {
                console::err(line)
            })?;
            // The env cannot be stepped here: no zero-action rows.
            EvaluationReport::of_episodes(&spec, &policy, &tasks, &eval, &title, &records, None)
        }
        false => {
            // Up to two threads share the episodes, each with its own env.
            let threads = std::thread::available_parallelism().map_or(1, |n| n.get().min(2));
            let mut envs = (0..threads)
                .map(|_| config.env.make(Some(config.eval.horizon)))
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| e.to_string())?;
            let lanes = Lanes::new(threads);
            EvaluationReport::run(&mut envs, &lanes, (&policy, &params), &tasks, &eval, &title)
        }
    };
    let mut table = report.table;
    if let Some((path, mut file)) = csv_file {
        file.write_all(report.csv.as_bytes())
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        table.push_str(&format!("per-episode rows: {}\n", path.display()));
    }
    Ok(table)
}
