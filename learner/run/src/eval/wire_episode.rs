//! Evaluation episodes on the wire (`hiu/eval_results`, `EVAL_EPISODE_VALUES` f64 each): how an
//! evaluator process hands an external env's episodes to the learner, which scores them with
//! the code that scores its own (`EpisodeRecord::summary`). The object measures of the outcome
//! table (`Snapshot`) do not travel: an external env has none.

use hiu_shared::wire::EVAL_EPISODE_VALUES;

use super::EpisodeRecord;

/// `records` as the wire carries them: per episode its steps, return, success and gate-open
/// steps, NaN for a measure the env does not define.
pub fn episodes_to_wire(records: &[EpisodeRecord]) -> Vec<f64> {
    let optional = |x: Option<f64>| x.unwrap_or(f64::NAN);
    records
        .iter()
        .flat_map(|r| {
            [
                r.steps as f64,
                r.total,
                optional(r.success.map(|s| s as u8 as f64)),
                optional(r.gate_open_steps.map(|n| n as f64)),
            ]
        })
        .collect()
}

/// The episodes of `values`, each checked: whole steps in 1..=`horizon`, a finite return, a
/// success of 1, 0 or NaN, and gate-open steps whole in 0..=steps or NaN.
pub fn episodes_from_wire(values: &[f64], horizon: usize) -> Result<Vec<EpisodeRecord>, String> {
    if !values.len().is_multiple_of(EVAL_EPISODE_VALUES) {
        return Err(format!(
            "{} values, not whole episodes of {EVAL_EPISODE_VALUES}",
            values.len()
        ));
    }
    let whole = |x: f64, most: usize| x.fract() == 0.0 && (0.0..=most as f64).contains(&x);
    values
        .chunks_exact(EVAL_EPISODE_VALUES)
        .enumerate()
        .map(|(i, v)| {
            let [steps, total, success, gate] = [v[0], v[1], v[2], v[3]];
            if !(whole(steps, horizon) && steps >= 1.0) {
                return Err(format!(
                    "episode {i}: {steps} steps (the horizon is {horizon})"
                ));
            }
            if !total.is_finite() {
                return Err(format!("episode {i}: a return of {total}"));
            }
            let success = match success {
                x if x.is_nan() => None,
                1.0 => Some(true),
                0.0 => Some(false),
                x => return Err(format!("episode {i}: a success of {x}")),
            };
            let gate_open_steps = match gate {
                x if x.is_nan() => None,
                x if whole(x, steps as usize) => Some(x as usize),
                x => return Err(format!("episode {i}: {x} steps with the gate open")),
            };
            Ok(EpisodeRecord::scored(
                total,
                steps as usize,
                success,
                gate_open_steps,
            ))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episodes_cross_the_wire_whole_and_damage_is_named() {
        let records = [
            EpisodeRecord::scored(-12.5, 30, Some(true), Some(0)),
            EpisodeRecord::scored(1e-3, 1, Some(false), Some(1)),
            EpisodeRecord::scored(7.0, 17, None, None),
        ];
        let wire = episodes_to_wire(&records);
        assert_eq!(wire.len(), 12);
        assert_eq!(episodes_from_wire(&wire, 30), Ok(records.to_vec()));
        let nan = f64::NAN;
        for (values, why) in [
            (vec![30.0, 1.0, 1.0], "3 values, not whole episodes of 4"),
            (
                vec![31.0, 1.0, 1.0, nan],
                "episode 0: 31 steps (the horizon is 30)",
            ),
            (vec![0.0, 1.0, 1.0, nan], "episode 0: 0 steps"),
            (vec![2.5, 1.0, 1.0, nan], "episode 0: 2.5 steps"),
            (vec![30.0, nan, 1.0, nan], "episode 0: a return of NaN"),
            (
                vec![30.0, f64::INFINITY, 1.0, nan],
                "episode 0: a return of inf",
            ),
            (vec![30.0, 1.0, 0.5, nan], "episode 0: a success of 0.5"),
            (
                vec![30.0, 1.0, nan, 31.0],
                "episode 0: 31 steps with the gate open",
            ),
            (
                vec![30.0, 1.0, nan, -1.0],
                "episode 0: -1 steps with the gate open",
            ),
        ] {
            let got = episodes_from_wire(&values, 30).unwrap_err();
            assert!(got.starts_with(why), "{got} (expected {why})");
        }
    }
}
