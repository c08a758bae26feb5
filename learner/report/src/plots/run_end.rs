//! The pictures of a finished run: its learning curves and, for an env whose state is a point of
//! the plane (Navigation2D), the Q contours.

use super::curves::plot_learning_curves;
use super::q_contours::{plot_q_contours, Q_CONTOURS_FILE};
use hiu_run::session::Session;

/// Draws the pictures of `session`'s run into RUN_DIR/plots; returns a line for each picture
/// it could not draw (a picture is a convenience: a missing font must not fail a finished run).
pub fn draw_run_end(session: &Session) -> Vec<String> {
    let mut failed = Vec::new();
    let plots = session.run_dir.join("plots");
    let curves = plots.join("learning_curves.png");
    if let Err(e) = plot_learning_curves(std::slice::from_ref(&session.run_dir), &curves) {
        failed.push(format!("no learning-curve plot: {e}"));
    }
    if hiu_envs::env_facts(&session.spec.id).state_plane {
        let agent = &session.trainer.agent;
        let params = (
            &agent.policy_params[..],
            [&agent.q_params[0][..], &agent.q_params[1][..]],
        );
        let out = plots.join(Q_CONTOURS_FILE);
        let drawn = plot_q_contours(
            &out,
            &agent.policy,
            &agent.q,
            params,
            &session.spec,
            &session.tasks,
        );
        if let Err(e) = drawn {
            failed.push(format!("no Q-contour plot: {e}"));
        }
    }
    failed
}
