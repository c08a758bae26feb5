//! `hiu report DIR`: per env of a sweep's run folders the paper's learning-curve figure (one
//! panel per task: HIUSAC-1, HIUSAC-2 and single-task SAC trained on that task) and its table
//! of final returns, and the final evaluations of the runs that made one; per env, budget and,
//! where the runs differ in other settings, each combination of them (`settings.rs`). A pure
//! function of each run's `config.toml`, `progress.csv` and `final_eval_episodes.csv`.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::{Path, PathBuf};

use hiu_shared::EnvSpec;

use super::convergence::convergence_table;
use super::departures::departures_line;
use super::failures::{failure_table, learned_returns};
use super::report_run::Run;
use super::reuse_table::reuse_table;
use super::run_list::run_table;
use crate::plots::baselines::{baseline_row, baseline_scores, Baseline};
use crate::plots::curves::{draw_panels, method_colour, Curve, Panel, Series};
use crate::plots::settings::by_setting;
use crate::plots::statistics::{cell, final_value, mean_std, FINAL_EVALUATIONS};
use hiu_algo::tasks::task_label;
use hiu_config::Algo;

/// A method of the report's rows: HIU-SAC, or SAC trained on one env task.
#[derive(Clone, Copy, PartialEq)]
enum Method {
    Hiu(Algo),
    Sac,
}

/// Writes the report of the run folders in `dir` to `out`, its figures into `figures/` beside it.
pub fn write_report(dir: &Path, out: &Path) -> Result<(), String> {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| format!("cannot read {}: {e}", dir.display()))?
        .filter_map(|e| Some(e.ok()?.path()))
        .filter(|p| p.join("config.toml").is_file())
        .collect();
    entries.sort();
    let mut sections: BTreeMap<(usize, usize), Vec<Run>> = BTreeMap::new();
    let mut unreadable = Vec::new();
    for path in entries {
        let name = path
            .file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned());
        match Run::read(&path, name.clone()) {
            Ok(run) => {
                let env = hiu_envs::ENV_NAMES
                    .iter()
                    .position(|&e| e == run.config.env.name);
                let key = (env.unwrap_or(usize::MAX), run.config.total_env_steps());
                sections.entry(key).or_default().push(run);
            }
            Err(e) => unreadable.push(format!("- `{name}`: {e}")),
        }
    }
    let mut text = format!(
        "# Results of {}\n\nFinal return: per run the mean of its last {FINAL_EVALUATIONS} \
         evaluations (iteration 1 on), then mean ± sample std (n - 1) over runs (seeds), or \
         \"(n = 1)\" for a single run. Curves: mean over runs with the paper's 80% band, \
         mean ± 1.282 std / sqrt(n) (population std). The ratio divides by single-task \
         SAC trained on that task; with negative returns a ratio above 1 is worse. The \
         untrained row is every shown run's evaluation before training (iteration 0); the \
         zero-action and random rows are the evaluation protocol of every seed in the section \
         (their start states) with every action 0 and with actions drawn uniformly from the \
         action box, mean ± std over all those episodes. Where doing nothing succeeds on more \
         than 5% of those starts, a success cell also gives its mean net of that floor.\n",
        dir.display()
    );
    let figures = out.parent().unwrap_or(Path::new("")).join("figures");
    for runs in sections.into_values() {
        let complete: Vec<&Run> = runs.iter().filter(|r| r.complete()).collect();
        let reuse = reuse_table(&complete);
        let settings = by_setting(runs, |r| &r.config);
        let several = settings.len() > 1;
        for (n, (setting, runs)) in settings.iter().enumerate() {
            let setting = several.then(|| (n + 1, setting.as_str()));
            text.push_str(&section(runs, setting, &figures)?);
        }
        text.push_str(&reuse);
    }
    if !unreadable.is_empty() {
        text.push_str(&format!(
            "\n## Unreadable run folders\n\n{}\n",
            unreadable.join("\n")
        ));
    }
    std::fs::write(out, text).map_err(|e| format!("cannot write {}: {e}", out.display()))
}

