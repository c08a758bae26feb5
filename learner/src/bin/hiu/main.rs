//! `hiu`: the command line of the HIU-SAC system.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use hiu_learner::config::{Algo, Precision};
use hiu_learner::console;
use hiu_learner::distributed::clean_leftovers;
use hiu_learner::plots::curves::plot_learning_curves;
use hiu_learner::plots::q_contours::plot_run_q_contours;
use hiu_learner::plots::report::write_report;
use hiu_learner::run::error::TrainError;
use hiu_learner::sweep::run_sweep;
use hiu_learner::train::{resume, train, Display};

mod actor_command;
mod critic_command;
mod eval_command;
mod rollout_command;
mod train_command;

use actor_command::{run_actor, ActorCommand};
use eval_command::evaluate_run;
use hiu_learner::distributed::run_evaluator;
use rollout_command::record;
use train_command::{default_run_dir, resolve};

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
struct EvalArgs {
    /// The run folder (holds config.toml and policy.safetensors).
    run_dir: PathBuf,
    /// Rollouts per task (default: the config's eval.episodes).
    #[arg(long)]
    episodes: Option<usize>,
    /// Policy weights to evaluate instead of RUN_DIR/policy.safetensors: a policy file or
    /// a checkpoint folder (RUN_DIR/checkpoints/iter-...).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// Act with actions drawn from each policy (the exploration training sees, seeded)
    /// instead of the deterministic tanh(mean): a diagnostic, not the protocol.
    #[arg(long)]
    sampled: bool,
    /// Also write one row per episode (task, seed, steps, return, success, gate-open steps,
    /// where the object ended) to this CSV.
    #[arg(long, value_name = "FILE")]
    episodes_csv: Option<PathBuf>,
}

#[derive(clap::Args)]
struct TrainArgs {
    /// The experiment's TOML config (see configs/).
    #[arg(long, required_unless_present = "resume")]
    config: Option<PathBuf>,
    /// Continue the run in RUN_DIR from its newest intact checkpoint (with its own config,
    /// in its own mode: actor processes start new episodes); with --steps, to that length.
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["config", "algo", "task", "seed", "run_dir", "actors", "utd", "precision"])]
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
    /// Total env steps; a multiple of train.steps_per_iteration (overrides train.iterations;
    /// with --resume, the run's new length, a finished run's too, not before its newest
    /// checkpoint).
    #[arg(long)]
    steps: Option<u64>,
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
        /// The actor's slot: its training starts and its label in the learner's counters
        /// (default: the first free slot from 1000; a slot a running actor holds is refused).
        #[arg(long)]
        id: Option<u32>,
        /// Be the run's evaluator instead (an external env's run: evaluate each policy the
        /// learner sends, on this process's env, and send the scores back).
        #[arg(long)]
        evaluate: bool,
    },
    /// Remove the shared-memory files of runs whose processes are all gone (what a killed
    /// learner leaves in /dev/shm); runs with a live process are left alone.
    Clean,
    /// Evaluate a trained run's policies (docs/evaluation.md) and print a table.
    Eval(EvalArgs),
    /// What the critic makes of the replay: per task, Q1 and Q2 at the stored transitions next
    /// to the discounted return that followed them, split by the env's sparse gate.
    Critic {
        /// The run folder.
        run_dir: PathBuf,
        /// The checkpoint folder whose critic to use (default: the newest intact one).
        #[arg(long)]
        checkpoint: Option<PathBuf>,
        /// The checkpoint folder whose replay buffer to use (default: the critic's).
        #[arg(long)]
        replay: Option<PathBuf>,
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
        /// Run even though this hiu was built from uncommitted sources (its runs then record
        /// a commit marked -dirty, which does not name their code).
        #[arg(long)]
        allow_dirty: bool,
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
            console::err(&one_line(&e.render().to_string()));
            return ExitCode::from(2);
        }
    };
    match cli.command {
        Command::Report { dir, out } => {
            let out = out.unwrap_or_else(|| dir.join("report.md"));
            let written = write_report(&dir, &out).map(|()| format!("{}\n", out.display()));
            print_or_fail(written)
        }
        Command::Critic {
            run_dir,
            checkpoint,
            replay,
        } => print_or_fail(critic_command::critic(
            &run_dir,
            checkpoint.as_deref(),
            replay.as_deref(),
        )),
        Command::Sweep {
            file,
            jobs,
            out,
            allow_dirty,
        } => sweep_command(&file, out.as_deref(), jobs, allow_dirty),
        Command::Clean => clean_command(),
        Command::Plot { run_dirs, out } => print_or_fail(plot(&run_dirs, out)),
        Command::Eval(args) => print_or_fail(evaluate_run(&args)),
        Command::Rollout {
            config,
            policy,
            seed,
            out,
            png,
        } => {
            let recorded = record(&config, policy.as_deref(), seed, &out, png.as_deref());
            print_or_fail(recorded.map(|summary| format!("{summary}\n")))
        }
        Command::Actor {
            run_dir,
            env,
            evaluate: true,
            ..
        } => {
            let ran = run_evaluator(&run_dir, env.as_deref(), &mut |line| console::out(line));
            print_or_fail(ran.map(|_| String::new()).map_err(|e| e.to_string()))
        }
        Command::Actor {
            run_dir,
            env,
            seed,
            id,
            evaluate: false,
        } => {
            let command = ActorCommand {
                run_dir,
                env,
                seed,
                id,
            };
            let ran = run_actor(&command).map(|_| String::new());
            print_or_fail(ran.map_err(|e| e.to_string()))
        }
        Command::Train(args) => train_command(&args),
    }
}

