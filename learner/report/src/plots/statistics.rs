//! The reductions the report's cells show: a run's final return, mean and spread over runs.

/// Evaluations at the end of a run that its final return averages.
pub const FINAL_EVALUATIONS: usize = 10;

/// The mean of a run's last `FINAL_EVALUATIONS` evaluations after training began (row 0, the
/// untrained policy, is not one of them).
pub fn final_value(column: &[f64]) -> f64 {
    let trained = &column[1.min(column.len())..];
    let last = &trained[trained.len().saturating_sub(FINAL_EVALUATIONS)..];
    last.iter().sum::<f64>() / last.len() as f64
}

/// Mean and sample standard deviation (n - 1) of `values`, runs of one set-up (seeds); a
/// single value has no spread.
pub fn mean_std(values: &[f64]) -> (f64, Option<f64>) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let spread = (values.len() > 1)
        .then(|| (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
    (mean, spread)
}

/// A table cell: mean ± std, two decimals; "(n = 1)" instead of a spread one value cannot have.
pub fn cell((mean, std): (f64, Option<f64>)) -> String {
    match std {
        Some(std) => format!("{mean:.2} ± {std:.2}"),
        None => format!("{mean:.2} (n = 1)"),
    }
}
