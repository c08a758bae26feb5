//! `hiu`: the command line of the HIU-SAC system.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use hiu_actor::{rollout, Driver};
use hiu_learner::config::{Algo, Config, ConfigError, Precision};
use hiu_learner::curves::plot_learning_curves;
use hiu_learner::distributed::{clean_leftovers, run_actor, ActorCommand};
use hiu_learner::picture::draw_rollout;
use hiu_learner::policy_file::{load_policy, POLICY_FILE};
use hiu_learner::q_contours::plot_run_q_contours;
use hiu_learner::qnet::QNet;
use hiu_learner::report::write_report;
use hiu_learner::session::checkpoint_nets;
use hiu_learner::sweep::run_sweep;
use hiu_learner::train::{
    build_policy, eval_spec, evaluate_tasks, resume, train, Display, TrainError,
};
use hiu_shared::Rng;

#[derive(Parser)]
#[command(
    name = "hiu",
    version,
    about = "Hierarchical Intentional-Unintentional Soft Actor-Critic"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Args)]
struct TrainArgs {
    /// The experiment's TOML config (see configs/).
    #[arg(long, required_unless_present = "resume")]
    config: Option<PathBuf>,
    /// Continue the run in RUN_DIR from its newest intact checkpoint (with its own config,
    /// in its own mode: actor processes start new episodes).
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["config", "algo", "task", "seed", "run_dir", "steps", "actors", "utd", "precision"])]
    resume: Option<PathBuf>,
    /// Overrides run.algo of the config.
    #[arg(long, value_enum)]
    algo: Option<Algo>,
    /// SAC only: the env task to learn, by name or index (default: the compound task).
    #[arg(long)]
    task: Option<String>,
    /// Overrides run.seed of the config.
    #[arg(long)]
    seed: Option<u64>,
    /// Where results go (default: runs/ENV-ALGO-sSEED-TIMESTAMP).
    #[arg(long)]
    run_dir: Option<PathBuf>,
    /// Total env steps; a multiple of train.steps_per_iteration (overrides train.iterations).
    #[arg(long)]
    steps: Option<usize>,
    /// Actor processes (overrides actors.count, default 2); 0 steps the env in this process.
    #[arg(long)]
    actors: Option<usize>,
    /// Gradient steps per inserted transition (overrides actors.utd); 0: free-running.
    #[arg(long)]
    utd: Option<f64>,
    /// The learner's matrix products (overrides train.precision): f32, bf16, or auto (bf16
    /// where the CPU has a bf16 kernel).
    #[arg(long, value_enum)]
    precision: Option<Precision>,
    /// Do not restart crashed actors (sets actors.max_restarts = 0).
    #[arg(long)]
    no_respawn: bool,
    /// Print nothing; the run's train.log still records everything.
    #[arg(long)]
    quiet: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Train a policy: the learner here, the env steps in actor processes (--actors 0: in this
    /// process, one env step then one gradient step, deterministic).
    Train(TrainArgs),
    /// Attach one more actor process to a running training (start and stop it at any time).
    Actor {
        /// The running training's folder.
        #[arg(long = "run")]
        run_dir: PathBuf,
        /// An env other than the run's (its batches are rejected if the specs differ).
        #[arg(long)]
        env: Option<String>,
        /// The env and exploration seed (default: from the clock and the pid).
        #[arg(long)]
        seed: Option<u64>,
        /// The actor's slot in the learner's counters (default: 1000 + pid % 1000).
        #[arg(long)]
        id: Option<u32>,
    },
    /// Remove the shared-memory files of runs whose processes are all gone (what a killed
    /// learner leaves in /dev/shm); runs with a live process are left alone.
    Clean,
    /// Evaluate a trained run's policies (docs/evaluation.md) and print a table.
    Eval {
        /// The run folder (holds config.toml and policy.safetensors).
        run_dir: PathBuf,
        /// Rollouts per task (default: the config's eval.episodes).
        #[arg(long)]
        episodes: Option<usize>,
        /// Policy weights to evaluate instead of RUN_DIR/policy.safetensors: a policy file or
        /// a checkpoint folder (RUN_DIR/checkpoints/iter-...).
        #[arg(long)]
        checkpoint: Option<PathBuf>,
    },
    /// Draw learning curves (mean and 80% band over runs, per method) of one or more runs,
    /// and each Navigation2D run's Q contours into RUN_DIR/plots/q_contours.png.
    Plot {
        /// Run folders; runs of the same algorithm are combined as seeds.
        #[arg(required = true)]
        run_dirs: Vec<PathBuf>,
        /// The PNG to write (default: RUN_DIR/plots/learning_curves.png for one run,
        /// learning_curves.png here for several).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run an experiment grid (env configs x methods x seeds x overrides), each run a child
    /// `hiu train` in its own folder; again, it skips finished runs and resumes interrupted ones.
    Sweep {
        /// The sweep file (see configs/sweeps/).
        file: PathBuf,
        /// Runs at a time (default: the cores over each run's learner threads and actors).
        #[arg(long)]
        jobs: Option<usize>,
        /// Where the run folders go (default: runs/sweeps/FILE_STEM).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Write the learning-curve figures and the table of final returns of a sweep's runs.
    Report {
        /// The folder holding the run folders (a sweep's --out).
        dir: PathBuf,
        /// The markdown file (default: DIR/report.md); figures go into figures/ beside it.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Record one episode: per-step joints, end effector, object, goal and rewards as CSV,
    /// and optionally a picture from above.
    Rollout {
        /// The experiment's TOML config (env and evaluation horizon).
        #[arg(long)]
        config: PathBuf,
        /// A finished run whose compound policy acts (deterministically); random actions if absent.
        #[arg(long)]
        policy: Option<PathBuf>,
        /// The episode's env seed (and the random actions' seed).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long)]
        out: PathBuf,
        /// Also draw the episode from above into this PNG.
        #[arg(long)]
        png: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => {
            // --help and --version.
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("{}", one_line(&e.render().to_string()));
            return ExitCode::from(2);
        }
    };
    match cli.command {
        Command::Report { dir, out } => {
            let out = out.unwrap_or_else(|| dir.join("report.md"));
            match write_report(&dir, &out) {
                Ok(()) => {
                    println!("{}", out.display());
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(1)
                }
            }
        }
        Command::Sweep { file, jobs, out } => match run_sweep(&file, out.as_deref(), jobs) {
            Ok(summary) => {
                println!("{summary}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(e.exit_code())
            }
        },
        Command::Clean => {
            let lines = clean_leftovers();
            if lines.is_empty() {
                println!("no leftovers of hiu runs");
            }
            for line in lines {
                println!("{line}");
            }
            ExitCode::SUCCESS
        }
        Command::Plot { run_dirs, out } => {
            let out = out.unwrap_or_else(|| match run_dirs.as_slice() {
                [one] => one.join("plots").join("learning_curves.png"),
                _ => PathBuf::from("learning_curves.png"),
            });
            let contours = || -> Result<Vec<PathBuf>, String> {
                let drawn = run_dirs.iter().map(|run| plot_run_q_contours(run));
                Ok(drawn
                    .collect::<Result<Vec<_>, _>>()?
                    .into_iter()
                    .flatten()
                    .collect())
            };
            match plot_learning_curves(&run_dirs, &out).and_then(|()| contours()) {
                Ok(contours) => {
                    println!("{}", out.display());
                    for path in contours {
                        println!("{}", path.display());
                    }
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(1)
                }
            }
        }
        Command::Eval {
            run_dir,
            episodes,
            checkpoint,
        } => match evaluate_run(&run_dir, episodes, checkpoint.as_deref()) {
            Ok(table) => {
                print!("{table}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(1)
            }
        },
        Command::Rollout {
            config,
            policy,
            seed,
            out,
            png,
        } => match record(&config, policy.as_deref(), seed, &out, png.as_deref()) {
            Ok(summary) => {
                println!("{summary}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(1)
            }
        },
        Command::Actor {
            run_dir,
            env,
            seed,
            id,
        } => {
            let command = ActorCommand {
                run_dir,
                env,
                seed,
                id,
            };
            match run_actor(&command) {
                Ok(_) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(1)
                }
            }
        }
        Command::Train(args) => {
            let quiet = args.quiet;
            let display = Display::for_stdout(quiet);
            let result = match &args.resume {
                Some(run_dir) => resume(run_dir, display),
                None => resolve(&args)
                    .map_err(TrainError::Config)
                    .and_then(|config| {
                        let run_dir = args
                            .run_dir
                            .clone()
                            .unwrap_or_else(|| default_run_dir(&config));
                        train(&config, &run_dir, display)
                    }),
            };
            match result {
                Ok(outcome) => {
                    if quiet {
                        println!("{}", outcome.run_dir.display());
                    }
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(match e {
                        TrainError::Config(_) => 2,
                        TrainError::Io(_) => 1,
                    })
                }
            }
        }
    }
}

/// `hiu eval`: every task's evaluation as a table.
fn evaluate_run(
    run: &Path,
    episodes: Option<usize>,
    checkpoint: Option<&Path>,
) -> Result<String, String> {
    let config = Config::load(&run.join("config.toml")).map_err(|e| e.to_string())?;
    let episodes = episodes.unwrap_or(config.eval.episodes);
    if episodes == 0 {
        return Err("--episodes 0: must be at least 1".into());
    }
    let mut env = config
        .env
        .make(Some(config.eval.horizon))
        .map_err(|e| e.to_string())?;
    let spec = env.spec().clone();
    let (policy, tasks) = build_policy(&config, &spec).map_err(|e| e.to_string())?;
    let weights = checkpoint.map_or_else(|| run.join(POLICY_FILE), Path::to_path_buf);
    let params = if weights.is_dir() {
        let q = QNet::new(
            policy.obs_dim,
            policy.action_dim,
            policy.hidden,
            policy.n_tasks(),
        );
        checkpoint_nets(&weights, &policy, &q)?.0
    } else {
        load_policy(&weights, &policy)?
    };
    let results = evaluate_tasks(
        env.as_mut(),
        &policy,
        &params,
        &tasks,
        &eval_spec(&config, episodes),
    );
    let optional = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{:.1}%", 100.0 * x));
    let mut table = format!(
        "{} on {}, seed {}, {}\n\n| task | policy | mean return | std | success | capture | episodes |\n|---|---|---|---|---|---|---|\n",
        config.run.algo.name(),
        spec.id,
        config.run.seed,
        weights.display()
    );
    // Compound first, as in progress.csv.
    let order = std::iter::once(spec.compound_index()).chain(0..spec.compound_index());
    for column in order {
        let learner_task = tasks.columns.iter().position(|&c| c == column);
        let who = match learner_task {
            Some(_) if column == spec.compound_index() && policy.composition.is_some() => {
                "compound".to_string()
            }
            Some(_) if policy.composition.is_some() => format!("composable {column}"),
            Some(_) => "sac".to_string(),
            None => format!("sac (trained on {})", spec.task_names[tasks.columns[0]]),
        };
        let r = &results[column];
        table.push_str(&format!(
            "| {} | {who} | {:.3} | {:.3} | {} | {} | {} |\n",
            spec.task_names[column],
            r.mean,
            r.std,
            optional(r.success),
            optional(r.capture),
            r.episodes
        ));
    }
    table.push_str(
        "\nsuccess: the fraction of episodes that end at the env's success measure; capture: the \
         fraction of steps with the sparse-reward gate open (docs/environments.md); - where the env \
         defines none.\n",
    );
    Ok(table)
}

/// `hiu rollout`: one episode to CSV (and PNG); returns what was written.
fn record(
    config: &Path,
    run: Option<&Path>,
    seed: u64,
    out: &Path,
    png: Option<&Path>,
) -> Result<String, String> {
    let config = Config::load(config).map_err(|e| e.to_string())?;
    let mut env = config
        .env
        .make(Some(config.eval.horizon))
        .map_err(|e| e.to_string())?;
    let spec = env.spec().clone();
    let loaded = match run {
        Some(run) => {
            let run_config = Config::load(&run.join("config.toml")).map_err(|e| e.to_string())?;
            if run_config.env.name != config.env.name {
                return Err(format!(
                    "{} trained on {}, the config is for {}",
                    run.display(),
                    run_config.env.name,
                    config.env.name
                ));
            }
            let (policy, _) = build_policy(&run_config, &spec).map_err(|e| e.to_string())?;
            let params = load_policy(&run.join(POLICY_FILE), &policy)?;
            Some((policy, params))
        }
        None => None,
    };
    let driver = match &loaded {
        Some((policy, params)) => Driver::Policy {
            policy,
            params,
            task: policy.behaviour_task(),
        },
        None => Driver::Random(Rng::new(seed)),
    };
    let stop = (!config.eval.ignore_done).then_some(spec.compound_index());
    let (steps, last) = rollout(env.as_mut(), driver, seed, config.eval.horizon, stop);

    let mut csv = String::new();
    let first = steps.first().map(|s| &s.before).unwrap_or(&last);
    let mut header = vec!["step".to_string()];
    header.extend((0..first.joints.len()).map(|i| format!("q_{i}")));
    header.extend(
        [
            "effector_x",
            "effector_y",
            "object_x",
            "object_y",
            "goal_x",
            "goal_y",
        ]
        .map(String::from),
    );
    header.extend((0..spec.action_dim()).map(|i| format!("action_{i}")));
    header.extend(spec.task_names.iter().map(|t| format!("reward_{t}")));
    header.push("done_compound".into());
    csv.push_str(&header.join(","));
    csv.push('\n');
    let pair = |p: Option<[f64; 2]>| {
        p.map_or([String::new(), String::new()], |p| {
            [p[0].to_string(), p[1].to_string()]
        })
    };
    for (t, step) in steps.iter().enumerate() {
        let s = &step.before;
        let mut cells = vec![t.to_string()];
        cells.extend(s.joints.iter().map(|q| q.to_string()));
        cells.extend(pair(s.arm.last().copied()));
        cells.extend(pair(s.object));
        cells.extend(pair(s.goal));
        cells.extend(step.action.iter().map(|a| a.to_string()));
        cells.extend(step.reward.iter().map(|r| r.to_string()));
        cells.push((step.done[spec.compound_index()] as u8).to_string());
        csv.push_str(&cells.join(","));
        csv.push('\n');
    }
    std::fs::write(out, csv).map_err(|e| format!("cannot write {}: {e}", out.display()))?;
    if let Some(png) = png {
        draw_rollout(png, &steps, &last)?;
    }
    let total: f64 = steps
        .iter()
        .map(|s| s.reward[spec.compound_index()] as f64)
        .sum();
    let who = if loaded.is_some() {
        "compound policy"
    } else {
        "random actions"
    };
    Ok(format!(
        "{} steps of {} ({who}), compound return {total:.2}: {}",
        steps.len(),
        spec.id,
        out.display()
    ))
}

/// clap's multi-line usage error as one line: what was wrong and what is allowed.
fn one_line(rendered: &str) -> String {
    rendered
        .lines()
        .map(str::trim)
        .filter(|l| {
            !l.is_empty() && !l.starts_with("For more information") && !l.starts_with("Usage:")
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// The config file with the command line's overrides applied, checked.
fn resolve(args: &TrainArgs) -> Result<Config, ConfigError> {
    let path = args
        .config
        .as_ref()
        .expect("clap requires --config without --resume");
    let mut config = Config::load(path)?;
    if let Some(algo) = args.algo {
        config.run.algo = algo;
        if algo != Algo::Sac {
            config.run.task = None;
        }
    }
    if let Some(task) = args.task.clone() {
        if config.run.algo != Algo::Sac {
            return Err(ConfigError(format!(
                "--task {task}: only --algo sac trains on a single task; {} trains all of them",
                config.run.algo.name()
            )));
        }
        config.run.task = Some(task);
    }
    if let Some(seed) = args.seed {
        config.run.seed = seed;
    }
    if let Some(actors) = args.actors {
        config.actors.count = actors;
    }
    if let Some(precision) = args.precision {
        config.train.precision = precision;
    }
    if let Some(utd) = args.utd {
        config.actors.utd = utd;
    }
    if args.no_respawn {
        config.actors.max_restarts = 0;
    }
    if let Some(steps) = args.steps {
        let per = config.train.steps_per_iteration;
        if steps == 0 || steps % per != 0 {
            return Err(ConfigError(format!(
                "--steps {steps}: must be a positive multiple of train.steps_per_iteration ({per})"
            )));
        }
        config.train.iterations = steps / per;
    }
    config.validate()?;
    Ok(config)
}

fn default_run_dir(config: &Config) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    PathBuf::from("runs").join(format!(
        "{}-{}-s{}-{}",
        config.env.name,
        config.run.algo.name(),
        config.run.seed,
        utc_timestamp(secs)
    ))
}

/// `YYYYmmdd-HHMMSS` in UTC (civil-from-days, H. Hinnant), to avoid a date crate for one name.
fn utc_timestamp(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1_460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + (month <= 2) as i64;
    format!(
        "{year:04}{month:02}{day:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}
