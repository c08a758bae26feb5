//! How an evaluation episode of an env with a sparse-reward gate and a loose object ended
//! (Pusher): `hiu eval`'s outcome table and the `outcome` column of its per-episode CSV. Two
//! policies with the same mean return can differ in all of them: one that reaches the pocket
//! and loses the cylinder, one that never touches it, one that leaves it against the gripper.

use hiu_shared::EnvSpec;

use super::evaluate::EpisodeRecord;
use super::EvalSpec;

/// An object that ended less than this far (m) from where it started was never touched: a
/// resting cylinder does not creep, so this only absorbs rounding.
pub const UNTOUCHED_DISTANCE: f64 = 0.001;
/// An object that ended at most this far (m) from the robot's shapes ended against it: contacts
/// keep shapes within a few millimetres of touching.
pub const AGAINST_ARM_DISTANCE: f64 = 0.005;

/// How an episode ended: the first of these that applies, in this order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// The gate opened at some step (the object reached the pocket).
    Captured,
    /// Not captured, and the scored task terminated before the horizon (Pusher: the arm or the
    /// object crossed the done line).
    EndedEarly,
    /// The object ended where it started (`UNTOUCHED_DISTANCE`).
    NeverTouched,
    /// The object ended against the robot (`AGAINST_ARM_DISTANCE`), outside the pocket.
    AgainstArm,
    /// The object was moved and left apart from the robot.
    Pushed,
}

impl Outcome {
    /// Every outcome, in the order they are tried and printed.
    pub const ALL: [Outcome; 5] = [
        Outcome::Captured,
        Outcome::EndedEarly,
        Outcome::NeverTouched,
        Outcome::AgainstArm,
        Outcome::Pushed,
    ];

    /// Its name in the table and the CSV.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Captured => "captured",
            Outcome::EndedEarly => "ended early",
            Outcome::NeverTouched => "never touched",
            Outcome::AgainstArm => "against the arm",
            Outcome::Pushed => "pushed",
        }
    }

    /// How `record`'s episode (of at most `horizon` steps) ended; `None` where the env has no
    /// gate or does not measure its object.
    pub fn of(record: &EpisodeRecord, horizon: usize) -> Option<Outcome> {
        let gate_open_steps = record.gate_open_steps?;
        let (moved, to_arm) = record.object_moved.zip(record.object_to_arm)?;
        Some(if gate_open_steps > 0 {
            Outcome::Captured
        } else if record.steps < horizon {
            Outcome::EndedEarly
        } else if moved < UNTOUCHED_DISTANCE {
            Outcome::NeverTouched
        } else if to_arm <= AGAINST_ARM_DISTANCE {
            Outcome::AgainstArm
        } else {
            Outcome::Pushed
        })
    }
}

/// `hiu eval`'s outcome table of `task_episodes`' `records` under protocol `eval`: per task
/// (compound first, as in the results table) the episodes of each outcome, and how many of the
/// captured ones succeeded. Empty where the env defines no outcome.
pub fn outcome_table(spec: &EnvSpec, eval: &EvalSpec, records: &[EpisodeRecord]) -> String {
    if records
        .iter()
        .any(|r| Outcome::of(r, eval.horizon).is_none())
    {
        return String::new();
    }
    let names: Vec<&str> = Outcome::ALL.iter().map(|o| o.name()).collect();
    let mut table = format!(
        "\n| task | {} | captured and succeeded |\n|---|{}---|\n",
        names.join(" | "),
        "---|".repeat(names.len())
    );
    let tasks: Vec<&[EpisodeRecord]> = records.chunks_exact(eval.episodes).collect();
    let order = std::iter::once(spec.compound_index()).chain(0..spec.compound_index());
    for column in order {
        let of = |r: &EpisodeRecord| Outcome::of(r, eval.horizon);
        let counts =
            Outcome::ALL.map(|o| tasks[column].iter().filter(|r| of(r) == Some(o)).count());
        let captured_succeeded = tasks[column]
            .iter()
            .filter(|r| of(r) == Some(Outcome::Captured) && r.success == Some(true))
            .count();
        let cells: Vec<String> = counts.iter().map(usize::to_string).collect();
        table.push_str(&format!(
            "| {} | {} | {captured_succeeded} |\n",
            spec.task_names[column],
            cells.join(" | ")
        ));
    }
    table.push_str(&format!(
        "\nepisodes by outcome, the first that applies: captured (the gate opened), ended early \
         (the task terminated), never touched (the object moved under {} mm), against the arm \
         (it ended within {} mm of the robot), pushed (the rest).\n",
        UNTOUCHED_DISTANCE * 1e3,
        AGAINST_ARM_DISTANCE * 1e3
    ));
    table
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(steps: usize, gate: usize, moved: f64, to_arm: f64) -> EpisodeRecord {
        EpisodeRecord {
            total: 0.0,
            steps,
            success: Some(false),
            gate_open_steps: Some(gate),
            first_gate_open: (gate > 0).then_some(0),
            object_moved: Some(moved),
            object_to_effector: Some(0.2),
            object_to_arm: Some(to_arm),
            object_to_goal: Some(0.1),
        }
    }

    #[test]
    fn an_episode_gets_the_first_outcome_that_applies() {
        let horizon = 100;
        let cases = [
            (record(40, 3, 0.0, 0.0), Outcome::Captured),
            (record(40, 0, 0.3, 0.0), Outcome::EndedEarly),
            (record(100, 0, 0.0009, 0.0), Outcome::NeverTouched),
            (record(100, 0, 0.001, 0.005), Outcome::AgainstArm),
            (record(100, 0, 0.001, -0.002), Outcome::AgainstArm),
            (record(100, 0, 0.2, 0.0051), Outcome::Pushed),
        ];
        for (r, outcome) in cases {
            assert_eq!(Outcome::of(&r, horizon), Some(outcome), "{r:?}");
        }
        let no_gate = EpisodeRecord {
            gate_open_steps: None,
            ..record(100, 0, 0.2, 0.1)
        };
        assert_eq!(Outcome::of(&no_gate, horizon), None);
        let no_object = EpisodeRecord {
            object_to_arm: None,
            ..record(100, 0, 0.2, 0.1)
        };
        assert_eq!(Outcome::of(&no_object, horizon), None);
    }
}
