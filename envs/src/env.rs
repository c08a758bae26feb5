//! The interface every environment implements.

use hiu_shared::EnvSpec;

/// Whether the episode hit its time limit on this step (not a termination: the value of the
/// next state still counts, so this flag never reaches the Bellman target).
pub type Truncated = bool;

/// What a log or a picture of an episode shows of the current state, in the world frame seen
/// from above (x, y).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Snapshot {
    /// Joint angles in rad (empty for a point mass).
    pub joints: Vec<f64>,
    /// The robot as a chain of points from its base to its end effector (one point for a point
    /// mass); the last point is what the tasks move.
    pub arm: Vec<[f64; 2]>,
    /// The manipulated object, if any.
    pub object: Option<[f64; 2]>,
    /// Where the compound task wants the robot (or the object) to be.
    pub goal: Option<[f64; 2]>,
}

/// The largest magnitudes an env's observation entries and rewards can take, with room to
/// spare: the learner admits no transition beyond them (`ingress`), so that a batch far outside
/// anything the env makes, yet inside a float's range, cannot poison the networks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValueBounds {
    pub obs: f32,
    pub reward: f32,
}

impl ValueBounds {
    /// For an env that declares none (an external one): far beyond any env's values, short of
    /// overflowing the losses.
    pub const UNDECLARED: ValueBounds = ValueBounds {
        obs: 1e6,
        reward: 1e6,
    };
}

/// A seeded, allocation-free environment with K composable tasks and one compound task.
///
/// Buffers are the caller's so that a tight actor loop allocates nothing. Reward and done
/// vectors have `spec().n_tasks()` entries: the K composable tasks, then the compound task.
pub trait Env: Send {
    fn spec(&self) -> &EnvSpec;

    /// Starts a new episode whose whole course (initial state and any dynamics noise) is a
    /// function of `seed`, the actions taken and the training episode last set
    /// (`set_training_episode`); writes the first observation.
    fn reset(&mut self, seed: u64, obs: &mut [f32]);

    /// Applies `action` (in the env's bounds; values outside are clipped), writes the next
    /// observation, the reward vector and the done vector, and says whether the episode reached
    /// its time limit.
    fn step(
        &mut self,
        action: &[f32],
        next_obs: &mut [f32],
        reward: &mut [f32],
        done: &mut [bool],
    ) -> Truncated;

    /// The current state for rollouts and pictures (allocates; not for the training loop).
    fn snapshot(&self) -> Snapshot;

    /// Physics-engine steps per control step (0 for envs without one), for benchmarks.
    fn physics_substeps(&self) -> usize {
        0
    }

    /// Whether the current state, at an episode's end, counts as success for task `task` (env
    /// order); `None` where the env defines no success measure. Each env's module doc defines it.
    fn success(&self, _task: usize) -> Option<bool> {
        None
    }

    /// `success` read off the last observation `obs` of an episode of this env, and whether
    /// task `task` terminated there (`terminated`), instead of its current state (up to the
    /// observation's f32 rounding), so that a learner can count the successes of training
    /// episodes that other processes stepped; `None` where the env defines no success measure
    /// or its observation does not show it.
    fn success_in(&self, _obs: &[f32], _terminated: bool, _task: usize) -> Option<bool> {
        None
    }

    /// Tells the env which of its training episodes (0 for the first) the next `reset` starts,
    /// for envs whose training starts change over training (Pusher's capture-start ramp). The
    /// actor stepping a training env calls it before every reset; evaluations never do, and
    /// envs whose starts do not change ignore it.
    fn set_training_episode(&mut self, _episode: u64) {}

    /// Tells the env whose policy acts from its next reset on: task `task` (env order), or no
    /// single task (`None`), for envs whose physics follow it: TrayBalance welds the cylinder to
    /// the tray while `reach` acts, as its reference does. An actor says its behaviour task, an
    /// evaluation the task it scores; other envs ignore it.
    fn set_active_task(&mut self, _task: Option<usize>) {}

    /// Tells a training env that its episode ended, before the next `set_training_episode`
    /// and reset, for envs whose training starts learn from their episodes (Pusher's frontier
    /// curriculum). The actor stepping a training env calls it; evaluations never do.
    fn training_episode_ended(&mut self) {}

    /// What this env's training starts have learned from its ended episodes, as values an
    /// actor's checkpoint keeps (empty where the starts depend only on the seed and the
    /// episode's number). The running episode is not in it: a restored actor replays it.
    fn training_starts_state(&self) -> Vec<f64> {
        Vec::new()
    }

    /// One line on what this env's training starts have learned, for a training log (Pusher's
    /// frontier curriculum: its capture rate per bin); `None` where they learn nothing.
    fn training_starts_summary(&self) -> Option<String> {
        None
    }

    /// Restores `training_starts_state`'s values before the replay of a checkpoint's running
    /// episode; refuses values this env cannot hold. Empty values keep the fresh state.
    fn restore_training_starts(&mut self, values: &[f64]) -> Result<(), String> {
        if values.is_empty() {
            return Ok(());
        }
        Err(format!(
            "this env's training starts keep no state, and the saved ones hold {} values",
            values.len()
        ))
    }

    /// Whether the state an observation `obs` of this env shows pays a sparse reward term (Pusher:
    /// the cylinder inside the gripper, which opens its goal term); `None` for envs without one.
    /// A function of the observation alone, so that a learner can count it on transitions that
    /// other processes stepped.
    fn gate_open(&self, _obs: &[f32]) -> Option<bool> {
        None
    }

    /// The bounds of this env's observations and rewards (each env's module docs say why).
    fn value_bounds(&self) -> ValueBounds {
        ValueBounds::UNDECLARED
    }

    /// The smallest distance (m) between the loose object and the robot's shapes (negative
    /// where they overlap), so that an evaluation can tell an object left against the robot
    /// from one pushed away (`hiu eval`'s outcomes); `None` where the env does not measure it.
    fn object_clearance(&self) -> Option<f64> {
        None
    }
}
