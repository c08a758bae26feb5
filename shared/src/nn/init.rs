//! Xavier-uniform initialisation (docs/algorithm.md, section 2), matching
//! `torch.nn.init.xavier_uniform_`.

use super::Linear;
use crate::{Real, Rng};

/// Draws the layer's weights from U(-g sqrt(6 / (in + out)), +g sqrt(6 / (in + out))) and
/// zeroes its biases.
pub fn xavier_uniform<R: Real>(layer: &Linear, gain: f64, params: &mut [R], rng: &mut Rng) {
    let bound = gain * (6.0 / (layer.inputs + layer.outputs) as f64).sqrt();
    for w in layer.weights_mut(params) {
        *w = R::lit(rng.uniform_in(-bound, bound));
    }
    layer
        .bias_mut(params)
        .iter_mut()
        .for_each(|b| *b = R::zero());
}
