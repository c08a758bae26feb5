//! The replay buffer: transitions with reward and done VECTORS, uniform sampling with
//! replacement (docs/algorithm.md, section 5).
//!
//! Records are stored whole in the `TransitionLayout` actors write, so inserting is one copy.
//! Memory grows with the data up to the capacity, then the oldest records are overwritten.

use std::fmt;

use hiu_shared::transition::TransitionLayout;
use hiu_shared::{Real, Rng};

use super::batch::Batch;
use super::valid_record::{ValidRecord, ValidRecords};
use hiu_config::IngressConfig;

/// Why a transition was refused. Nothing of a refused transition enters the buffer.
#[derive(Clone, Debug, PartialEq)]
pub enum InvalidTransition {
    WrongLength {
        expected: usize,
        got: usize,
    },
    NotFinite {
        field: &'static str,
        index: usize,
    },
    /// Finite, but beyond the bound of `RecordLimits` (or, for actions, the action box).
    OutOfBounds {
        field: &'static str,
        index: usize,
        value: f32,
        bound: f32,
    },
    DoneNotBinary {
        index: usize,
        value: f32,
    },
    TruncatedNotBinary {
        value: f32,
    },
}

/// Magnitudes a record's values may have beyond being finite: the env's own bounds
/// (`Env::value_bounds`) unless the config replaces them. A value past them is an actor's bug
/// or an attack, and could overflow the losses (a reward of 1e38 squared is infinite in f32).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RecordLimits {
    /// Bound on |x| of every observation and next-observation entry.
    pub max_abs_obs: f32,
    /// Bound on |r| of every reward entry.
    pub max_abs_reward: f32,
}

impl Default for RecordLimits {
    /// The bounds of an env that declares none.
    fn default() -> Self {
        RecordLimits::from(&IngressConfig::default())
    }
}

impl From<&IngressConfig> for RecordLimits {
    /// A resolved config's bounds (an unresolved one's unset bounds as an undeclared env's).
    fn from(ingress: &IngressConfig) -> Self {
        let undeclared = hiu_envs::ValueBounds::UNDECLARED;
        RecordLimits {
            max_abs_obs: ingress.max_abs_obs.map_or(undeclared.obs, |x| x as f32),
            max_abs_reward: ingress
                .max_abs_reward
                .map_or(undeclared.reward, |x| x as f32),
        }
    }
}

/// Records hold actions squashed into [-1, 1] (tanh); this much past it is still rounding.
pub const ACTION_TOLERANCE: f32 = 1e-4;

impl fmt::Display for InvalidTransition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            InvalidTransition::WrongLength { expected, got } => {
                write!(
                    f,
                    "transition has {got} values, the layout needs {expected}"
                )
            }
            InvalidTransition::NotFinite { field, index } => {
                write!(f, "{field}[{index}] is NaN or infinite")
            }
            InvalidTransition::OutOfBounds {
                field,
                index,
                value,
                bound,
            } => write!(
                f,
                "{field}[{index}] = {value:e}, beyond the bound {bound:e}"
            ),
            InvalidTransition::DoneNotBinary { index, value } => {
                write!(f, "done[{index}] = {value}, must be 0 or 1")
            }
            InvalidTransition::TruncatedNotBinary { value } => {
                write!(f, "truncated = {value}, must be 0 or 1")
            }
        }
    }
}

impl std::error::Error for InvalidTransition {}

pub struct ReplayBuffer {
    layout: TransitionLayout,
    limits: RecordLimits,
    capacity: usize,
    records: Vec<f32>,
    /// Where the next record goes once the buffer is full.
    next: usize,
    len: usize,
}

