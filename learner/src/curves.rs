//! Learning curves (paper Fig. 4a and 5): per task, the mean return of each method over its
//! runs (seeds) against env steps, with the paper's 80% band, mean +- 1.282 std / sqrt(n).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;

use crate::config::Config;

/// Where the text font is read from: Debian's fonts-dejavu-core, part of this project's
/// machines (and of most Linux desktops).
pub const FONT_PATH: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

/// Registers the font for plotters once per process.
pub(crate) fn font() -> Result<(), String> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            let bytes = std::fs::read(FONT_PATH).map_err(|e| {
                format!("cannot read the plot font {FONT_PATH} ({e}); install fonts-dejavu-core")
            })?;
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
                .map_err(|_| format!("{FONT_PATH} is not a usable font"))
        })
        .clone()
}

/// One run's curves: env steps, then per progress.csv return column its values.
struct RunCurves {
    algo: String,
    env: String,
    env_steps: Vec<f64>,
    returns: BTreeMap<String, Vec<f64>>,
}

fn read_run(dir: &Path) -> Result<RunCurves, String> {
    let config = Config::load(&dir.join("config.toml")).map_err(|e| e.to_string())?;
    let path = dir.join("progress.csv");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| format!("{} is empty", path.display()))?
        .split(',')
        .collect();
    let column = |name: &str| header.iter().position(|&c| c == name);
    let steps_col =
        column("env_steps").ok_or_else(|| format!("{} has no env_steps column", path.display()))?;
    let return_cols: Vec<(String, usize)> = header
        .iter()
        .enumerate()
        .filter(|(_, c)| c.starts_with("return_"))
        .map(|(i, c)| (c.to_string(), i))
        .collect();
    let mut run = RunCurves {
        algo: config.run.algo.name().to_string(),
        env: config.env.name.clone(),
        env_steps: Vec::new(),
        returns: return_cols
            .iter()
            .map(|(c, _)| (c.clone(), Vec::new()))
            .collect(),
    };
    for (n, line) in lines.enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        let parse = |i: usize| -> Result<f64, String> {
            cells
                .get(i)
                .and_then(|c| c.parse().ok())
                .ok_or_else(|| format!("{} line {}: bad value", path.display(), n + 2))
        };
        run.env_steps.push(parse(steps_col)?);
        for (name, i) in &return_cols {
            run.returns
                .get_mut(name)
                .expect("column listed")
                .push(parse(*i)?);
        }
    }
    Ok(run)
}

const COLOURS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// The colour a method is drawn in, fixed per method so figures agree with each other.
pub fn method_colour(algo: &str) -> RGBColor {
    match algo {
        "hiusac-1" => COLOURS[0],
        "hiusac-2" => COLOURS[1],
        "sac" => COLOURS[2],
        _ => COLOURS[3],
    }
}

/// Draws one panel per task (compound first) for the runs in `dirs` into `out`.
pub fn plot_learning_curves(dirs: &[PathBuf], out: &Path) -> Result<(), String> {
    if dirs.is_empty() {
        return Err("no run folders given".into());
    }
    font()?;
    let runs = dirs
        .iter()
        .map(|d| read_run(d))
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(other) = runs.iter().find(|r| r.env != runs[0].env) {
        return Err(format!(
            "runs of different environments ({} and {}) do not share a plot",
            runs[0].env, other.env
        ));
    }
    let mut methods: BTreeMap<&str, Vec<&RunCurves>> = BTreeMap::new();
    for run in &runs {
        methods.entry(run.algo.as_str()).or_default().push(run);
    }
    let mut tasks: Vec<String> = runs[0].returns.keys().cloned().collect();
    tasks.sort_by_key(|t| (t != "return_compound", t.clone()));

    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .map_err(|e| format!("cannot create {}: {e}", parent.display()))?;
    }
    let error = |e: &dyn std::fmt::Display| format!("cannot draw {}: {e}", out.display());
    let root = BitMapBackend::new(out, (560 * tasks.len() as u32, 460)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| error(&e))?;
    for (panel, task) in root.split_evenly((1, tasks.len())).iter().zip(&tasks) {
        // Per method: the common length of its runs, the mean and the 80% band.
        let mut curves = Vec::new();
        for (algo, group) in &methods {
            let len = group.iter().map(|r| r.env_steps.len()).min().unwrap_or(0);
            let n = group.len() as f64;
            let points: Vec<(f64, f64, f64)> = (0..len)
                .map(|i| {
                    let values: Vec<f64> = group.iter().map(|r| r.returns[task][i]).collect();
                    let mean = values.iter().sum::<f64>() / n;
                    let std = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
                    let half = 1.282 * std / n.sqrt();
                    (group[0].env_steps[i], mean - half, mean + half)
                })
                .collect();
            curves.push((*algo, group.len(), points));
        }
        let all = curves.iter().flat_map(|(_, _, p)| p.iter());
        let (mut x_max, mut y_min, mut y_max) = (1.0f64, f64::INFINITY, f64::NEG_INFINITY);
        for &(x, lo, hi) in all {
            x_max = x_max.max(x);
            y_min = y_min.min(lo);
            y_max = y_max.max(hi);
        }
        let pad = ((y_max - y_min) * 0.05).max(1e-6);
        let title = task.trim_start_matches("return_").replace('_', " ");
        let mut chart = ChartBuilder::on(panel)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..x_max, (y_min - pad)..(y_max + pad))
            .map_err(|e| error(&e))?;
        chart
            .configure_mesh()
            .x_desc("env steps")
            .y_desc("return")
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .draw()
            .map_err(|e| error(&e))?;
        for (algo, n, points) in &curves {
            let colour = method_colour(algo);
            let band: Vec<(f64, f64)> = points
                .iter()
                .map(|&(x, lo, _)| (x, lo))
                .chain(points.iter().rev().map(|&(x, _, hi)| (x, hi)))
                .collect();
            chart
                .draw_series([Polygon::new(band, colour.mix(0.2).filled())])
                .map_err(|e| error(&e))?;
            let mean = points.iter().map(|&(x, lo, hi)| (x, (lo + hi) / 2.0));
            chart
                .draw_series(LineSeries::new(mean, colour.stroke_width(2)))
                .map_err(|e| error(&e))?
                .label(format!("{algo} ({n} runs)"))
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(3))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::LowerRight)
            .draw()
            .map_err(|e| error(&e))?;
    }
    root.present().map_err(|e| error(&e))
}
