//! Weights packed once for the bf16 products of one phase that share them (see
//! `hiu_shared::nn::bf16::PackedWeights`), the packing shared out between the two lanes.
//!
//! Measured with per-product cycle counters at the Reacher size (one lane, Sapphire Rapids):
//! packing the weights took 8% of a bf16 gradient step, and at the Tray size 11.5%; the
//! policy's weights were packed four times per step (s and s', each half-batch) and Q1's
//! twice in the actor loss (once per half-batch).

use hiu_shared::nn::bf16::{Bf16Kernel, Bf16Products, PackedWeights};
use hiu_shared::nn::{Linear, Transpose};
use hiu_shared::Real;

use crate::lanes::Lanes;

/// Clears `sets` and packs the `(layer, its net's parameters, form)` of `layers` into them,
/// alternate layers on alternate lanes, for products on `rows` rows (see
/// `PackedWeights::add_layer`).
pub fn pack_shared<'a, R: Real, I>(
    lanes: &Lanes,
    kernel: Bf16Kernel,
    sets: &mut [PackedWeights; 2],
    rows: usize,
    layers: I,
) where
    I: Iterator<Item = (Linear, &'a [R], Transpose)> + Clone + Send,
{
    let pack = |set: &mut PackedWeights, share: usize, layers: I| {
        set.clear();
        for (layer, params, form) in layers.skip(share).step_by(2) {
            set.add_layer(kernel, &layer, params, rows, form);
        }
    };
    let [first, second] = sets;
    let others = layers.clone();
    lanes.join(|| pack(first, 0, layers), || pack(second, 1, others));
}

/// Registers `sets` for this thread's products (and the lanes') when `active` (the products
/// run in bf16 and `pack_shared` has just packed them from the parameters of the moment).
pub fn registered(sets: &[PackedWeights; 2], active: bool) -> Bf16Products<'_> {
    let [a, b] = sets;
    let both = [a, b];
    Bf16Products::with_weights(if active { &both } else { &[] })
}