/// The report of one env at one budget, and of its `setting` (number and label) where the
/// runs at that budget differ in settings: figure, table of final returns, runs.
fn section(runs: &[Run], setting: Option<(usize, &str)>, figures: &Path) -> Result<String, String> {
    let (spec, config) = (&runs[0].spec, &runs[0].config);
    let steps = config.total_env_steps();
    let mut text = match setting {
        None => format!("\n## {} ({steps} env steps)\n\n", spec.id),
        Some((n, label)) => format!(
            "\n## {} ({steps} env steps), setting {n}: {label}\n\n",
            spec.id
        ),
    };
    text.push_str(&departures_line(config)?);
    let unfinished: Vec<&str> = runs
        .iter()
        .filter(|r| !r.complete())
        .map(|r| r.name.as_str())
        .collect();
    if !unfinished.is_empty() {
        let list = unfinished
            .iter()
            .map(|n| format!("`{n}`"))
            .collect::<Vec<_>>()
            .join(", ");
        writeln!(
            text,
            "Not complete, left out of the figure and table: {list}.\n"
        )
        .unwrap();
    }
    let complete: Vec<&Run> = runs.iter().filter(|r| r.complete()).collect();
    // Compound first, then each composable task, as in the paper's figures.
    let order: Vec<usize> = std::iter::once(spec.compound_index())
        .chain(0..spec.compound_index())
        .collect();
    let figure = match setting {
        None => format!("{}-{steps}.png", hiu_shared::file::name_part(&spec.id)),
        Some((n, _)) => format!(
            "{}-{steps}-setting-{n}.png",
            hiu_shared::file::name_part(&spec.id)
        ),
    };
    let panels = order
        .iter()
        .map(|&task| panel(&complete, spec, task))
        .collect::<Vec<_>>();
    if !complete.is_empty() {
        draw_panels(&panels, &figures.join(&figure))?;
        writeln!(text, "![{} learning curves](figures/{figure})\n", spec.id).unwrap();
    }
    text.push_str(hiu_envs::env_facts(&spec.id).success_note);
    text.push_str("| task | method | runs | final return | length | success | ratio to SAC |\n|---|---|---|---|---|---|---|\n");
    // An external env cannot be stepped here: its random row is the Python baseline's.
    let baselines = match config.env.external {
        true => Vec::new(),
        false => [Baseline::ZeroAction, Baseline::UniformRandom]
            .into_iter()
            .map(|b| Ok((b, baseline_scores(b, runs.iter().map(|r| &r.config))?)))
            .collect::<Result<Vec<_>, String>>()?,
    };
    for &task in &order {
        let floor = baselines
            .iter()
            .find(|(b, _)| *b == Baseline::ZeroAction)
            .and_then(|(_, scores)| scores[task].success);
        text.push_str(&task_rows(&complete, spec, task, floor));
        for (baseline, scores) in &baselines {
            text.push_str(&baseline_row(*baseline, spec, task, &scores[task]));
        }
    }
    if baselines.is_empty() {
        text.push_str(
            "\nNo random-policy row: the env is external (`python -m hiu_actor.baseline` gives \
             one by the evaluator's protocol).\n",
        );
    }
    text.push_str(&failures(&complete, spec, &order));
    text.push_str(&convergence_table(&panels, config.train.iterations));
    text.push_str(&final_evaluations(&complete, spec, &order));
    text.push_str(&run_table(runs));
    Ok(text)
}

/// The failure table of env `spec` where it defines a learned return: per task and method, the
/// runs whose final return stays below it.
fn failures(runs: &[&Run], spec: &EnvSpec, order: &[usize]) -> String {
    let Some(learned) = learned_returns(spec) else {
        return String::new();
    };
    let returns = |task| format!("return_{}", task_label(spec, task));
    let groups = (order.iter())
        .flat_map(|&task| METHODS.map(|method| (task, method)))
        .filter_map(|(task, method)| {
            let finals = finals(&group(runs, method, task), &returns(task))?;
            let task_name = spec.task_names[task].clone();
            let method = label(method, spec, task);
            Some((task_name, method, learned[task], finals))
        });
    failure_table(groups)
}

