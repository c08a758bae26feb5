//! `hiu train`'s config: the file with the command line's overrides, and the default run folder.

use std::path::PathBuf;

use std::process::ExitCode;

use hiu_config::{Algo, Config, ConfigError, Precision};
use hiu_report::plots::run_end::draw_run_end;
use hiu_run::console;
use hiu_run::error::TrainError;
use hiu_run::train::{resume, train, Display};

/// `hiu train`'s arguments.
#[derive(clap::Args)]
pub struct TrainArgs {
    /// The experiment's TOML config (see configs/).
    #[arg(long, required_unless_present = "resume")]
    pub config: Option<PathBuf>,
    /// Continue the run in RUN_DIR from its newest intact checkpoint (with its own config,
    /// in its own mode: actor processes start new episodes); with --steps, to that length.
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["config", "algo", "task", "seed", "run_dir", "actors", "utd", "precision"])]
    pub resume: Option<PathBuf>,
    /// Overrides run.algo of the config.
    #[arg(long, value_enum)]
    pub algo: Option<Algo>,
    /// SAC only: the env task to learn, by name or index (default: the compound task).
    #[arg(long)]
    pub task: Option<String>,
    /// Overrides run.seed of the config.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Where results go (default: runs/ENV-ALGO-sSEED-TIMESTAMP).
    #[arg(long)]
    pub run_dir: Option<PathBuf>,
    /// Total env steps; a multiple of train.steps_per_iteration (overrides train.iterations;
    /// with --resume, the run's new length, a finished run's too, not before its newest
    /// checkpoint).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Actor processes (overrides actors.count, default 2); 0 steps the env in this process.
    #[arg(long)]
    pub actors: Option<usize>,
    /// Gradient steps per inserted transition (overrides actors.utd); 0: free-running.
    #[arg(long)]
    pub utd: Option<f64>,
    /// The learner's matrix products (overrides train.precision): f32, bf16, or auto (bf16
    /// where the CPU has a bf16 kernel).
    #[arg(long, value_enum)]
    pub precision: Option<Precision>,
    /// Do not restart crashed actors (sets actors.max_restarts = 0).
    #[arg(long)]
    pub no_respawn: bool,
    /// Print nothing; the run's train.log still records everything.
    #[arg(long)]
    pub quiet: bool,
}

/// `hiu train`: a new run or a resumed one; exit code 2 for a config error, 1 for others.
pub fn train_command(args: &TrainArgs) -> ExitCode {
    let display = Display::for_stdout(args.quiet);
    let result = match &args.resume {
        Some(run_dir) => resume(run_dir, args.steps, display, draw_run_end),
        None => resolve(args)
            .map_err(TrainError::Config)
            .and_then(|config| {
                let run_dir = args
                    .run_dir
                    .clone()
                    .unwrap_or_else(|| default_run_dir(&config));
                train(&config, &run_dir, display, draw_run_end)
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

/// The config file with the command line's overrides applied, checked.
pub fn resolve(args: &TrainArgs) -> Result<Config, ConfigError> {
    let path = args
        .config
        .as_ref()
        .expect("clap requires --config without --resume");
    let mut config = Config::load(path)?;
    config.anchor(path.parent().unwrap_or(std::path::Path::new(".")));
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
        config.set_total_env_steps(&format!("--steps {steps}"), steps)?;
    }
    config.validate()?;
    if config.actors.count > 0 || config.env.external {
        config.actors.check_program()?;
    }
    Ok(config)
}

pub fn default_run_dir(config: &Config) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    PathBuf::from("runs").join(format!(
        "{}-{}-s{}-{}",
        hiu_shared::file::name_part(&config.env.name),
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
