//! The table of runs that reuse another run's composable policies (`[reuse]`): per compound
//! task setting (the settings but `reuse.*`), each of from scratch, frozen and fine-tuned with
//! its final compound return and the env steps it took to reach 90% of the from-scratch runs'
//! gain (their mean final compound return less their mean untrained one).

use std::collections::BTreeMap;
use std::fmt::Write;

use super::convergence::GAIN_FRACTION;
use super::report_run::Run;
use super::settings::settings_of;
use super::statistics::{cell, final_value, mean_std};

/// How a run started: from scratch, or from a source frozen or fine-tuned.
fn variant(run: &Run) -> &'static str {
    match &run.config.reuse {
        None => "from scratch",
        Some(reuse) if reuse.freeze => "reused, frozen",
        Some(_) => "reused, fine-tuned",
    }
}

/// A run's compound return at each evaluation, and the env steps of each.
fn compound_curve(run: &Run) -> Option<(Vec<f64>, Vec<f64>)> {
    let values = run.values("return_compound")?;
    Some((values, run.env_steps()))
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
        settings.retain(|k, _| !k.starts_with("reuse."));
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
        let goal = settings_of(&group[0].config)
            .get("env.compound_goal")
            .map_or("compound".to_string(), |g| format!("goal {g}"));
        let curves = |name: &str| -> Vec<(Vec<f64>, Vec<f64>)> {
            (group.iter())
                .filter(|r| variant(r) == name)
                .filter_map(|r| compound_curve(r))
                .collect()
        };
        let scratch = curves("from scratch");
        if scratch.is_empty() {
            continue;
        }
        let untrained = mean_std(&scratch.iter().map(|(v, _)| v[0]).collect::<Vec<_>>()).0;
        let finals = scratch
            .iter()
            .map(|(v, _)| final_value(v))
            .collect::<Vec<_>>();
        let target = untrained + GAIN_FRACTION * (mean_std(&finals).0 - untrained);
        let steps_to = |(values, steps): &(Vec<f64>, Vec<f64>)| {
            let at = values.iter().skip(1).position(|&v| v >= target)? + 1;
            steps.get(at).copied()
        };
        let reached = |runs: &[(Vec<f64>, Vec<f64>)]| -> Vec<f64> {
            runs.iter().filter_map(steps_to).collect()
        };
        let scratch_steps = reached(&scratch);
        for name in ["from scratch", "reused, frozen", "reused, fine-tuned"] {
            let runs = curves(name);
            if runs.is_empty() {
                continue;
            }
            let finals: Vec<f64> = runs.iter().map(|(v, _)| final_value(v)).collect();
            let steps = reached(&runs);
            let (steps_cell, ratio) = match steps.is_empty() {
                true => ("–".to_string(), "–".to_string()),
                false => {
                    let (mean, std) = mean_std(&steps);
                    let ratio = match scratch_steps.is_empty() {
                        true => "–".to_string(),
                        false => format!("{:.2}", mean / mean_std(&scratch_steps).0),
                    };
                    let spread = std.map_or(" (n = 1)".into(), |s| format!(" ± {s:.0}"));
                    (format!("{mean:.0}{spread}"), ratio)
                }
            };
            writeln!(
                text,
                "| {goal} | {name} | {} | {} | {steps_cell} | {} of {} | {ratio} |",
                runs.len(),
                cell(mean_std(&finals)),
                steps.len(),
                runs.len()
            )
            .unwrap();
        }
    }
    text
}
