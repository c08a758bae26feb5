//! `hiu`: the command line of the HIU-SAC system.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use hiu_report::plots::curves::plot_learning_curves;
use hiu_report::plots::q_contours::plot_run_q_contours;
use hiu_report::plots::report::write_report;
use hiu_report::sweep::run_sweep;
use hiu_run::console;
use hiu_run::distributed::clean_leftovers;

mod actor_command;
mod critic_command;
mod eval_command;
mod rollout_command;
mod train_command;

use actor_command::{run_actor, ActorCommand};
use eval_command::{evaluate_run, EvalArgs};
use hiu_run::distributed::run_evaluator;
use rollout_command::record;
use train_command::{train_command, TrainArgs};

#[derive(Parser)]
#[command(
    name = "hiu",
    version = hiu_run::VERSION,
    about = "Hierarchical Intentional-Unintentional Soft Actor-Critic"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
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
        /// Only the runs whose folder name starts with PREFIX (repeatable): `--only pusher`
        /// reruns one env of a grid.
        #[arg(long, value_name = "PREFIX")]
        only: Vec<String>,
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
            only,
        } => sweep_command(&file, out.as_deref(), jobs, allow_dirty, &only),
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
    only: &[String],
) -> ExitCode {
    match run_sweep(file, out, jobs, allow_dirty, only) {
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
