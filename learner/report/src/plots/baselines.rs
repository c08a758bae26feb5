//! The report's baselines: every env task scored doing nothing (zero action) and under
//! uniformly random actions, by the evaluation protocol (start states) of each seed a section's
//! runs used, so that they too follow from the run folders alone. A learned score means
//! something only above both.

use std::collections::BTreeMap;

use hiu_shared::EnvSpec;

use hiu_config::Config;
use hiu_run::eval::{eval_spec, evaluate_random, evaluate_zero_action, EvalResult};

/// Salt of the random baseline's action stream (its start states are the evaluation's).
pub const RANDOM_SEED_SALT: u64 = 0x0A11_D1CE;

/// A policy that learns nothing, which the report scores beside the learned ones.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Baseline {
    /// Every action 0.
    ZeroAction,
    /// Actions uniform in the action box, from a stream seeded per seed.
    UniformRandom,
}

impl Baseline {
    /// How its table row names it.
    pub fn label(self) -> &'static str {
        match self {
            Baseline::ZeroAction => "zero action",
            Baseline::UniformRandom => "uniform random actions",
        }
    }
}

/// Every env task scored by `baseline`, by the evaluation protocol of each seed among
/// `configs` (their start states), the episodes of all seeds pooled.
pub fn baseline_scores<'a>(
    baseline: Baseline,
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
                .map(|column| match baseline {
                    Baseline::ZeroAction => evaluate_zero_action(env.as_mut(), column, &eval),
                    Baseline::UniformRandom => {
                        evaluate_random(env.as_mut(), column, &eval, eval.seed ^ RANDOM_SEED_SALT)
                    }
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
        length: parts.iter().map(|r| weight(r) * r.length).sum(),
        success: parts.iter().map(|r| r.success.map(|s| weight(r) * s)).sum(),
        capture: None,
        captured: None,
    }
}

/// `baseline`'s row of env task `task`.
pub fn baseline_row(baseline: Baseline, spec: &EnvSpec, task: usize, r: &EvalResult) -> String {
    let success = r.success.map_or("–".into(), |s| format!("{s:.2}"));
    format!(
        "| {} | {} | {} episodes | {:.2} ± {:.2} | {:.0} | {success} | – |\n",
        spec.task_names[task],
        baseline.label(),
        r.episodes,
        r.mean,
        r.std,
        r.length
    )
}