/// The runs of `method` that learned env task `task` (all HIU-SAC runs of the algorithm).
fn group<'a>(runs: &[&'a Run], method: Method, task: usize) -> Vec<&'a Run> {
    let fits = |r: &Run| match method {
        Method::Hiu(algo) => r.config.run.algo == algo,
        Method::Sac => r.sac_task == Some(task),
    };
    runs.iter().copied().filter(|r| fits(r)).collect()
}

const METHODS: [Method; 3] = [
    Method::Hiu(Algo::HiuSac1),
    Method::Hiu(Algo::HiuSac2),
    Method::Sac,
];

fn label(method: Method, spec: &EnvSpec, task: usize) -> String {
    match method {
        Method::Hiu(algo) => algo.name().to_string(),
        Method::Sac => format!("sac (trained on {})", spec.task_names[task]),
    }
}

fn panel(runs: &[&Run], spec: &EnvSpec, task: usize) -> Panel {
    let column = format!("return_{}", task_label(spec, task));
    let series = METHODS
        .iter()
        .map(|&method| Series {
            label: label(method, spec, task),
            colour: method_colour(match method {
                Method::Hiu(algo) => algo.name(),
                Method::Sac => "sac",
            }),
            runs: group(runs, method, task)
                .iter()
                .filter_map(|r| {
                    Some(Curve {
                        env_steps: r.env_steps(),
                        values: r.values(&column)?,
                    })
                })
                .collect(),
        })
        .collect();
    Panel {
        title: spec.task_names[task].clone(),
        series,
    }
}

/// Per run of `runs` the final value of `column`; `None` unless every run has it filled.
fn finals(runs: &[&Run], column: &str) -> Option<Vec<f64>> {
    runs.iter()
        .map(|r| r.values(column).map(|v| final_value(&v)))
        .collect()
}

/// The table of the final evaluations (`eval.final_episodes`) that complete runs made: per task
/// and method the runs that have one, the episodes each scored, and mean ± std over those runs
/// of each run's mean return and success fraction. Empty when no run made one; a run whose file
/// cannot be read is named under the table.
fn final_evaluations(runs: &[&Run], spec: &EnvSpec, order: &[usize]) -> String {
    let evaluated = |r: &&Run| matches!(r.final_eval, Ok(Some(_)));
    let damaged: Vec<String> = runs
        .iter()
        .filter_map(|r| r.final_eval.as_ref().err())
        .map(|e| format!("- {e}"))
        .collect();
    if !runs.iter().any(evaluated) && damaged.is_empty() {
        return String::new();
    }
    let mut text = String::from(
        "\nFinal evaluation of the runs that made one (`eval.final_episodes`, \
         `final_eval_episodes.csv`): each run's final policy over more episodes per task than \
         an iteration's evaluation (its starts and more); mean ± sample std over runs of each \
         run's mean.\n\n\
         | task | method | runs | episodes per run | return | length | success |\n|---|---|---|---|---|---|---|\n",
    );
    for &task in order {
        for method in METHODS {
            let scores: Vec<_> = group(runs, method, task)
                .into_iter()
                .filter_map(|r| Some(r.final_eval.as_ref().ok()?.as_ref()?.tasks[task]))
                .collect();
            if scores.is_empty() {
                continue;
            }
            let returns: Vec<f64> = scores.iter().map(|s| s.mean_return).collect();
            let success: Option<Vec<f64>> = scores.iter().map(|s| s.success).collect();
            let length: Option<Vec<f64>> = scores.iter().map(|s| s.mean_steps).collect();
            let (fewest, most) = scores.iter().fold((usize::MAX, 0), |(lo, hi), s| {
                (lo.min(s.episodes), hi.max(s.episodes))
            });
            let episodes = match fewest == most {
                true => most.to_string(),
                false => format!("{fewest}-{most}"),
            };
            writeln!(
                text,
                "| {} | {} | {} | {episodes} | {} | {} | {} |",
                spec.task_names[task],
                label(method, spec, task),
                scores.len(),
                cell(mean_std(&returns)),
                length.map_or("–".into(), |v| length_cell(&v)),
                success.map_or("–".into(), |v| cell(mean_std(&v)))
            )
            .unwrap();
        }
    }
    if !damaged.is_empty() {
        writeln!(
            text,
            "\nFinal evaluations not read:\n{}",
            damaged.join("\n")
        )
        .unwrap();
    }
    text
}