/// `hiu sweep`: its summary, or its error with the sweep's exit code.
fn sweep_command(
    file: &std::path::Path,
    out: Option<&std::path::Path>,
    jobs: Option<usize>,
    allow_dirty: bool,
) -> ExitCode {
    match run_sweep(file, out, jobs, allow_dirty) {
        Ok(summary) => print_or_fail(Ok(format!("{summary}\n"))),
        Err(e) => {
            console::err(&format!("error: {e}"));
            ExitCode::from(e.exit_code())
        }
    }
}

/// `hiu clean`: what it removed (or kept), a line each.
fn clean_command() -> ExitCode {
    let lines = clean_leftovers();
    if lines.is_empty() {
        console::out("no leftovers of hiu runs");
    }
    for line in lines {
        console::out(&line);
    }
    ExitCode::SUCCESS
}

/// Prints a command's output, or its error with exit code 1.
fn print_or_fail(result: Result<String, String>) -> ExitCode {
    match result {
        Ok(text) => {
            console::out_text(&text);
            ExitCode::SUCCESS
        }
        Err(e) => {
            console::err(&format!("error: {e}"));
            ExitCode::from(1)
        }
    }
}

/// `hiu train`: a new run or a resumed one; exit code 2 for a config error, 1 for others.
fn train_command(args: &TrainArgs) -> ExitCode {
    let display = Display::for_stdout(args.quiet);
    let result = match &args.resume {
        Some(run_dir) => resume(run_dir, args.steps, display),
        None => resolve(args)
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
            if args.quiet {
                console::out(&outcome.run_dir.display().to_string());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            console::err(&format!("error: {e}"));
            ExitCode::from(match e {
                TrainError::Config(_) => 2,
                TrainError::Io(_) => 1,
            })
        }
    }
}

/// `hiu plot`: the learning curves of `run_dirs`, and each Navigation2D run's Q contours;
/// returns the pictures written, one a line.
fn plot(run_dirs: &[PathBuf], out: Option<PathBuf>) -> Result<String, String> {
    let out = out.unwrap_or_else(|| match run_dirs {
        [one] => one.join("plots").join("learning_curves.png"),
        _ => PathBuf::from("learning_curves.png"),
    });
    plot_learning_curves(run_dirs, &out)?;
    let mut written = format!("{}\n", out.display());
    for run in run_dirs {
        if let Some(path) = plot_run_q_contours(run)? {
            written.push_str(&format!("{}\n", path.display()));
        }
    }
    Ok(written)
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
