//! Navigation2D's soft Q-values over the action plane at five positions, with actions sampled
//! from each policy (paper Fig. 4b): one row per policy (compound first, then the composable
//! ones), one column per position, each panel a heat map with contour lines of
//! min(Q1, Q2)_j(p, a) over a in [-1, 1]^2 and 100 actions drawn from pi_j(.|p).
//!
//! The positions are the four of the authors' own plotting script, (-2, 4) (x reached),
//! (4, -2) (y reached), the goal (-2, -2) and the corner (-7, -7), and the start (4, 4).

use std::path::{Path, PathBuf};

use hiu_shared::nn::Rows;
use hiu_shared::policy::{PolicyBuffers, PolicyNet};
use hiu_shared::{EnvSpec, Rng};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use hiu_algo::qnet::{HeadInput, QNet};
use hiu_algo::tasks::{nets_of, TaskMap};
use hiu_config::Config;
use hiu_run::saved::newest_checkpoint_nets;

pub const POSITIONS: [[f32; 2]; 5] = [
    [4.0, 4.0],
    [-2.0, 4.0],
    [4.0, -2.0],
    [-2.0, -2.0],
    [-7.0, -7.0],
];
/// The Q-value contours of Navigation2D (paper Fig. 4b), drawn at the end of a run.
pub const Q_CONTOURS_FILE: &str = "q_contours.png";

/// Grid points per action axis: a step of 0.05 over [-1, 1], as the authors' figure.
const GRID: usize = 41;
const SAMPLES: usize = 100;
/// The sampled actions' colour, which the heat map's palette never produces.
pub const SAMPLE_COLOUR: RGBColor = RGBColor(230, 20, 20);
const CONTOUR_COLOUR: RGBColor = RGBColor(60, 60, 60);
const CONTOUR_LEVELS: usize = 10;
pub const PANEL: (u32, u32) = (300, 300);
pub const MARGIN_LEFT: u32 = 90;
pub const MARGIN_TOP: u32 = 70;
/// The sampling noise's seed: the same picture at the end of a run and from `hiu plot`.
const SAMPLE_SEED: u64 = 0x0F16_4B00;

