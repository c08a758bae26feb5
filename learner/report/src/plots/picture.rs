//! A picture of one episode seen from above: the arm at intervals, the end-effector and
//! object trajectories, and the goal. Drawn without text, so no font is needed.

use std::path::Path;

use hiu_envs::acting::RecordedStep;
use hiu_envs::Snapshot;
use plotters::prelude::*;

/// How many faded poses of the arm to draw along the episode.
const POSES: usize = 12;

/// Draws the episode of `steps`, ending in `last`, into the PNG `path`.
pub fn draw_rollout(path: &Path, steps: &[RecordedStep], last: &Snapshot) -> Result<(), String> {
    let mut states: Vec<&Snapshot> = steps.iter().map(|s| &s.before).collect();
    states.push(last);
    let (x_range, y_range) = square_view(&states);

    let error = |e: &dyn std::fmt::Display| format!("cannot draw {}: {e}", path.display());
    let root = BitMapBackend::new(path, (800, 800)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| error(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .margin(20)
        .build_cartesian_2d(x_range, y_range)
        .map_err(|e| error(&e))?;

    let stride = (states.len() / POSES).max(1);
    for state in states.iter().step_by(stride) {
        let arm: Vec<(f64, f64)> = state.arm.iter().map(|p| (p[0], p[1])).collect();
        chart
            .draw_series(LineSeries::new(
                arm,
                RGBColor(190, 190, 190).stroke_width(2),
            ))
            .map_err(|e| error(&e))?;
    }
    let effector: Vec<(f64, f64)> = states
        .iter()
        .filter_map(|s| s.arm.last())
        .map(|p| (p[0], p[1]))
        .collect();
    chart
        .draw_series(LineSeries::new(effector, BLUE.stroke_width(2)))
        .map_err(|e| error(&e))?;
    let object: Vec<(f64, f64)> = states
        .iter()
        .filter_map(|s| s.object)
        .map(|p| (p[0], p[1]))
        .collect();
    chart
        .draw_series(LineSeries::new(
            object,
            RGBColor(230, 120, 0).stroke_width(3),
        ))
        .map_err(|e| error(&e))?;
    let object_ends = [states.first().and_then(|s| s.object), last.object];
    chart
        .draw_series(
            object_ends
                .iter()
                .flatten()
                .map(|p| Circle::new((p[0], p[1]), 8, RGBColor(230, 120, 0).filled())),
        )
        .map_err(|e| error(&e))?;
    let final_arm: Vec<(f64, f64)> = last.arm.iter().map(|p| (p[0], p[1])).collect();
    chart
        .draw_series(LineSeries::new(final_arm.clone(), BLACK.stroke_width(4)))
        .map_err(|e| error(&e))?;
    chart
        .draw_series(final_arm.iter().map(|&p| Circle::new(p, 5, BLACK.filled())))
        .map_err(|e| error(&e))?;
    if let Some(g) = last.goal {
        chart
            .draw_series([Circle::new((g[0], g[1]), 10, GREEN.filled())])
            .map_err(|e| error(&e))?;
    }
    root.present().map_err(|e| error(&e))
}

/// A square view of everything the states show, with a margin, so distances look as they are.
fn square_view(states: &[&Snapshot]) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let points = states
        .iter()
        .flat_map(|s| s.arm.iter().chain(s.object.iter()).chain(s.goal.iter()));
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in points {
        for i in 0..2 {
            lo[i] = lo[i].min(p[i]);
            hi[i] = hi[i].max(p[i]);
        }
    }
    let half = (0..2).map(|i| hi[i] - lo[i]).fold(0.1f64, f64::max) * 0.55;
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    (
        centre[0] - half..centre[0] + half,
        centre[1] - half..centre[1] + half,
    )
}
