//! The table of runs that reuse another run's composable policies (`[reuse]`): per compound
//! task (the `env.*` settings), each of from scratch, frozen and fine-tuned (and any other
//! setting in which a variant differs from the runs from scratch) with its final compound
//! return and the env steps it took to reach 90% of the from-scratch runs' gain (their mean
//! final compound return less their mean untrained one).

use std::collections::BTreeMap;
use std::fmt::Write;

use super::convergence::{steps_to, GAIN_FRACTION};
use super::curves::Curve;
use super::report_run::Run;
use super::settings::settings_of;
use super::statistics::{cell, final_value, mean_std};

/// How a run started, in the table's order: from scratch, or from a source frozen or
/// fine-tuned.
fn start(run: &Run) -> (usize, &'static str) {
    match &run.config.reuse {
        None => (0, "from scratch"),
        Some(reuse) if reuse.freeze => (1, "reused, frozen"),
        Some(_) => (2, "reused, fine-tuned"),
    }
}

/// A run's settings but the compound task's (`env.*`) and where it takes its nets from.
fn training_settings(run: &Run) -> BTreeMap<String, String> {
    let mut settings = settings_of(&run.config);
    settings.retain(|k, _| !k.starts_with("reuse.") && !k.starts_with("env."));
    settings
}

/// A run's compound return curve.
fn compound_curve(run: &Run) -> Option<Curve> {
    Some(Curve {
        values: run.values("return_compound")?,
        env_steps: run.env_steps(),
    })
}

/// The table, empty when no run reuses.
pub(super) fn reuse_table(runs: &[&Run]) -> String {
    if runs.iter().all(|r| r.config.reuse.is_none()) {
        return String::new();
    }
    // Compound task settings in label order, each with its variants in a fixed order.
    let mut tasks: BTreeMap<String, Vec<&Run>> = BTreeMap::new();
    for &run in runs {
        let mut settings = settings_of(&run.config);
        settings.retain(|k, _| k.starts_with("env."));
        tasks.entry(format!("{settings:?}")).or_default().push(run);
    }
    let heading = format!(
        "\n## {} ({} env steps): reuse\n",
        runs[0].spec.id,
        runs[0].config.total_env_steps()
    );
    let mut text = heading + &format!(
        "\nPer compound task, its runs from scratch and those that start from another \
         run's composable policies (`[reuse]`), frozen or fine-tuned. Final compound return as \
         above; env steps to {:.0}% of the from-scratch gain: the first evaluation at which a \
         run's compound return reaches the from-scratch runs' mean untrained return plus {:.0}% \
         of their mean gain, mean ± sample std over the runs that reach it (how many of them), \
         and that mean over the from-scratch runs' own.\n\n\
         | compound task | start | runs | final compound return | env steps to {:.0}% | reach it | vs from scratch |\n\
         |---|---|---|---|---|---|---|\n",
        100.0 * GAIN_FRACTION,
        100.0 * GAIN_FRACTION,
        100.0 * GAIN_FRACTION
    );
    for group in tasks.values() {
        text.push_str(&group_rows(group));
    }
    text
}

/// The rows of one compound task's runs: from scratch, frozen, fine-tuned, each also split by
/// the settings in which it differs from the runs from scratch; none without runs from scratch
/// to measure against.
fn group_rows(group: &[&Run]) -> String {
    let goal = settings_of(&group[0].config)
        .get("env.compound_goal")
        .map_or("compound".to_string(), |g| format!("goal {g}"));
    let Some(reference) = group.iter().find(|r| r.config.reuse.is_none()) else {
        return String::new();
    };
    let reference = training_settings(reference);
    let mut variants: BTreeMap<(usize, String), Vec<Curve>> = BTreeMap::new();
    for run in group {
        let (order, name) = start(run);
        let settings = training_settings(run);
        let keys: std::collections::BTreeSet<&String> =
            settings.keys().chain(reference.keys()).collect();
        let differing: Vec<String> = (keys.into_iter())
            .filter(|k| settings.get(*k) != reference.get(*k))
            .map(|k| format!("{k} = {}", settings.get(k).map_or("unset", String::as_str)))
            .collect();
        let label = match differing.is_empty() {
            true => name.to_string(),
            false => format!("{name}, {}", differing.join(", ")),
        };
        if let Some(curve) = compound_curve(run) {
            variants.entry((order, label)).or_default().push(curve);
        }
    }
    let Some(scratch) = variants.get(&(0, "from scratch".to_string())) else {
        return String::new();
    };
    let untrained = mean_std(&scratch.iter().map(|c| c.values[0]).collect::<Vec<_>>()).0;
    let finals: Vec<f64> = scratch.iter().map(|c| final_value(&c.values)).collect();
    let target = untrained + GAIN_FRACTION * (mean_std(&finals).0 - untrained);
    let reached =
        |runs: &[Curve]| -> Vec<f64> { runs.iter().filter_map(|c| steps_to(c, target)).collect() };
    let scratch_steps = mean_std(&reached(scratch)).0;
    let mut text = String::new();
    for ((_, label), runs) in &variants {
        let finals: Vec<f64> = runs.iter().map(|c| final_value(&c.values)).collect();
        let steps = reached(runs);
        let (steps_cell, ratio) = match steps.is_empty() {
            true => ("–".to_string(), "–".to_string()),
            false => {
                let (mean, std) = mean_std(&steps);
                let spread = std.map_or(" (n = 1)".into(), |s| format!(" ± {s:.0}"));
                let ratio = match scratch_steps.is_finite() {
                    true => format!("{:.2}", mean / scratch_steps),
                    false => "–".to_string(),
                };
                (format!("{mean:.0}{spread}"), ratio)
            }
        };
        writeln!(
            text,
            "| {goal} | {label} | {} | {} | {steps_cell} | {} of {} | {ratio} |",
            runs.len(),
            cell(mean_std(&finals)),
            steps.len(),
            runs.len()
        )
        .unwrap();
    }
    text
}
