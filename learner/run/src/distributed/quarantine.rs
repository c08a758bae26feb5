//! Which stream to blame when the networks turn non-finite, so that the rollback is not
//! undone by the same sender.
//!
//! A rollback restores the newest checkpoint, whose replay trained fine: whatever poisoned the
//! networks came in since. The NaN shows when poisoned records are *sampled*, often some
//! gradient steps after other streams' batches arrived, so the batch just before it is no
//! evidence. Values are: the stream whose observations or rewards since the checkpoint reach
//! `RATIO` times the largest that trained fine before it, and the largest any other stream sent
//! since, is quarantined (its later batches are rejected and counted). Where no stream stands
//! out, none is blamed; the rollback limit then ends a run that keeps failing.

use hiu_shared::transition::TransitionLayout;

/// How far beyond everything else a stream's values must reach to be blamed.
pub const RATIO: f32 = 100.0;

/// The largest |value| of a stream's observations (and next observations) and rewards.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Extremes {
    pub obs: f32,
    pub reward: f32,
}

impl Extremes {
    fn widen(&mut self, other: Extremes) {
        self.obs = self.obs.max(other.obs);
        self.reward = self.reward.max(other.reward);
    }
}

/// The extremes before the newest checkpoint, and each stream's since.
#[derive(Default)]
pub struct Suspicion {
    /// What trained fine: all streams, up to the newest checkpoint.
    trained: Extremes,
    /// By stream index (as `Ingress::streams`): what each sent since the newest checkpoint.
    since: Vec<Extremes>,
}

impl Suspicion {
    /// Notes an admitted record of stream `stream`, as it enters the replay.
    pub fn note(&mut self, stream: usize, record: &[f32], layout: &TransitionLayout) {
        if self.since.len() <= stream {
            self.since.resize(stream + 1, Extremes::default());
        }
        let largest = |values: &[f32]| values.iter().fold(0f32, |m, x| m.max(x.abs()));
        let obs = largest(&record[layout.obs()]).max(largest(&record[layout.next_obs()]));
        self.since[stream].widen(Extremes {
            obs,
            reward: largest(&record[layout.reward()]),
        });
    }

    /// A checkpoint holds everything admitted so far: it trained fine.
    pub fn checkpointed(&mut self) {
        for since in self.since.drain(..) {
            self.trained.widen(since);
        }
    }

    /// After a rollback: the stream to blame, with what it sent and what it is measured
    /// against, if one stands out by `RATIO`. What came since the checkpoint is forgotten (the
    /// rollback removed it from the replay).
    pub fn rolled_back(&mut self) -> Option<(usize, String)> {
        let suspect = self.suspect();
        self.since.clear();
        suspect
    }

    fn suspect(&self) -> Option<(usize, String)> {
        let mut blamed = None;
        for (s, sent) in self.since.iter().enumerate() {
            let mut others = self.trained;
            for (o, other) in self.since.iter().enumerate() {
                if o != s {
                    others.widen(*other);
                }
            }
            let fields = [
                ("observations", sent.obs, others.obs),
                ("rewards", sent.reward, others.reward),
            ];
            for (field, value, against) in fields {
                // A value of 0 so far (rewards of a sparse task, say) is measured against 1.
                if value >= RATIO * against.max(1.0) {
                    let why = format!(
                        "its {field} since the checkpoint reached |{value:e}|, at least {RATIO} \
                         times anything else (|{against:e}|)"
                    );
                    blamed = Some((s, why));
                }
            }
        }
        blamed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Navigation2D's layout: obs 2 | action 2 | rewards 3 | dones 3 | next_obs 2 | truncated.
    fn record(obs: f32, reward: f32) -> Vec<f32> {
        vec![
            obs, -obs, 0.5, -0.5, reward, -1.0, 0.0, 0.0, 0.0, 0.0, obs, obs, 0.0,
        ]
    }

    #[test]
    fn only_a_stream_far_beyond_everything_else_is_blamed() {
        let layout = TransitionLayout::new(2, 2, 3);
        let mut s = Suspicion::default();
        s.note(0, &record(3.0, -2.0), &layout);
        s.checkpointed();
        // Two actors alike since, one of them reaching a first sparse reward of 50: no one.
        s.note(0, &record(4.0, -1.0), &layout);
        s.note(1, &record(2.0, 50.0), &layout);
        assert_eq!(s.rolled_back(), None);
        // What the rollback removed is forgotten; a stream 100x beyond the rest is blamed.
        s.note(0, &record(4.0, -1.0), &layout);
        s.note(2, &record(3.0, -2.0), &layout);
        s.note(2, &record(450.0, -2.0), &layout);
        let (stream, why) = s.rolled_back().expect("stream 2 stands out");
        assert_eq!(stream, 2);
        assert!(
            why.contains("observations since the checkpoint reached |4.5e2|"),
            "{why}"
        );
        assert!(why.contains("(|4e0|)"), "{why}");
    }
}
