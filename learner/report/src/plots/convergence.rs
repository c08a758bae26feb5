//! How fast each method learns, a section's second table: per task and method, the mean ±
//! sample std over runs of the return at a sixth, a third and the whole of the budget's
//! iterations, and of the env steps it took to reach 90% of the run's gain.

use std::fmt::Write;

use super::curves::{Curve, Panel};
use super::statistics::{final_value, mean_std};

/// The fraction of a run's gain (final return less untrained) a run must reach.
pub const GAIN_FRACTION: f64 = 0.9;

/// The env steps of the first evaluation at which `curve` reached `GAIN_FRACTION` of its gain
/// (from row 0, untrained, to its final return, `final_value`); `None` for a run that gained
/// nothing.
pub fn steps_to_gain(curve: &Curve) -> Option<f64> {
    let (&untrained, final_return) = (curve.values.first()?, final_value(&curve.values));
    if final_return <= untrained {
        return None;
    }
    steps_to(
        curve,
        untrained + GAIN_FRACTION * (final_return - untrained),
    )
}

/// The env steps of `curve`'s first evaluation after row 0 (untrained) at or above `target`.
pub fn steps_to(curve: &Curve, target: f64) -> Option<f64> {
    let at = curve.values.iter().skip(1).position(|&v| v >= target)? + 1;
    curve.env_steps.get(at).copied()
}

/// The table of `panels` (one per task, as the section's figure draws them) for runs of
/// `iterations` iterations; empty when no series has a run.
pub fn convergence_table(panels: &[Panel], iterations: usize) -> String {
    if panels
        .iter()
        .all(|p| p.series.iter().all(|s| s.runs.is_empty()))
    {
        return String::new();
    }
    let marks = [iterations / 6, iterations / 3, iterations];
    let mut text = format!(
        "\nHow fast: mean ± sample std over runs of the return at iterations {}, {} and {} (one \
         evaluation each), and of the env steps to {:.0}% of a run's gain (final return less \
         untrained; – for runs that gained nothing).\n\n\
         | task | method | runs | at {} | at {} | at {} | env steps to {:.0}% |\n\
         |---|---|---|---|---|---|---|\n",
        marks[0],
        marks[1],
        marks[2],
        100.0 * GAIN_FRACTION,
        marks[0],
        marks[1],
        marks[2],
        100.0 * GAIN_FRACTION
    );
    // Returns with two decimals, env steps whole.
    let cell = |values: &[f64], decimals: usize| match mean_std(values) {
        _ if values.is_empty() => "–".to_string(),
        (mean, Some(std)) => format!("{mean:.decimals$} ± {std:.decimals$}"),
        (mean, None) => format!("{mean:.decimals$} (n = 1)"),
    };
    for panel in panels {
        for series in panel.series.iter().filter(|s| !s.runs.is_empty()) {
            let at = |i: usize| -> Vec<f64> {
                series
                    .runs
                    .iter()
                    .filter_map(|r| r.values.get(i).copied())
                    .collect()
            };
            let steps: Vec<f64> = series.runs.iter().filter_map(steps_to_gain).collect();
            let steps = match steps.len() == series.runs.len() {
                true => cell(&steps, 0),
                false => format!(
                    "{} ({} of {} runs)",
                    cell(&steps, 0),
                    steps.len(),
                    series.runs.len()
                ),
            };
            writeln!(
                text,
                "| {} | {} | {} | {} | {} | {} | {steps} |",
                panel.title,
                series.label,
                series.runs.len(),
                cell(&at(marks[0]), 2),
                cell(&at(marks[1]), 2),
                cell(&at(marks[2]), 2),
            )
            .unwrap();
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_steps_to_90_percent_of_the_gain_are_those_of_the_first_evaluation_there() {
        // Untrained 0, final (mean of the last 10 of 12 trained rows) 10: the target is 9.
        let mut values = vec![0.0, 2.0, 5.0, 8.9, 9.0];
        values.extend([10.0; 8]);
        let env_steps = (0..values.len()).map(|i| 100.0 * i as f64).collect();
        let curve = Curve { env_steps, values };
        let final_return = final_value(&curve.values);
        assert!((final_return - (8.9 + 9.0 + 80.0) / 10.0).abs() < 1e-12);
        // 0.9 * 9.79 = 8.811: row 3 (8.9) is the first at or above it.
        assert_eq!(steps_to_gain(&curve), Some(300.0));
        let flat = Curve {
            env_steps: vec![0.0, 100.0],
            values: vec![5.0, 4.0],
        };
        assert_eq!(steps_to_gain(&flat), None);
    }
}
