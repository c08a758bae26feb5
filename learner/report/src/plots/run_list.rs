//! The list of a report section's runs: each one's status, env steps, wall-clock and the
//! commit of the `hiu` that ran it.

use std::fmt::Write;

use super::report_run::Run;

/// Every run of a section: its status, env steps, wall-clock and the commit it was built from;
/// then how many record no commit.
pub(super) fn run_table(runs: &[Run]) -> String {
    let mut text = String::new();
    text.push_str(
        "\n| run | status | env steps | wall-clock (s) | built from |\n|---|---|---|---|---|\n",
    );
    for run in runs {
        let status = match run.iterations_done() {
            None => "not started".to_string(),
            Some(_) if run.complete() => "complete".to_string(),
            Some(i) => format!("partial ({i}/{} iterations)", run.config.train.iterations),
        };
        let env_steps = run
            .env_steps()
            .last()
            .map_or("–".into(), |s| format!("{s:.0}"));
        let wall = run.wall_s().map_or("–".into(), |w| format!("{w:.1}"));
        let commit = commit_of(run).map_or("**no commit**".into(), |c| format!("`{c}`"));
        writeln!(
            text,
            "| `{}` | {status} | {env_steps} | {wall} | {commit} |",
            run.name
        )
        .unwrap();
    }
    let unnamed = runs.iter().filter(|r| commit_of(r).is_none()).count();
    if unnamed > 0 {
        writeln!(
            text,
            "\n{unnamed} of {} runs record no commit (their `hiu` predates the stamp): the code \
             they ran cannot be named.",
            runs.len()
        )
        .unwrap();
    }
    text
}

/// The git commit (with `-dirty` for uncommitted sources) of the `hiu` that wrote a run's
/// config.toml, as its `run.version` records it.
fn commit_of(run: &Run) -> Option<&str> {
    let version = run.config.run.version.as_deref()?;
    version.split_once("(commit ")?.1.strip_suffix(')')
}
