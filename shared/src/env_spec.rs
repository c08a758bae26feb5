//! What an environment promises the rest of the system: sizes, action bounds and tasks.

/// The shape of an environment and its task decomposition.
///
/// Tasks are ordered as everywhere in this project: the K composable tasks first, then the
/// compound task last, so reward and done vectors have `n_tasks() = K + 1` entries.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvSpec {
    /// Stable identifier, e.g. `navigation2d`; two actors with the same id produce compatible data.
    pub id: String,
    pub obs_dim: usize,
    /// Lower action bound per dimension, in the env's own units.
    pub action_low: Vec<f32>,
    /// Upper action bound per dimension.
    pub action_high: Vec<f32>,
    /// Names of the K composable tasks followed by the compound task's name.
    pub task_names: Vec<String>,
    /// Episode length the env truncates at unless told otherwise.
    pub horizon: usize,
}

impl EnvSpec {
    pub fn action_dim(&self) -> usize {
        self.action_low.len()
    }

    /// Number of composable tasks, K.
    pub fn n_composable(&self) -> usize {
        self.task_names.len() - 1
    }

    /// Composable tasks plus the compound task.
    pub fn n_tasks(&self) -> usize {
        self.task_names.len()
    }

    /// Index of the compound task in reward and done vectors.
    pub fn compound_index(&self) -> usize {
        self.task_names.len() - 1
    }

    /// Maps a squashed action in [-1, 1] to the env's bounds: `low + (a + 1) / 2 * (high - low)`.
    pub fn scale_action(&self, squashed: &[f32], out: &mut [f32]) {
        for (i, o) in out.iter_mut().enumerate() {
            let (lo, hi) = (self.action_low[i], self.action_high[i]);
            *o = lo + (squashed[i] + 1.0) * 0.5 * (hi - lo);
        }
    }
}