/// The table rows of env task `task`: each method, then the untrained policies.
fn task_rows(runs: &[&Run], spec: &EnvSpec, task: usize, floor: Option<f64>) -> String {
    let name = &spec.task_names[task];
    let returns = format!("return_{}", task_label(spec, task));
    let success = format!("success_{}", task_label(spec, task));
    let lengths = format!("length_{}", task_label(spec, task));
    let sac = finals(&group(runs, Method::Sac, task), &returns).filter(|v| !v.is_empty());
    let mut text = String::new();
    let mut shown = Vec::new();
    for method in METHODS {
        let members = group(runs, method, task);
        let Some(values) = finals(&members, &returns).filter(|v| !v.is_empty()) else {
            continue;
        };
        shown.extend(members.iter().copied());
        let (mean, std) = mean_std(&values);
        let success = finals(&members, &success).map_or("–".into(), |v| success_cell(&v, floor));
        let length = finals(&members, &lengths).map_or("–".into(), |v| length_cell(&v));
        let ratio = match (&sac, method) {
            (Some(sac), Method::Hiu(_)) => format!("{:.3}", mean / mean_std(sac).0),
            _ => "–".to_string(),
        };
        let label = label(method, spec, task);
        let n = values.len();
        writeln!(
            text,
            "| {name} | {label} | {n} | {} | {length} | {success} | {ratio} |",
            cell((mean, std))
        )
        .unwrap();
    }
    let untrained: Option<Vec<f64>> = shown
        .iter()
        .map(|r| r.values(&returns).map(|v| v[0]))
        .collect();
    if let Some(values) = untrained.filter(|v| !v.is_empty()) {
        let n = values.len();
        let value = cell(mean_std(&values));
        writeln!(
            text,
            "| {name} | untrained (iteration 0) | {n} | {value} | – | – | – |"
        )
        .unwrap();
    }
    text
}

/// The mean episode length of runs whose final lengths are `values`, whole steps.
fn length_cell(values: &[f64]) -> String {
    format!("{:.0}", mean_std(values).0)
}

/// Doing nothing succeeding on more than this fraction of the starts makes a success cell
/// give its mean net of that floor too.
const NET_OF_FLOOR_ABOVE: f64 = 0.05;

/// The success cell of runs whose success fractions are `values`, beside the zero action's
/// `floor` on the same starts.
fn success_cell(values: &[f64], floor: Option<f64>) -> String {
    let (mean, std) = mean_std(values);
    match floor {
        Some(floor) if floor > NET_OF_FLOOR_ABOVE => {
            format!("{} (net {:+.2})", cell((mean, std)), mean - floor)
        }
        _ => cell((mean, std)),
    }
}

#[cfg(test)]
mod tests {
    use super::success_cell;

    #[test]
    fn success_is_given_net_of_a_do_nothing_floor_above_5_percent() {
        // Three runs at 0.10, 0.20, 0.30: mean 0.20, sample std 0.10.
        let runs = [0.1, 0.2, 0.3];
        assert_eq!(success_cell(&runs, None), "0.20 ± 0.10");
        assert_eq!(success_cell(&runs, Some(0.05)), "0.20 ± 0.10");
        assert_eq!(success_cell(&runs, Some(0.3)), "0.20 ± 0.10 (net -0.10)");
        assert_eq!(success_cell(&[0.5], Some(0.25)), "0.50 (n = 1) (net +0.25)");
    }

    #[test]
    fn a_gymnasium_id_makes_a_plain_figure_name() {
        use hiu_shared::file::name_part;
        assert_eq!(name_part("gymnasium:Reacher-v5"), "gymnasium-Reacher-v5");
        assert_eq!(name_part("a/b c"), "a-b-c");
        assert_eq!(name_part("navigation2d"), "navigation2d");
    }
}
