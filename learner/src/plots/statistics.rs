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

/// Mean and standard deviation (population form, as the figure's band) of `values`.
pub fn mean_std(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    (
        mean,
        (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt(),
    )
}

/// A table cell: mean ± std, two decimals.
pub fn cell((mean, std): (f64, f64)) -> String {
    format!("{mean:.2} ± {std:.2}")
}
