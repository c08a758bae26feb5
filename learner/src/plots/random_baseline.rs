//! The report's baseline: every env task scored under uniformly random actions, by the
//! evaluation protocol (start states) of each seed a section's runs used, so that it too
//! follows from the run folders alone.

use std::collections::BTreeMap;

use hiu_shared::EnvSpec;

use crate::config::Config;
use crate::eval::{eval_spec, evaluate_random, EvalResult};

/// Salt of the random baseline's action stream (its start states are the evaluation's).
pub const RANDOM_SEED_SALT: u64 = 0x0A11_D1CE;

/// Every env task scored under uniformly random actions, by the evaluation protocol of each
/// seed among `configs` (their start states), the episodes of all seeds pooled.
pub fn random_policy<'a>(
    configs: impl IntoIterator<Item = &'a Config>,
) -> Result<Vec<EvalResult>, String> {
    let mut by_seed = BTreeMap::new();
    for config in configs {
        by_seed.entry(config.run.seed).or_insert(config);
    }
    let mut per_seed = Vec::with_capacity(by_seed.len());
    for config in by_seed.values() {
        let mut env = config
            .env
            .make(Some(config.eval.horizon))
            .map_err(|e| e.to_string())?;
        let eval = eval_spec(config, config.eval.episodes);
        per_seed.push(
            (0..env.spec().n_tasks())
                .map(|column| {
                    evaluate_random(env.as_mut(), column, &eval, eval.seed ^ RANDOM_SEED_SALT)
                })
                .collect::<Vec<_>>(),
        );
    }
    let tasks = per_seed.first().map_or(0, Vec::len);
    Ok((0..tasks)
        .map(|task| pooled(&per_seed.iter().map(|r| r[task]).collect::<Vec<_>>()))
        .collect())
}

/// Several evaluations as one over all their episodes: the mean, the standard deviation over
/// all episodes (population, as each part's) and the success fraction. The gate's fractions
/// are left out, as the random row shows none.
fn pooled(parts: &[EvalResult]) -> EvalResult {
    let episodes: usize = parts.iter().map(|r| r.episodes).sum();
    let weight = |r: &EvalResult| r.episodes as f64 / episodes as f64;
    let mean: f64 = parts.iter().map(|r| weight(r) * r.mean).sum();
    let square: f64 = parts
        .iter()
        .map(|r| weight(r) * (r.std * r.std + r.mean * r.mean))
        .sum();
    EvalResult {
        mean,
        std: (square - mean * mean).max(0.0).sqrt(),
        episodes,
        success: parts.iter().map(|r| r.success.map(|s| weight(r) * s)).sum(),
        capture: None,
        captured: None,
    }
}

/// The random baseline's row of env task `task`.
pub fn random_row(spec: &EnvSpec, task: usize, r: &EvalResult) -> String {
    let success = r.success.map_or("–".into(), |s| format!("{s:.2}"));
    format!(
        "| {} | uniform random actions | {} episodes | {:.2} ± {:.2} | {success} | – |\n",
        spec.task_names[task], r.episodes, r.mean, r.std
    )
}
