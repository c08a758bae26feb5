//! External evaluations under way: the iterations an external env's run has closed whose
//! scores the evaluator has not sent yet, and how a checkpoint holds them (so that a checkpoint
//! never waits for the evaluator, and a resumed run asks for them again).

use super::checkpoint::{Tensor, Tensors};
use super::iteration_stats::IterationStats;
use super::progress::{DataCounters, RowFacts};
use crate::eval::EvalResult;

/// An iteration closed on an external env, waiting for the evaluator's scores.
pub struct PendingEvaluation {
    pub facts: RowFacts,
    /// The policy's parameters at the iteration's end, the ones to evaluate.
    pub params: Vec<f32>,
    /// Per env task, once they arrived.
    pub results: Option<Vec<EvalResult>>,
    /// The id its requests carry, once the first went out (0 before).
    pub request_id: u64,
    /// Whether the request went out (it is sent again when the evaluator restarts).
    pub requested: bool,
}

const FACTS: &str = "pending_facts";
const DATA: &str = "pending_data";
const PARAMS: &str = "pending_params";

/// The numbers of a checkpoint's pending evaluations, owned so that tensors can borrow them.
pub(super) struct PendingWords {
    rows: usize,
    /// Per row: iteration, env steps, gradient steps, wall_s, each temperature, the
    /// iteration's sums (`IterationStats::to_values`); counts are exact in f64 below 2^53.
    facts: Vec<f64>,
    data: Vec<u64>,
    params: Vec<f32>,
}

impl PendingWords {
    /// The evaluations still to come; scores that arrived before an earlier iteration's are
    /// dropped (a resumed run asks for them again).
    pub(super) fn of<'a>(pending: impl ExactSizeIterator<Item = &'a PendingEvaluation>) -> Self {
        let mut words = PendingWords {
            rows: pending.len(),
            facts: Vec::new(),
            data: Vec::new(),
            params: Vec::new(),
        };
        for p in pending {
            let f = &p.facts;
            words.facts.extend([
                f.iteration as f64,
                f.env_steps as f64,
                f.grad_steps as f64,
                f.wall_s,
            ]);
            words.facts.extend(&f.alphas);
            words.facts.extend(f.stats.to_values());
            words.data.extend(f.data.to_words());
            words.params.extend(&p.params);
        }
        words
    }

    /// The tensors to write; none without pending evaluations (as checkpoints of envs the
    /// learner has).
    pub(super) fn tensors(&self) -> Vec<(String, Tensor<'_>)> {
        if self.rows == 0 {
            return Vec::new();
        }
        let width = |n: usize| n / self.rows;
        vec![
            (
                FACTS.into(),
                Tensor::f64(&self.facts, &[self.rows, width(self.facts.len())]),
            ),
            (
                DATA.into(),
                Tensor::u64(&self.data, &[self.rows, DataCounters::WORDS]),
            ),
            (
                PARAMS.into(),
                Tensor::f32(&self.params, &[self.rows, width(self.params.len())]),
            ),
        ]
    }
}

/// A checkpoint's pending evaluations for a run with `n_alphas` temperatures and `n_params`
/// policy parameters (none in a checkpoint without them).
pub(super) fn decode_pending(
    state: &Tensors,
    n_alphas: usize,
    n_params: usize,
) -> Result<Vec<PendingEvaluation>, String> {
    if !state.contains(PARAMS) {
        return Ok(Vec::new());
    }
    let rows = state.rows(PARAMS)?;
    let widths = IterationStats::values_lens(n_alphas).map(|len| 4 + n_alphas + len);
    let (facts, width) = state.f64_rows(FACTS, &[rows], &widths)?;
    let (data, words_per_row) = DataCounters::read_words(state, DATA, &[rows])?;
    let params = state.f32(PARAMS, &[rows, n_params])?;
    let count = |x: f64| (x >= 0.0 && x.fract() == 0.0).then_some(x as u64);
    (0..rows)
        .map(|r| {
            let f = &facts[r * width..(r + 1) * width];
            let bad = || format!("{FACTS} row {r} holds no iteration's facts");
            let stats =
                IterationStats::from_values(&f[4 + n_alphas..], n_alphas).ok_or_else(bad)?;
            let words = &data[r * words_per_row..(r + 1) * words_per_row];
            Ok(PendingEvaluation {
                facts: RowFacts {
                    iteration: count(f[0]).ok_or_else(bad)? as usize,
                    env_steps: count(f[1]).ok_or_else(bad)?,
                    grad_steps: count(f[2]).ok_or_else(bad)?,
                    wall_s: f[3],
                    alphas: f[4..4 + n_alphas].to_vec(),
                    stats,
                    data: DataCounters::from_words(words),
                    board: Vec::new(),
                },
                params: params[r * n_params..(r + 1) * n_params].to_vec(),
                results: None,
                request_id: 0,
                requested: false,
            })
        })
        .collect()
}
