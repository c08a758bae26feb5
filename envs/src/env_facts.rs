//! What reports and plots know of an env beyond its spec: when a task counts as learned,
//! what its success means, and whether its state is a point of the plane.

use crate::{Navigation2D, Pusher};

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EnvFacts {
    /// The final returns (the mean of a run's last evaluations) below which a run has not
    /// learned the compound task and a composable task; `None` where the env defines none.
    pub learned_returns: Option<(f64, f64)>,
    /// What a success means, where the env's own word needs saying; empty elsewhere.
    pub success_note: &'static str,
    /// Its observation is a position in the plane, over which its Q functions can be drawn.
    pub state_plane: bool,
}

/// The facts of env `id`; none for an env that has none (an external env's).
pub fn env_facts(id: &str) -> EnvFacts {
    match id {
        Navigation2D::ID => EnvFacts {
            learned_returns: Some((
                Navigation2D::LEARNED_COMPOUND,
                Navigation2D::LEARNED_COMPOSABLE,
            )),
            state_plane: true,
            ..EnvFacts::default()
        },
        Pusher::ID => EnvFacts {
            success_note: Pusher::SUCCESS_NOTE,
            ..EnvFacts::default()
        },
        _ => EnvFacts::default(),
    }
}
