//! Learning curves (paper Fig. 4a and 5): per task, the mean return of each method over its
//! runs (seeds) against env steps, with the paper's 80% band, mean +- 1.282 std / sqrt(n).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;

use hiu_shared::EnvSpec;

use hiu_algo::tasks::build_policy;
use hiu_config::{Algo, Config};
use hiu_run::progress::ProgressTable;
use hiu_run::progress_file::PROGRESS_FILE;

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
    /// The method's legend: the algorithm, and for SAC the task it trained on (runs of SAC on
    /// different tasks are different methods, not seeds of one).
    label: String,
    env: String,
    env_steps: Vec<f64>,
    returns: BTreeMap<String, Vec<f64>>,
    /// The `return_*` columns in progress.csv's order: compound, then the env's tasks in order.
    columns: Vec<String>,
}

/// The env spec of a run's config, and for SAC the env task it trains on.
pub(crate) fn spec_and_sac_task(config: &Config) -> Result<(EnvSpec, Option<usize>), String> {
    // The config's own spec: an external env's run has no env here to build.
    let spec = config.env.spec().map_err(|e| e.to_string())?;
    let (_, tasks) = build_policy(config, &spec).map_err(|e| e.to_string())?;
    let sac_task = (config.run.algo == Algo::Sac).then(|| tasks.columns[0]);
    Ok((spec, sac_task))
}

fn read_run(dir: &Path) -> Result<RunCurves, String> {
    let config = Config::load(&dir.join("config.toml")).map_err(|e| e.to_string())?;
    let path = dir.join(PROGRESS_FILE);
    let (spec, sac_task) = spec_and_sac_task(&config)?;
    let table = ProgressTable::read(&path)?.with_current_names(&spec);
    let at = |e: String| format!("{}: {e}", path.display());
    let mut returns = BTreeMap::new();
    let columns: Vec<String> = table
        .header
        .iter()
        .filter(|c| c.starts_with("return_"))
        .cloned()
        .collect();
    for name in &columns {
        returns.insert(name.clone(), table.numbers(name).map_err(at)?);
    }
    let algo = config.run.algo.name().to_string();
    let label = match sac_task {
        Some(task) => format!("sac (trained on {})", spec.task_names[task]),
        None => algo.clone(),
    };
    Ok(RunCurves {
        algo,
        label,
        env: config.env.name.clone(),
        env_steps: table.numbers("env_steps").map_err(at)?,
        returns,
        columns,
    })
}

/// One run's values of one task against env steps.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    pub env_steps: Vec<f64>,
    pub values: Vec<f64>,
}

/// One method in a panel: its runs (seeds), drawn as their mean and 80% band.
pub struct Series {
    pub label: String,
    pub colour: RGBColor,
    pub runs: Vec<Curve>,
}

/// One task's panel.
pub struct Panel {
    pub title: String,
    pub series: Vec<Series>,
}

/// Over the runs' common length, at the first run's env steps: (env steps, mean - h, mean + h)
/// with h = 1.282 std / sqrt(n) (std over the n runs, population form), the paper's 80% band.
pub fn band(runs: &[Curve]) -> Vec<(f64, f64, f64)> {
    let len = runs.iter().map(|r| r.values.len()).min().unwrap_or(0);
    let n = runs.len() as f64;
    (0..len)
        .map(|i| {
            let values: Vec<f64> = runs.iter().map(|r| r.values[i]).collect();
            let mean = values.iter().sum::<f64>() / n;
            let std = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
            let half = 1.282 * std / n.sqrt();
            (runs[0].env_steps[i], mean - half, mean + half)
        })
        .collect()
}

const COLOURS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// The colours of SAC trained on a second, third ... task in one figure.
pub const SAC_FURTHER_TASKS: [RGBColor; 3] =
    [COLOURS[3], RGBColor(255, 127, 14), RGBColor(140, 86, 75)];

/// The colour a method is drawn in, fixed per method so figures agree with each other.
pub fn method_colour(algo: &str) -> RGBColor {
    match algo {
        "hiusac-1" => COLOURS[0],
        "hiusac-2" => COLOURS[1],
        "sac" => COLOURS[2],
        _ => COLOURS[3],
    }
}

/// Draws one panel per task (compound first) for the runs in `dirs` into `out`, the runs of
/// each algorithm combined as seeds.
pub fn plot_learning_curves(dirs: &[PathBuf], out: &Path) -> Result<(), String> {
    if dirs.is_empty() {
        return Err("no run folders given".into());
    }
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
        methods.entry(run.label.as_str()).or_default().push(run);
    }
    // SAC on its first task in SAC's colour, on further tasks in the colours no method owns.
    let mut spare = SAC_FURTHER_TASKS.into_iter().cycle();
    let mut sac_seen = false;
    let colours: Vec<RGBColor> = methods
        .values()
        .map(|group| match group[0].algo.as_str() {
            "sac" if sac_seen => spare.next().expect("cycle"),
            algo => {
                sac_seen |= algo == "sac";
                method_colour(algo)
            }
        })
        .collect();
    let tasks = panel_columns(&runs[0].columns);
    let panels: Vec<Panel> = tasks
        .iter()
        .map(|task| Panel {
            title: task.trim_start_matches("return_").replace('_', " "),
            series: methods
                .iter()
                .zip(&colours)
                .map(|((label, group), &colour)| Series {
                    label: label.to_string(),
                    colour,
                    runs: group
                        .iter()
                        .map(|r| Curve {
                            env_steps: r.env_steps.clone(),
                            values: r.returns[task].clone(),
                        })
                        .collect(),
                })
                .collect(),
        })
        .collect();
    draw_panels(&panels, out)
}