/// Viridis, from five of its colours.
fn palette(t: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let x = t.clamp(0.0, 1.0) * 4.0;
    let i = (x.floor() as usize).min(3);
    let f = x - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |u: f64, v: f64| (u + (v - u) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

fn grid_action(i: usize) -> f64 {
    -1.0 + 2.0 * i as f64 / (GRID - 1) as f64
}

/// Line segments of the `level` set of `values` (GRID x GRID, index [ix * GRID + iy]) by
/// marching squares; a saddle cell pairs its crossings in edge order.
fn contour_segments(values: &[f64], level: f64) -> Vec<[(f64, f64); 2]> {
    let mut segments = Vec::new();
    let at = |ix: usize, iy: usize| values[ix * GRID + iy];
    for ix in 0..GRID - 1 {
        for iy in 0..GRID - 1 {
            // Corners counter-clockwise from the lower left; edge e joins corner e and e + 1.
            let corners = [(ix, iy), (ix + 1, iy), (ix + 1, iy + 1), (ix, iy + 1)];
            let mut crossings = Vec::with_capacity(4);
            for e in 0..4 {
                let (p, q) = (corners[e], corners[(e + 1) % 4]);
                let (vp, vq) = (at(p.0, p.1), at(q.0, q.1));
                if (vp < level) != (vq < level) {
                    let f = (level - vp) / (vq - vp);
                    let lerp =
                        |u: usize, v: usize| grid_action(u) + (grid_action(v) - grid_action(u)) * f;
                    crossings.push((lerp(p.0, q.0), lerp(p.1, q.1)));
                }
            }
            for pair in crossings.chunks_exact(2) {
                segments.push([pair[0], pair[1]]);
            }
        }
    }
    segments
}

/// One position's panels: per task the grid of min(Q1, Q2) over actions, and per task the
/// actions sampled from the policy there.
type PanelValues = (Vec<Vec<f64>>, Vec<Vec<f32>>);

/// The panels of every position.
fn panel_values(
    policy: &PolicyNet,
    q: &QNet,
    (policy_params, q_params): (&[f32], [&[f32]; 2]),
) -> Vec<PanelValues> {
    let t = policy.n_tasks();
    let rows_per_pass = GRID * GRID;
    let mut actions = Vec::with_capacity(rows_per_pass * 2);
    for ix in 0..GRID {
        for iy in 0..GRID {
            actions.extend([grid_action(ix) as f32, grid_action(iy) as f32]);
        }
    }
    let mut q_buf = q.buffers::<f32>(rows_per_pass);
    let mut pi_buf = PolicyBuffers::<f32>::new(policy, SAMPLES);
    let mut rng = Rng::new(SAMPLE_SEED);
    let mut panels = Vec::new();
    for p in POSITIONS {
        let obs: Vec<f32> = p.iter().copied().cycle().take(2 * rows_per_pass).collect();
        let mut values = vec![vec![f64::INFINITY; rows_per_pass]; t];
        for params in q_params {
            q.set_input(&mut q_buf, 0, rows_per_pass, 0, &obs, &actions);
            q.forward(params, &mut q_buf, rows_per_pass, HeadInput::Shared);
            for (j, v) in values.iter_mut().enumerate() {
                for (x, &qv) in v.iter_mut().zip(&q_buf.q[j]) {
                    *x = x.min(qv as f64);
                }
            }
        }
        pi_buf.sample_noise(&mut rng, SAMPLES);
        policy.forward(
            policy_params,
            Rows::dense(&obs[..2 * SAMPLES], SAMPLES, 2),
            &mut pi_buf,
        );
        panels.push((values, pi_buf.action.clone()));
    }
    panels
}

/// One panel: the heat map of `values` over the action grid, its contours, and the `sampled`
/// actions (`a` values each) on top.
fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    values: &[f64],
    sampled: &[f32],
    a: usize,
) -> Result<(), String> {
    let (lo, hi) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        });
    let span = (hi - lo).max(1e-9);
    let mut chart = ChartBuilder::on(area)
        .margin(6)
        .caption(format!("Q from {lo:.1} to {hi:.1}"), ("sans-serif", 13))
        .x_label_area_size(26)
        .y_label_area_size(34)
        .build_cartesian_2d(-1.1f64..1.1, -1.1f64..1.1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(5)
        .y_labels(5)
        .x_desc("a_x")
        .y_desc("a_y")
        .label_style(("sans-serif", 11))
        .draw()
        .map_err(|e| e.to_string())?;
    let half = 1.0 / (GRID - 1) as f64;
    let heat = (0..GRID * GRID).map(|k| {
        let (x, y) = (grid_action(k / GRID), grid_action(k % GRID));
        let colour = palette((values[k] - lo) / span);
        Rectangle::new(
            [(x - half, y - half), (x + half, y + half)],
            colour.filled(),
        )
    });
    chart.draw_series(heat).map_err(|e| e.to_string())?;
    for level in 1..CONTOUR_LEVELS {
        let value = lo + span * level as f64 / CONTOUR_LEVELS as f64;
        let lines = contour_segments(values, value)
            .into_iter()
            .map(|s| PathElement::new(s.to_vec(), CONTOUR_COLOUR));
        chart.draw_series(lines).map_err(|e| e.to_string())?;
    }
    let dots = sampled[..SAMPLES * a]
        .chunks_exact(a)
        .map(|s| Circle::new((s[0] as f64, s[1] as f64), 3, SAMPLE_COLOUR.filled()));
    chart.draw_series(dots).map_err(|e| e.to_string())?;
    Ok(())
}

