//! A config checked value by value against what the algorithm accepts; the first value
//! that is not is the error.

use super::{Algo, Config, ConfigError};

impl Config {
    /// Checks every value against what the algorithm accepts; the env crate checks the
    /// `[env]` section.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.env.check()?;
        self.check_training()?;
        self.check_actors()?;
        self.check_sac()?;
        self.check_modes()
    }

    fn check_training(&self) -> Result<(), ConfigError> {
        at_least("network.hidden", self.network.hidden, 1)?;
        at_least("train.iterations", self.train.iterations, 1)?;
        at_least(
            "train.steps_per_iteration",
            self.train.steps_per_iteration,
            1,
        )?;
        at_least("train.batch_size", self.train.batch_size, 1)?;
        at_least(
            "train.replay_capacity",
            self.train.replay_capacity,
            self.train.batch_size + 1,
        )
        .map_err(|e| {
            ConfigError(format!(
                "{e} (train.batch_size + 1, so a batch can be drawn)"
            ))
        })?;
        at_least(
            "train.gradient_steps_per_env_step",
            self.train.gradient_steps_per_env_step,
            0,
        )?;
        within(
            "train.noise_correlation_steps",
            self.train.noise_correlation_steps,
            0.0,
            f64::MAX,
            "a finite number >= 0 (0: independent draws)",
        )?;
        if !(1..=2).contains(&self.train.learner_threads) {
            return Err(ConfigError(format!(
                "train.learner_threads = {}: must be 1 or 2",
                self.train.learner_threads
            )));
        }
        at_least("checkpoint.keep_last", self.checkpoint.keep_last, 1)?;
        at_least("eval.episodes", self.eval.episodes, 1)?;
        Ok(())
    }

    fn check_actors(&self) -> Result<(), ConfigError> {
        let a = &self.actors;
        if a.count > hiu_shared::wire::MAX_ACTORS {
            return Err(ConfigError(format!(
                "actors.count = {}: must be at most {}",
                a.count,
                hiu_shared::wire::MAX_ACTORS
            )));
        }
        at_least("actors.batch_transitions", a.batch_transitions, 1)?;
        within(
            "actors.utd",
            a.utd,
            0.0,
            1e6,
            "a number >= 0 (0: free-running)",
        )?;
        at_least("actors.utd_tolerance", a.utd_tolerance, a.batch_transitions)
            .map_err(|e| ConfigError(format!("{e} (actors.batch_transitions, one batch)")))?;
        at_least("actors.weights_every", a.weights_every, 1)?;
        if a.command.first().is_some_and(|program| program.is_empty()) {
            return Err(ConfigError(
                "actors.command = [\"\", ...]: the first entry must name the actor program".into(),
            ));
        }
        positive("actors.stall_timeout_s", a.stall_timeout_s)?;
        if !(0..=19).contains(&a.nice) {
            return Err(ConfigError(format!(
                "actors.nice = {}: must be 0 to 19 (steps of niceness below the learner)",
                a.nice
            )));
        }
        let f32_max = f32::MAX as f64;
        for (key, value) in [
            ("ingress.max_abs_obs", self.ingress.max_abs_obs),
            ("ingress.max_abs_reward", self.ingress.max_abs_reward),
        ] {
            if let Some(value) = value {
                within(key, value, f64::MIN_POSITIVE, f32_max, "in (0, 3.4e38]")?;
            }
        }
        at_least("eval.horizon", self.eval.horizon, 1)?;
        if let Some(timeout) = self.eval.timeout_s {
            positive("eval.timeout_s", timeout)?;
        }
        Ok(())
    }

    fn check_sac(&self) -> Result<(), ConfigError> {
        let s = &self.sac;
        within("sac.gamma", s.gamma, 0.0, 1.0, "in [0, 1]")?;
        within("sac.tau", s.tau, f64::MIN_POSITIVE, 1.0, "in (0, 1]")?;
        positive("sac.lr_q", s.lr_q)?;
        positive("sac.lr_policy", s.lr_policy)?;
        positive("sac.lr_alpha", s.lr_alpha)?;
        within(
            "sac.weight_decay",
            s.weight_decay,
            0.0,
            f64::MAX,
            "a finite number >= 0",
        )?;
        within(
            "sac.target_entropy",
            s.target_entropy,
            f64::MIN,
            f64::MAX,
            "a finite number",
        )?;
        within(
            "sac.log_alpha_min",
            s.log_alpha_min,
            f64::MIN,
            s.log_alpha_max,
            "finite and <= sac.log_alpha_max",
        )?;
        within(
            "sac.log_alpha_init",
            s.log_alpha_init,
            s.log_alpha_min,
            s.log_alpha_max,
            "within [sac.log_alpha_min, sac.log_alpha_max]",
        )?;
        Ok(())
    }

    /// Options that only some envs or algorithms have.
    fn check_modes(&self) -> Result<(), ConfigError> {
        if self.env.external && self.actors.count == 0 {
            return Err(ConfigError(format!(
                "actors.count = 0: env {} is external (env.external = true), so only actor \
                 processes can step it",
                self.env.name
            )));
        }
        if self.run.task.is_some() && self.run.algo != Algo::Sac {
            return Err(ConfigError(format!(
                "run.task = \"{}\": only sac trains on a single task; {} trains all of them",
                self.run.task.as_deref().unwrap_or_default(),
                self.run.algo.name()
            )));
        }
        if self.reuse.is_some() && self.run.algo == Algo::Sac {
            return Err(ConfigError(
                "[reuse] with run.algo = \"sac\": SAC has no composable policies to take \
                 another run's into"
                    .into(),
            ));
        }
        Ok(())
    }
}

fn at_least(key: &str, value: usize, min: usize) -> Result<(), ConfigError> {
    if value < min {
        return Err(ConfigError(format!(
            "{key} = {value}: must be at least {min}"
        )));
    }
    Ok(())
}
fn within(key: &str, value: f64, lo: f64, hi: f64, allowed: &str) -> Result<(), ConfigError> {
    if !(value.is_finite() && value >= lo && value <= hi) {
        return Err(ConfigError(format!("{key} = {value}: must be {allowed}")));
    }
    Ok(())
}
fn positive(key: &str, value: f64) -> Result<(), ConfigError> {
    if !(value.is_finite() && value > 0.0) {
        return Err(ConfigError(format!(
            "{key} = {value}: must be a positive number"
        )));
    }
    Ok(())
}
