//! Where a sampled action's Gaussian draws come from: independent from step to step (the
//! paper's), or correlated over several control steps.
//!
//! Why correlate them: the arms' joints are heavily damped (Pusher's and Reacher's distal joints
//! have a time constant of armature / damping = 1.0 / 0.7 = 1.4 s, 28 control steps), so
//! torques drawn afresh every 50 ms average out before the arm has moved: white noise explores
//! a few tenths of a radian in an episode, the same noise held for about the arm's time constant
//! several radians. Each draw of the correlated process is still a standard normal, so every
//! action is still a ~ pi(.|s) and the off-policy learner needs nothing else; only successive
//! actions of an episode are no longer independent ("coloured noise" exploration, Eberhard et
//! al., ICLR 2023, who use pink noise; this is the simpler red one, an AR(1) process).

use hiu_shared::Rng;

/// A salt that makes the noise's stream independent of everything else drawn from the
/// episode's seed (the env's reset uses the seed itself).
const NOISE_SEED_SALT: u64 = 0x6E6F_6973_6521_0001;

/// Where one step's Gaussian draws come from.
pub enum Exploration<'a> {
    /// None: every task's action is its deterministic tanh(mean).
    Deterministic,
    /// Fresh standard normals from this generator, independent from step to step.
    Independent(&'a mut Rng),
    /// The next draws of a process correlated over steps.
    Correlated(&'a mut CorrelatedNoise),
}

/// An AR(1) process per action dimension, eps_t = rho eps_(t-1) + sqrt(1 - rho^2) xi_t with
/// xi_t standard normal and rho = exp(-1 / steps): its draws are standard normal, and draws
/// k steps apart are correlated by rho^k, so `steps` is the correlation time in control steps.
///
/// Its stream is a function of the episode's seed and the step alone (`start_episode`), so an
/// actor restored from a checkpoint regenerates it by replaying the episode.
#[derive(Clone, Debug)]
pub struct CorrelatedNoise {
    rho: f64,
    /// sqrt(1 - rho^2): the innovation's weight that keeps every draw's variance 1.
    innovation: f64,
    eps: Vec<f64>,
    rng: Rng,
    /// Whether `eps` holds the episode's last draw (false before its first).
    started: bool,
}

impl CorrelatedNoise {
    /// Draws for `action_dim` dimensions correlated over `steps` (> 0) control steps.
    pub fn new(steps: f64, action_dim: usize) -> Self {
        assert!(steps > 0.0, "a correlation time must be positive");
        let rho = (-1.0 / steps).exp();
        CorrelatedNoise {
            rho,
            innovation: (1.0 - rho * rho).sqrt(),
            eps: vec![0.0; action_dim],
            rng: Rng::new(NOISE_SEED_SALT),
            started: false,
        }
    }

    /// Begins the stream of the episode reset with `episode_seed`: its first draw is a fresh
    /// standard normal per dimension.
    pub fn start_episode(&mut self, episode_seed: u64) {
        self.rng = Rng::new(episode_seed ^ NOISE_SEED_SALT);
        self.started = false;
    }

    /// The next draw, one value per action dimension, into `out`.
    pub fn draw(&mut self, out: &mut [f32]) {
        for (e, o) in self.eps.iter_mut().zip(out) {
            let xi = self.rng.normal();
            *e = if self.started {
                self.rho * *e + self.innovation * xi
            } else {
                xi
            };
            *o = *e as f32;
        }
        self.started = true;
    }
}
