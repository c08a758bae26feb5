//! Xavier-uniform initialisation (docs/algorithm.md, section 2), matching
//! `torch.nn.init.xavier_uniform_`.

use super::{Linear, MlpHead};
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

/// Fresh parameters for a net of a ReLU trunk and heads (docs/algorithm.md, section 2):
/// Xavier-uniform with gain sqrt 2 on hidden layers and 1 on outputs, zero biases; drawn trunk
/// first, heads in order.
pub fn init_trunk_and_heads<R: Real>(
    trunk: &Linear,
    heads: &[MlpHead],
    n_params: usize,
    rng: &mut Rng,
) -> Vec<R> {
    let mut params = vec![R::zero(); n_params];
    xavier_uniform(trunk, 2f64.sqrt(), &mut params, rng);
    for head in heads {
        head.init(&mut params, rng);
    }
    params
}
