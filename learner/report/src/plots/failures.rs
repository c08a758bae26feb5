//! How often a method fails to learn a task: per task and method, the runs whose final return
//! (the mean of their last evaluations) stays below the env's learned return, with a 95%
//! interval. At 5 or 20 seeds a rate means little without one: 0 failures in 5 seeds leaves
//! a true rate of up to 43%.

use std::fmt::Write;

use hiu_envs::env_facts;
use hiu_shared::EnvSpec;

/// Per env task (env order), the final return below which a run has failed it; `None` for an
/// env without such a threshold.
pub(super) fn learned_returns(spec: &EnvSpec) -> Option<Vec<f64>> {
    let (compound, composable) = env_facts(&spec.id).learned_returns?;
    let learned = (0..spec.n_tasks()).map(|task| match task == spec.compound_index() {
        true => compound,
        false => composable,
    });
    Some(learned.collect())
}

/// The table of `groups`: (task, method, learned return, each run's final return).
pub(super) fn failure_table(
    groups: impl Iterator<Item = (String, String, f64, Vec<f64>)>,
) -> String {
    let mut text = String::from(
        "\nFailures: runs whose final return is below the task's learned return, with the \
         Wilson 95% interval of the rate.\n\n\
         | task | method | learned return | runs | failed | failure rate (95% interval) |\n\
         |---|---|---|---|---|---|\n",
    );
    for (task, method, learned, finals) in groups {
        let n = finals.len();
        let failed = finals.iter().filter(|&&f| f < learned).count();
        let (low, high) = wilson(failed, n);
        writeln!(
            text,
            "| {task} | {method} | {learned} | {n} | {failed} | {:.0}% ({:.0}-{:.0}%) |",
            100.0 * failed as f64 / n as f64,
            100.0 * low,
            100.0 * high
        )
        .unwrap();
    }
    text
}

/// The Wilson score interval (95%) of a rate of `k` in `n`: unlike p ± 1.96 sqrt(p(1-p)/n) it
/// stays inside [0, 1] and is not empty at k = 0.
fn wilson(k: usize, n: usize) -> (f64, f64) {
    const Z: f64 = 1.959964;
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let d = 1.0 + Z * Z / n;
    let centre = (p + Z * Z / (2.0 * n)) / d;
    let half = Z * (p * (1.0 - p) / n + Z * Z / (4.0 * n * n)).sqrt() / d;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wilson_interval_has_its_published_values() {
        let close =
            |(a, b): (f64, f64), (c, d): (f64, f64)| (a - c).abs() < 1e-6 && (b - d).abs() < 1e-6;
        assert!(close(wilson(0, 20), (0.0, 0.161125)));
        assert!(close(wilson(14, 50), (0.174742, 0.416651)));
        assert!(close(wilson(20, 20), (0.838875, 1.0)));
        assert!(close(wilson(0, 5), (0.0, 0.434482)));
    }

    #[test]
    fn a_run_below_the_learned_return_fails_and_one_at_it_does_not() {
        let groups = [(
            "x".into(),
            "hiusac-1".into(),
            -140.0,
            vec![-139.0, -140.0, -141.0, -300.0],
        )];
        let table = failure_table(groups.into_iter());
        assert!(
            table.contains("| x | hiusac-1 | -140 | 4 | 2 | 50% (15-85%) |"),
            "{table}"
        );
    }
}