impl ReplayBuffer {
    pub fn new(layout: TransitionLayout, capacity: usize) -> Self {
        assert!(capacity > 0, "replay capacity must be positive");
        ReplayBuffer {
            layout,
            limits: RecordLimits::default(),
            capacity,
            records: Vec::new(),
            next: 0,
            len: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    pub fn layout(&self) -> TransitionLayout {
        self.layout
    }

    pub fn limits(&self) -> RecordLimits {
        self.limits
    }

    pub fn set_limits(&mut self, limits: RecordLimits) {
        self.limits = limits;
    }

    /// Checks a record without storing it: every value finite and within its bound, flags 0
    /// or 1. What passes is a `ValidRecord`, which `insert` stores without checking again.
    pub fn validate<'a>(&self, record: &'a [f32]) -> Result<ValidRecord<'a>, InvalidTransition> {
        let l = &self.layout;
        if record.len() != l.record_len() {
            return Err(InvalidTransition::WrongLength {
                expected: l.record_len(),
                got: record.len(),
            });
        }
        let (obs, reward) = (self.limits.max_abs_obs, self.limits.max_abs_reward);
        let fields = [
            ("obs", l.obs(), obs),
            ("action", l.action(), 1.0 + ACTION_TOLERANCE),
            ("reward", l.reward(), reward),
            ("next_obs", l.next_obs(), obs),
        ];
        for (field, range, bound) in fields {
            let values = &record[range];
            if let Some(index) = values.iter().position(|x| !x.is_finite()) {
                return Err(InvalidTransition::NotFinite { field, index });
            }
            if let Some(index) = values.iter().position(|x| x.abs() > bound) {
                return Err(InvalidTransition::OutOfBounds {
                    field,
                    index,
                    value: values[index],
                    bound,
                });
            }
        }
        if let Some(index) = record[l.done()].iter().position(|&d| d != 0.0 && d != 1.0) {
            return Err(InvalidTransition::DoneNotBinary {
                index,
                value: record[l.done()][index],
            });
        }
        let truncated = record[l.truncated()];
        if truncated != 0.0 && truncated != 1.0 {
            return Err(InvalidTransition::TruncatedNotBinary { value: truncated });
        }
        Ok(ValidRecord::checked(record))
    }

