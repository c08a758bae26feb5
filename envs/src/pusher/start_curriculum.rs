//! A success-driven curriculum over how far back a start anchored at the cylinder lies
//! (`CaptureCurriculum::Frontier`): a reverse curriculum in the manner of Florensa et al.
//! (2017), which trains from the starts of intermediate difficulty. The way back l in [0, 1)
//! (0 the capture pose, 1 the paper's pose) is cut into `BINS` equal bins; each keeps the rate
//! at which its recent episodes captured the cylinder (the gate opened at some step; an
//! episode counts where it started, which a start pulled nearer than drawn moves), and a
//! start draws its bin with weight `FLOOR + p (1 - p)`: starts that always capture (the pocket
//! itself once holding is learned) and starts that never do (far poses before the approach is
//! learned) teach little, those that capture about half the time the most. As the policy
//! learns, the frontier moves out towards the paper's poses evaluations start from.
//!
//! The rates are the env's memory of earlier episodes, so an actor's checkpoint carries them
//! (`Env::training_starts_state`); the episode's own draw still depends only on them, its seed
//! and its number.

use hiu_shared::Rng;

/// How many equal bins the way back is cut into.
pub const BINS: usize = 10;
/// The weight every bin keeps, so that a bin whose rate sits at 0 or 1 is still revisited and
/// its rate can follow the policy.
const FLOOR: f64 = 0.05;
/// A bin's rate is the mean of its first `WINDOW` episodes, then an exponential average over
/// about that many.
const WINDOW: f64 = 20.0;

/// Per bin of the way back, the recent capture rate and how many episodes started there.
#[derive(Clone, Debug, PartialEq)]
pub struct StartCurriculum {
    rates: [f64; BINS],
    episodes: [u64; BINS],
    /// The bin the running training episode started in, and whether it has captured yet.
    running: Option<(usize, bool)>,
}

impl Default for StartCurriculum {
    fn default() -> Self {
        StartCurriculum {
            rates: [0.5; BINS],
            episodes: [0; BINS],
            running: None,
        }
    }
}

impl StartCurriculum {
    /// The way back for a new training episode, drawn from `rng`: a bin by weight, then
    /// uniformly within it. Remembers the bin until `episode_ended`.
    pub fn draw(&mut self, rng: &mut Rng) -> f64 {
        let weights = self.weights();
        let total: f64 = weights.iter().sum();
        let mut pick = rng.uniform() * total;
        let bin = weights
            .iter()
            .position(|&w| {
                pick -= w;
                pick < 0.0
            })
            .unwrap_or(BINS - 1);
        self.running = Some((bin, false));
        (bin as f64 + rng.uniform()) / BINS as f64
    }

    /// Moves the running episode to the bin of the way back `back` (in [0, 1]) it actually
    /// started at, where that is not the drawn one; a no-op between episodes.
    pub fn started_at(&mut self, back: f64) {
        if let Some((bin, _)) = &mut self.running {
            *bin = ((back * BINS as f64) as usize).min(BINS - 1);
        }
    }

    /// Notes the running episode's gate (called every step); a no-op between episodes.
    pub fn observe(&mut self, gate_open: bool) {
        if let Some((_, captured)) = &mut self.running {
            *captured |= gate_open;
        }
    }

    /// Scores the running episode (if it drew its start here) into its bin's rate.
    pub fn episode_ended(&mut self) {
        let Some((bin, captured)) = self.running.take() else {
            return;
        };
        self.episodes[bin] += 1;
        let n = (self.episodes[bin] as f64).min(WINDOW);
        let outcome = if captured { 1.0 } else { 0.0 };
        self.rates[bin] += (outcome - self.rates[bin]) / n;
    }

    /// Each bin's weight: `FLOOR + p (1 - p)`, with p = 0.5 for a bin never tried.
    pub fn weights(&self) -> [f64; BINS] {
        std::array::from_fn(|b| FLOOR + self.rates[b] * (1.0 - self.rates[b]))
    }

    /// Each bin's recent capture rate (0.5 where it has no episodes yet).
    pub fn rates(&self) -> [f64; BINS] {
        self.rates
    }

    /// Each bin's rate as a training log shows it, "-" where no episode started yet.
    pub fn shown_rates(&self) -> impl Iterator<Item = String> + '_ {
        (self.rates.iter().zip(&self.episodes)).map(|(rate, &n)| match n {
            0 => "-".to_string(),
            _ => format!("{rate:.2}"),
        })
    }

    /// The rates, then the episode counts, as a checkpoint keeps them.
    pub fn to_values(&self) -> Vec<f64> {
        let counts = self.episodes.iter().map(|&n| n as f64);
        self.rates.iter().copied().chain(counts).collect()
    }

    /// The curriculum `to_values` wrote; refuses values of another length, rates outside
    /// [0, 1] and counts that are not whole numbers. The running episode is not part of it: the
    /// actor's replay of that episode draws its start again.
    pub fn from_values(values: &[f64]) -> Result<StartCurriculum, String> {
        if values.len() != 2 * BINS {
            return Err(format!(
                "a start curriculum holds {} values ({BINS} rates, {BINS} counts), not {}",
                2 * BINS,
                values.len()
            ));
        }
        let (rates, counts) = values.split_at(BINS);
        if let Some(r) = rates.iter().find(|r| !(0.0..=1.0).contains(*r)) {
            return Err(format!("a start curriculum's rate {r} is outside [0, 1]"));
        }
        let whole = |n: &f64| n.fract() == 0.0 && *n >= 0.0 && *n < u64::MAX as f64;
        if let Some(n) = counts.iter().find(|n| !whole(n)) {
            return Err(format!(
                "a start curriculum's episode count {n} is not a whole number"
            ));
        }
        Ok(StartCurriculum {
            rates: rates.try_into().expect("BINS rates"),
            episodes: std::array::from_fn(|b| counts[b] as u64),
            running: None,
        })
    }
}