/// Draws the figure for a Navigation2D policy and its two Q nets into `out`; `tasks` maps the
/// learner's tasks to the env's (`spec`) for the row labels.
pub fn plot_q_contours(
    out: &Path,
    policy: &PolicyNet,
    q: &QNet,
    (policy_params, q_params): (&[f32], [&[f32]; 2]),
    spec: &EnvSpec,
    tasks: &TaskMap,
) -> Result<(), String> {
    crate::plots::curves::font()?;
    let t = policy.n_tasks();
    // Compound (the last task) first, as in progress.csv and the paper.
    let rows: Vec<usize> = std::iter::once(t - 1).chain(0..t - 1).collect();
    let label = |j: usize| match tasks.columns[j] {
        c if c == spec.compound_index() => "compound".to_string(),
        c => format!("task {}", spec.task_names[c]),
    };

    let panels = panel_values(policy, q, (policy_params, q_params));

    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .map_err(|e| format!("cannot create {}: {e}", parent.display()))?;
    }
    let error = |e: &dyn std::fmt::Display| format!("cannot draw {}: {e}", out.display());
    let size = (
        MARGIN_LEFT + PANEL.0 * POSITIONS.len() as u32,
        MARGIN_TOP + PANEL.1 * rows.len() as u32,
    );
    let root = BitMapBackend::new(out, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| error(&e))?;
    let centred = |px: u32| {
        TextStyle::from(("sans-serif", px).into_font()).pos(Pos::new(HPos::Center, VPos::Center))
    };
    let (top, body) = root.split_vertically(MARGIN_TOP);
    top.draw_text(
        "Navigation2D: soft Q over actions, min(Q1, Q2), with 100 actions sampled from each policy",
        &centred(18),
        (size.0 as i32 / 2, 20),
    )
    .map_err(|e| error(&e))?;
    let (_, headers) = top.split_horizontally(MARGIN_LEFT);
    for (area, p) in headers
        .split_evenly((1, POSITIONS.len()))
        .iter()
        .zip(POSITIONS)
    {
        let text = format!("position ({}, {})", p[0], p[1]);
        area.draw_text(&text, &centred(16), (PANEL.0 as i32 / 2, 52))
            .map_err(|e| error(&e))?;
    }
    let (labels, grid) = body.split_horizontally(MARGIN_LEFT);
    for (area, &j) in labels.split_evenly((rows.len(), 1)).iter().zip(&rows) {
        area.draw_text(
            &label(j),
            &centred(18),
            (MARGIN_LEFT as i32 / 2, PANEL.1 as i32 / 2),
        )
        .map_err(|e| error(&e))?;
    }
    let cells = grid.split_evenly((rows.len(), POSITIONS.len()));
    for (r, &j) in rows.iter().enumerate() {
        for (c, (values, sampled)) in panels.iter().enumerate() {
            let area = &cells[r * POSITIONS.len() + c];
            draw_panel(area, &values[j], &sampled[j], policy.action_dim).map_err(|e| error(&e))?;
        }
    }
    root.present().map_err(|e| error(&e))
}

/// Draws the Q contours of the Navigation2D run `run_dir` from its newest intact checkpoint
/// into `RUN_DIR/plots/q_contours.png`; `None` for runs of other envs.
pub fn plot_run_q_contours(run_dir: &Path) -> Result<Option<PathBuf>, String> {
    let config = Config::load(&run_dir.join("config.toml")).map_err(|e| e.to_string())?;
    if !hiu_envs::env_facts(&config.env.name).state_plane {
        return Ok(None);
    }
    let (spec, policy, tasks) = nets_of(&config).map_err(|e| e.to_string())?;
    let q = QNet::for_policy(&policy);
    let (_, nets) = newest_checkpoint_nets(run_dir, &policy, &q)?;
    let out = run_dir.join("plots").join(Q_CONTOURS_FILE);
    let params = (&nets.policy[..], [&nets.q[0][..], &nets.q[1][..]]);
    plot_q_contours(&out, &policy, &q, params, &spec, &tasks)?;
    Ok(Some(out))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contours_of_a_plane_are_straight_lines_at_the_level() {
        // v = a_x: the level set of 0.27 is the vertical line a_x = 0.27, one segment per row
        // of cells.
        let values: Vec<f64> = (0..GRID * GRID).map(|k| grid_action(k / GRID)).collect();
        let segments = contour_segments(&values, 0.27);
        assert_eq!(segments.len(), GRID - 1);
        for s in &segments {
            for (x, _) in s {
                assert!((x - 0.27).abs() < 1e-12, "{x}");
            }
        }
        assert_eq!(palette(0.0), RGBColor(68, 1, 84));
        assert_eq!(palette(1.0), RGBColor(253, 231, 37));
    }
}
