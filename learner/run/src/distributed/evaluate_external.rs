//! `hiu eval` of an external env's run: the learner cannot step the env, so it starts the
//! run's evaluator (the actor command with `--evaluate`, as training does), sends it the policy
//! once, and takes the episodes back. The start states are the run's, so an evaluation of the
//! final policy over `eval.final_episodes` episodes repeats the run's final evaluation.

use std::path::Path;
use std::time::{Duration, Instant};

use hiu_shared::wire::{Transport, LEARNER_NODE};

use super::claim::claim_prefix;
use super::eval_link::{EvalLink, Request, Scoring};
use super::external_eval::RESEND_EVERY;
use super::launcher::{evaluator_log, Launcher};
use crate::eval::EpisodeRecord;
use crate::run_lock::lock_run;
use hiu_config::Config;

/// How long a stopped evaluator gets to leave before it is killed.
const STOP_GRACE: Duration = Duration::from_secs(2);

/// The episodes (task by task, env order) of `scoring.policy` with weights `params`, run by the
/// evaluator of the external run in `run_dir` (whose config is `config`). Holds the run's lock
/// meanwhile: no learner may train there at the same time. Progress goes to `log`.
pub fn evaluate_external(
    run_dir: &Path,
    config: &Config,
    scoring: &Scoring,
    params: &[f32],
    log: &mut dyn FnMut(&str),
) -> Result<Vec<EpisodeRecord>, String> {
    let episodes = scoring.eval.episodes;
    let most = config.eval.episodes.max(config.eval.final_episodes);
    if episodes > most {
        return Err(format!(
            "--episodes {episodes}: an external run's evaluator answers at most {most} episodes \
             per task (the larger of eval.episodes and eval.final_episodes in {})",
            run_dir.join("config.toml").display()
        ));
    }
    let _lock = lock_run(run_dir).map_err(|e| e.to_string())?;
    let transport = Transport::create_for_run(run_dir)?;
    claim_prefix(&transport, log).map_err(|e| e.to_string())?;
    let node = transport.node(LEARNER_NODE)?;
    let mut link = EvalLink::open(&transport, &node, params.len())?;
    let mut only_evaluator = config.actors.clone();
    only_evaluator.count = 0;
    only_evaluator.max_restarts = 0;
    let mut launcher = Launcher::start(run_dir, &only_evaluator, config.run.seed, true)?;
    log(&format!(
        "evaluating on the run's evaluator (pid {}, log {}): {episodes} episodes per task",
        launcher.evaluator_pid().unwrap_or(0),
        evaluator_log(run_dir).display()
    ));
    link.set_evaluator(launcher.evaluator_pid());
    let result = answer(&mut link, &mut launcher, scoring, params, log);
    launcher.stop(STOP_GRACE, &mut || {});
    drop(link);
    drop(node);
    transport.remove_dead_nodes();
    if transport.live_node_names().is_empty() {
        transport.remove_files();
    }
    result
}

/// Sends the request (again every `RESEND_EVERY` until answered) and waits for its episodes,
/// as long as the evaluator runs.
fn answer(
    link: &mut EvalLink,
    launcher: &mut Launcher,
    scoring: &Scoring,
    params: &[f32],
    log: &mut dyn FnMut(&str),
) -> Result<Vec<EpisodeRecord>, String> {
    let request_id = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(1, |d| d.as_nanos() as u64);
    let request = Request {
        params,
        iteration: 0,
        grad_steps: 0,
        request_id,
        episodes: scoring.eval.episodes,
    };
    let mut sent: Option<Instant> = None;
    loop {
        if sent.is_none_or(|t| t.elapsed() >= RESEND_EVERY) {
            link.send(&request, scoring)?;
            sent = Some(Instant::now());
        }
        let mut lines = Vec::new();
        let exits = launcher.poll(&mut |line| lines.push(line));
        lines.iter().for_each(|line| log(line));
        if let Some(exit) = exits.first() {
            return Err(format!(
                "the evaluator (pid {}) {} before it answered",
                exit.pid, exit.description
            ));
        }
        let episodes = |_| scoring.eval.episodes;
        while let Some(answer) = link.receive(scoring.spec, scoring.eval.horizon, episodes)? {
            match answer.episodes {
                Ok(records) if answer.header.request_id == request_id => return Ok(records),
                Ok(_) => {}
                Err(why) => log(&format!(
                    "rejected an evaluation result from pid {}: {why}",
                    answer.header.evaluator_pid
                )),
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}
