//! `hiu train`'s config: the file with the command line's overrides, and the default run folder.

use std::path::PathBuf;

use hiu_learner::config::{Algo, Config, ConfigError};

use super::TrainArgs;

/// The config file with the command line's overrides applied, checked.
pub fn resolve(args: &TrainArgs) -> Result<Config, ConfigError> {
    let path = args
        .config
        .as_ref()
        .expect("clap requires --config without --resume");
    let mut config = Config::load(path)?;
    config
        .actors
        .anchor(path.parent().unwrap_or(std::path::Path::new(".")));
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
