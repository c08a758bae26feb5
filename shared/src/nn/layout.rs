//! Hands out ranges of one flat parameter vector to layers.
//!
//! A whole network is one `Vec`: the optimiser, Polyak averaging, weight broadcast and
//! checkpoints are then plain loops over a slice.

use super::Linear;

/// Allocates consecutive parameter ranges.
#[derive(Debug, Default)]
pub struct ParamLayout {
    len: usize,
}

impl ParamLayout {
    pub fn new() -> Self {
        ParamLayout { len: 0 }
    }

    /// Reserves the weights and biases of a `inputs -> outputs` layer.
    pub fn linear(&mut self, inputs: usize, outputs: usize) -> Linear {
        let layer = Linear {
            inputs,
            outputs,
            offset: self.len,
        };
        self.len += layer.len();
        layer
    }

    /// Total number of parameters reserved so far.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}