    /// `validate` of every record of `records` (whole records): all of them valid, or the
    /// index of the first that is not and why.
    pub fn validate_all<'a>(
        &self,
        records: &'a [f32],
    ) -> Result<ValidRecords<'a>, (usize, InvalidTransition)> {
        let n = self.layout.record_len();
        for (index, record) in records.chunks_exact(n).enumerate() {
            self.validate(record).map_err(|reason| (index, reason))?;
        }
        Ok(ValidRecords::checked(records, n))
    }

    /// Stores one validated record, overwriting the oldest when full.
    pub fn insert(&mut self, record: ValidRecord<'_>) {
        let record = record.values();
        let n = self.layout.record_len();
        if self.len < self.capacity {
            self.records.extend_from_slice(record);
            self.len += 1;
        } else {
            self.records[self.next * n..(self.next + 1) * n].copy_from_slice(record);
        }
        self.next = (self.next + 1) % self.capacity;
    }

    /// A buffer holding `records` (whole records in slot order, at most `capacity`) whose next
    /// insertion goes to slot `next`: what `records()` and `next_slot()` of a buffer gave.
    pub fn from_records(
        layout: TransitionLayout,
        capacity: usize,
        records: Vec<f32>,
        next: usize,
    ) -> Result<Self, String> {
        let n = layout.record_len();
        let len = records.len() / n;
        let consistent = if len < capacity {
            next == len
        } else {
            next < capacity
        };
        if len * n != records.len() || len > capacity || !consistent {
            return Err(format!(
                "{} values with the next slot {next} are no replay of {n}-value records and capacity {capacity}",
                records.len()
            ));
        }
        Ok(ReplayBuffer {
            layout,
            limits: RecordLimits::default(),
            capacity,
            records,
            next,
            len,
        })
    }

    /// Every stored record, in slot order.
    pub fn records(&self) -> &[f32] {
        &self.records
    }

    /// The slot the next insertion writes.
    pub fn next_slot(&self) -> usize {
        self.next
    }

    /// The stored record `i` (0 = oldest still stored is not guaranteed; index order is slot order).
    pub fn record(&self, i: usize) -> &[f32] {
        let n = self.layout.record_len();
        &self.records[i * n..(i + 1) * n]
    }

    /// Fills `batch` with `batch.rows` records drawn uniformly with replacement, taking reward
    /// and done from the env task columns `task_columns` (one per learner task).
    pub fn sample<R: Real>(&self, rng: &mut Rng, task_columns: &[usize], batch: &mut Batch<R>) {
        assert!(!self.is_empty(), "sampling from an empty replay buffer");
        assert_eq!(task_columns.len(), batch.n_tasks);
        let l = &self.layout;
        let (o, a, t) = (l.obs_dim, l.action_dim, batch.n_tasks);
        let convert = |dst: &mut [R], src: &[f32]| {
            for (d, &s) in dst.iter_mut().zip(src) {
                *d = R::from_f32(s).expect("f32 converts");
            }
        };
        for row in 0..batch.rows {
            let rec = self.record(rng.below(self.len));
            convert(&mut batch.obs[row * o..(row + 1) * o], &rec[l.obs()]);
            convert(&mut batch.action[row * a..(row + 1) * a], &rec[l.action()]);
            convert(
                &mut batch.next_obs[row * o..(row + 1) * o],
                &rec[l.next_obs()],
            );
            let (reward, done) = (&rec[l.reward()], &rec[l.done()]);
            for (j, &col) in task_columns.iter().enumerate() {
                batch.reward[row * t + j] = R::from_f32(reward[col]).expect("f32 converts");
                batch.done[row * t + j] = R::from_f32(done[col]).expect("f32 converts");
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(layout: &TransitionLayout, x: f32) -> Vec<f32> {
        let mut rec = vec![0.0; layout.record_len()];
        layout.write(
            &mut rec,
            &[x, x],
            &[0.5, -0.5],
            &[x, 2.0 * x, 3.0 * x],
            &[false, true, false],
            &[x + 1.0, x],
            false,
        );
        rec
    }

    #[test]
    fn overwrites_oldest_when_full_and_samples_only_stored_records() {
        let layout = TransitionLayout::new(2, 2, 3);
        let mut replay = ReplayBuffer::new(layout, 3);
        for x in 0..5 {
            let r = record(&layout, x as f32);
            replay.insert(replay.validate(&r).unwrap());
        }
        assert_eq!(replay.len(), 3);
        // Slots hold 3, 4, 2 after wrapping.
        assert_eq!(replay.record(0)[0], 3.0);
        assert_eq!(replay.record(1)[0], 4.0);
        assert_eq!(replay.record(2)[0], 2.0);

        let mut batch = Batch::<f32>::new(200, 2, 2, 2);
        replay.sample(&mut Rng::new(1), &[2, 0], &mut batch);
        let mut seen = [false; 5];
        for row in 0..200 {
            let x = batch.obs[row * 2];
            seen[x as usize] = true;
            // Columns picked out: compound (3x) then task 0 (x).
            assert_eq!(batch.reward[row * 2], 3.0 * x);
            assert_eq!(batch.reward[row * 2 + 1], x);
            assert_eq!(batch.done[row * 2], 0.0);
            assert_eq!(batch.next_obs[row * 2], x + 1.0);
        }
        assert_eq!(seen, [false, false, true, true, true]);
    }

    #[test]
    fn refuses_values_beyond_their_bounds_and_accepts_them_at_the_bounds() {
        let layout = TransitionLayout::new(2, 2, 3);
        let mut replay = ReplayBuffer::new(layout, 10);
        replay.set_limits(RecordLimits {
            max_abs_obs: 100.0,
            max_abs_reward: 10.0,
        });
        let mut at = record(&layout, 2.0);
        at[layout.reward()][2] = -10.0;
        at[layout.obs()][0] = 100.0;
        assert!(replay.validate(&at).is_ok());
        // Rewards x, 2x, 3x.
        assert_eq!(
            replay.validate(&record(&layout, 4.0)),
            Err(InvalidTransition::OutOfBounds {
                field: "reward",
                index: 2,
                value: 12.0,
                bound: 10.0
            })
        );
        let mut far = record(&layout, 0.0);
        far[layout.next_obs()][1] = -100.5;
        assert_eq!(
            replay.validate(&far),
            Err(InvalidTransition::OutOfBounds {
                field: "next_obs",
                index: 1,
                value: -100.5,
                bound: 100.0
            })
        );
        let mut action = record(&layout, 0.0);
        action[layout.action()][1] = -(1.0 + ACTION_TOLERANCE);
        assert!(replay.validate(&action).is_ok());
        action[layout.action()][1] = -1.001;
        assert!(matches!(
            replay.validate(&action),
            Err(InvalidTransition::OutOfBounds {
                field: "action",
                index: 1,
                ..
            })
        ));
        assert!(replay.is_empty());
    }

    #[test]
    fn refuses_nan_reward_wrong_length_and_non_binary_done_without_storing() {
        let layout = TransitionLayout::new(2, 2, 3);
        let mut replay = ReplayBuffer::new(layout, 10);
        let mut bad = record(&layout, 1.0);
        bad[layout.reward().start + 1] = f32::NAN;
        assert_eq!(
            replay.validate(&bad).map(|r| replay.insert(r)),
            Err(InvalidTransition::NotFinite {
                field: "reward",
                index: 1
            })
        );
        assert_eq!(
            replay.validate(&bad[1..]).map(|r| replay.insert(r)),
            Err(InvalidTransition::WrongLength {
                expected: layout.record_len(),
                got: layout.record_len() - 1
            })
        );
        let mut bad = record(&layout, 1.0);
        bad[layout.done().start] = 0.5;
        assert_eq!(
            replay.validate(&bad).map(|r| replay.insert(r)),
            Err(InvalidTransition::DoneNotBinary {
                index: 0,
                value: 0.5
            })
        );
        let mut bad = record(&layout, 1.0);
        bad[layout.truncated()] = -1.0;
        assert_eq!(
            replay.validate(&bad).map(|r| replay.insert(r)),
            Err(InvalidTransition::TruncatedNotBinary { value: -1.0 })
        );
        assert!(replay.is_empty());
    }
}
