//! A run's final evaluation as `hiu report` reads it: RUN_DIR/final_eval_episodes.csv, which a
//! finished run writes when its config asks for `eval.final_episodes`, reduced to each env
//! task's mean return and success fraction. The report quotes it beside the mean of the last
//! in-training evaluations, which score the same few starts every iteration.

use std::path::Path;

use hiu_shared::EnvSpec;

use hiu_run::final_eval::FINAL_EVAL_EPISODES_FILE;

/// One env task's episodes of a final evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskScore {
    pub episodes: usize,
    pub mean_return: f64,
    /// The mean episode length in steps (`None` in a file without a steps column).
    pub mean_steps: Option<f64>,
    /// The fraction of its episodes that succeeded (`None`: the env defines no success).
    pub success: Option<f64>,
}

/// A final evaluation: per env task (env order) its score.
#[derive(Debug, PartialEq)]
pub struct FinalEvaluation {
    pub tasks: Vec<TaskScore>,
}

impl FinalEvaluation {
    /// The final evaluation in run folder `dir` of an env with `spec`; `None` if the run has
    /// none. Every env task must have episodes, every row its cells and a known task.
    pub fn read(dir: &Path, spec: &EnvSpec) -> Result<Option<Self>, String> {
        let path = dir.join(FINAL_EVAL_EPISODES_FILE);
        if !path.exists() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        Self::parse(&text, spec)
            .map(Some)
            .map_err(|e| format!("{}: {e}", path.display()))
    }

    fn parse(text: &str, spec: &EnvSpec) -> Result<Self, String> {
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().ok_or("empty file")?.split(',').collect();
        let at = |name: &str| {
            header
                .iter()
                .position(|&c| c == name)
                .ok_or_else(|| format!("no {name} column"))
        };
        let (task_at, return_at, success_at) = (at("task")?, at("return")?, at("success")?);
        let steps_at = at("steps").ok();
        // Per env task: episodes, summed return, successes, episodes with a success value.
        let mut sums = vec![(0usize, 0.0f64, 0usize, 0usize); spec.n_tasks()];
        let mut steps = vec![0.0f64; spec.n_tasks()];
        for (n, line) in lines.enumerate() {
            let row = n + 2;
            let cells: Vec<&str> = line.split(',').collect();
            if cells.len() != header.len() {
                return Err(format!(
                    "line {row}: {} cells, the header has {}",
                    cells.len(),
                    header.len()
                ));
            }
            let task = spec
                .task_names
                .iter()
                .position(|t| t == cells[task_at])
                .ok_or_else(|| {
                    format!("line {row}: no task \"{}\" in {}", cells[task_at], spec.id)
                })?;
            let total: f64 = cells[return_at]
                .parse()
                .map_err(|_| format!("line {row}: bad return \"{}\"", cells[return_at]))?;
            let success = match cells[success_at] {
                "" => None,
                "0" => Some(false),
                "1" => Some(true),
                other => return Err(format!("line {row}: bad success \"{other}\"")),
            };
            if let Some(at) = steps_at {
                let n: usize = cells[at]
                    .parse()
                    .map_err(|_| format!("line {row}: bad steps \"{}\"", cells[at]))?;
                steps[task] += n as f64;
            }
            let sum = &mut sums[task];
            sum.0 += 1;
            sum.1 += total;
            if let Some(s) = success {
                sum.2 += s as usize;
                sum.3 += 1;
            }
        }
        let tasks = sums
            .iter()
            .zip(&spec.task_names)
            .zip(&steps)
            .map(
                |((&(episodes, total, successes, decided), name), steps)| match episodes {
                    0 => Err(format!("no episodes of task {name}")),
                    _ => Ok(TaskScore {
                        episodes,
                        mean_return: total / episodes as f64,
                        mean_steps: steps_at.map(|_| steps / episodes as f64),
                        success: (decided > 0).then(|| successes as f64 / decided as f64),
                    }),
                },
            )
            .collect::<Result<_, _>>()?;
        Ok(FinalEvaluation { tasks })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> EnvSpec {
        EnvSpec {
            id: "navigation2d".into(),
            obs_dim: 2,
            action_low: vec![-1.0; 2],
            action_high: vec![1.0; 2],
            task_names: vec!["x".into(), "y".into(), "compound".into()],
            horizon: 30,
        }
    }

    const HEADER: &str = "task,episode,steps,return,success,outcome\n";

    #[test]
    fn each_task_gets_its_mean_return_length_and_success_fraction() {
        let rows = "x,0,30,-10.0,1,\nx,1,10,-20.0,0,\ny,0,30,-5.5,0,\ncompound,0,7,-1,1,\n";
        let read = FinalEvaluation::parse(&format!("{HEADER}{rows}"), &spec()).unwrap();
        let score = |episodes, mean_return, steps, success| TaskScore {
            episodes,
            mean_return,
            mean_steps: Some(steps),
            success: Some(success),
        };
        assert_eq!(
            read.tasks,
            [
                score(2, -15.0, 20.0, 0.5),
                score(1, -5.5, 30.0, 0.0),
                score(1, -1.0, 7.0, 1.0)
            ]
        );
        // A file without a steps column (written before it) has no lengths.
        let old = "task,return,success\nx,1,0\ny,1,0\ncompound,1,0\n";
        let read = FinalEvaluation::parse(old, &spec()).unwrap();
        assert!(read.tasks.iter().all(|t| t.mean_steps.is_none()));
    }

    #[test]
    fn a_damaged_file_names_its_line() {
        let cases = [
            ("", "empty file"),
            ("task,return\n", "no success column"),
            (
                "task,return,success\nx,1\n",
                "line 2: 2 cells, the header has 3",
            ),
            (
                "task,return,success\nz,1,0\n",
                "line 2: no task \"z\" in navigation2d",
            ),
            (
                "task,return,success\nx,nan?,0\n",
                "line 2: bad return \"nan?\"",
            ),
            ("task,return,success\nx,1,2\n", "line 2: bad success \"2\""),
            (
                "task,return,success\nx,1,0\ny,1,0\n",
                "no episodes of task compound",
            ),
        ];
        for (text, expected) in cases {
            let error = FinalEvaluation::parse(text, &spec()).unwrap_err();
            assert_eq!(error, expected, "{text:?}");
        }
    }
}