/// Draws `panels` side by side into PNG `out`: per series its mean line and 80% band (`band`).
pub fn draw_panels(panels: &[Panel], out: &Path) -> Result<(), String> {
    font()?;
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .map_err(|e| format!("cannot create {}: {e}", parent.display()))?;
    }
    let error = |e: &dyn std::fmt::Display| format!("cannot draw {}: {e}", out.display());
    let root = BitMapBackend::new(out, (560 * panels.len().max(1) as u32, 460)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| error(&e))?;
    for (area, panel) in root
        .split_evenly((1, panels.len().max(1)))
        .iter()
        .zip(panels)
    {
        draw_panel(area, panel).map_err(|e| error(&e))?;
    }
    root.present().map_err(|e| error(&e))
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// The panels' columns: compound first, then the env's tasks in progress.csv's order (the
/// env's), as the report draws them.
fn panel_columns(columns: &[String]) -> Vec<String> {
    let mut tasks = columns.to_vec();
    // A stable sort: the tasks keep their order.
    tasks.sort_by_key(|t| t != "return_compound");
    tasks
}

/// Decimals that tell apart the y labels of an axis spanning `span`: plotters puts about ten
/// labels on it, so its steps are about a tenth of the span (a frozen reuse's flat panels span
/// a few units, and whole numbers would label them all alike).
fn tick_decimals(span: f64) -> usize {
    let step = span / 10.0;
    match step.is_finite() && step > 0.0 {
        true => (-step.log10().floor()).clamp(0.0, 6.0) as usize,
        false => 0,
    }
}

fn draw_panel(area: &Area, panel: &Panel) -> Result<(), String> {
    let text = |e: &dyn std::fmt::Display| e.to_string();
    let curves: Vec<_> = panel
        .series
        .iter()
        .filter(|s| !s.runs.is_empty())
        .map(|s| (s, band(&s.runs)))
        .collect();
    let (mut x_max, mut y_min, mut y_max) = (1.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, lo, hi) in curves.iter().flat_map(|(_, p)| p.iter()) {
        x_max = x_max.max(x);
        y_min = y_min.min(lo);
        y_max = y_max.max(hi);
    }
    if !y_min.is_finite() {
        (y_min, y_max) = (0.0, 1.0);
    }
    // A flat curve (a frozen policy's return) gets a margin of a thousandth of its value, not
    // a span too narrow to label.
    let magnitude = y_max.abs().max(y_min.abs());
    let pad = ((y_max - y_min) * 0.05).max(1e-3 * magnitude).max(1e-6);
    let decimals = tick_decimals(y_max - y_min + 2.0 * pad);
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x_max, (y_min - pad)..(y_max + pad))
        .map_err(|e| text(&e))?;
    chart
        .configure_mesh()
        .x_desc("env steps")
        .y_desc("return")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.decimals$}"))
        .draw()
        .map_err(|e| text(&e))?;
    for (series, points) in &curves {
        let colour = series.colour;
        let band: Vec<(f64, f64)> = points
            .iter()
            .map(|&(x, lo, _)| (x, lo))
            .chain(points.iter().rev().map(|&(x, _, hi)| (x, hi)))
            .collect();
        chart
            .draw_series([Polygon::new(band, colour.mix(0.2).filled())])
            .map_err(|e| text(&e))?;
        let mean = points.iter().map(|&(x, lo, hi)| (x, (lo + hi) / 2.0));
        chart
            .draw_series(LineSeries::new(mean, colour.stroke_width(2)))
            .map_err(|e| text(&e))?
            .label(format!("{} ({} runs)", series.label, series.runs.len()))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(|e| text(&e))
}

#[cfg(test)]
mod tests {
    use super::{panel_columns, tick_decimals};

    #[test]
    fn panels_put_compound_first_and_the_tasks_in_env_order() {
        let names = |n: &[&str]| n.iter().map(|s| format!("return_{s}")).collect::<Vec<_>>();
        let env_order = names(&["compound", "left", "right", "down", "up"]);
        assert_eq!(panel_columns(&env_order), env_order);
        let compound_last = names(&["x", "y", "compound"]);
        assert_eq!(
            panel_columns(&compound_last),
            names(&["compound", "x", "y"])
        );
    }

    #[test]
    fn y_labels_get_the_decimals_their_steps_need() {
        assert_eq!(tick_decimals(500.0), 0);
        assert_eq!(tick_decimals(10.0), 0);
        assert_eq!(tick_decimals(2.5), 1);
        assert_eq!(tick_decimals(0.5), 2);
        assert_eq!(tick_decimals(0.0), 0);
        assert_eq!(tick_decimals(f64::NAN), 0);
    }
}
