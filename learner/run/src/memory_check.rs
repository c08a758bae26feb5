//! A run whose replay buffer and gradient-step buffers cannot fit in the machine's memory is
//! refused at its start, in one line, before its folder is made. Otherwise the replay, which
//! grows as it fills, would end the run hours in, and a batch too large for memory aborts the
//! process on its first allocation with a bare "memory allocation failed".

use hiu_shared::policy::PolicyNet;
use hiu_shared::transition::TransitionLayout;
use hiu_shared::EnvSpec;

use hiu_algo::hiusac::HiuSac;
use hiu_config::{Config, ConfigError};

/// Refuses `config` when its full replay buffer and its batch's buffers need more memory than
/// `/proc/meminfo` says is available (no check where that file is not there).
pub fn check_memory(
    config: &Config,
    spec: &EnvSpec,
    policy: &PolicyNet,
) -> Result<(), ConfigError> {
    match available_bytes() {
        Some(available) => fits_in(config, spec, policy, available),
        None => Ok(()),
    }
}

/// The check against `available` bytes.
pub fn fits_in(
    config: &Config,
    spec: &EnvSpec,
    policy: &PolicyNet,
    available: u128,
) -> Result<(), ConfigError> {
    let record_bytes = TransitionLayout::of(spec).record_len() as u128 * 4;
    let replay = config.train.replay_capacity as u128 * record_bytes;
    let step = config.train.batch_size as u128 * HiuSac::<f32>::bytes_per_batch_row(policy) as u128;
    if replay + step <= available {
        return Ok(());
    }
    Err(ConfigError(format!(
        "train.replay_capacity = {} and train.batch_size = {} need {} of memory (a full replay \
         buffer {}, the gradient step's buffers {}), more than this machine has available ({}): \
         lower them",
        config.train.replay_capacity,
        config.train.batch_size,
        gigabytes(replay + step),
        gigabytes(replay),
        gigabytes(step),
        gigabytes(available)
    )))
}

fn gigabytes(bytes: u128) -> String {
    format!("{:.1} GB", bytes as f64 / 1e9)
}

/// MemAvailable of `/proc/meminfo`, in bytes.
fn available_bytes() -> Option<u128> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u128 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}
