//! `hiu rollout`: one recorded episode as CSV, and optionally as a picture.

use std::path::Path;

use hiu_algo::tasks::build_policy;
use hiu_config::Config;
use hiu_envs::acting::{rollout, Driver, RecordedStep};
use hiu_envs::Snapshot;
use hiu_report::plots::picture::draw_rollout;
use hiu_run::policy_file::{load_policy, POLICY_FILE};
use hiu_shared::{EnvSpec, Rng};

/// `hiu rollout`: one episode to CSV (and PNG); returns what was written.
pub fn record(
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

    let csv = episode_csv(&spec, &steps, &last);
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

/// The episode's CSV: per step the joints, end effector, object and goal before it, the
/// action, the rewards and the compound task's done flag.
fn episode_csv(spec: &EnvSpec, steps: &[RecordedStep], last: &Snapshot) -> String {
    let mut csv = String::new();
    let first = steps.first().map(|s| &s.before).unwrap_or(last);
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
    csv
}
