//! `Linear + ReLU, Linear + ReLU, Linear`: the shape of every head of the policy and Q nets.

use super::{Linear, ParamLayout, Rows, RowsMut};
use crate::{nn::xavier_uniform, Real, Rng};

#[derive(Clone, Copy, Debug)]
pub struct MlpHead {
    pub hidden1: Linear,
    pub hidden2: Linear,
    pub out: Linear,
}

/// The gradient a head's backward pass sends to its input, and whether it adds to what is there.
pub struct InputGrad<'a, R> {
    pub dx: RowsMut<'a, R>,
    pub accumulate: bool,
    /// The input is itself a ReLU's output: send the gradient of that ReLU's input instead.
    pub through_input_relu: bool,
}

impl MlpHead {
    pub fn new(layout: &mut ParamLayout, inputs: usize, hidden: usize, outputs: usize) -> Self {
        MlpHead {
            hidden1: layout.linear(inputs, hidden),
            hidden2: layout.linear(hidden, hidden),
            out: layout.linear(hidden, outputs),
        }
    }

    /// The layers, input to output.
    pub fn layers(&self) -> [Linear; 3] {
        [self.hidden1, self.hidden2, self.out]
    }

    /// Xavier-uniform, gain sqrt 2 on the ReLU layers and 1 on the output (docs/algorithm.md,
    /// section 2).
    pub fn init<R: Real>(&self, params: &mut [R], rng: &mut Rng) {
        xavier_uniform(&self.hidden1, 2f64.sqrt(), params, rng);
        xavier_uniform(&self.hidden2, 2f64.sqrt(), params, rng);
        xavier_uniform(&self.out, 1.0, params, rng);
    }

    /// Runs the head on `x`, keeping both hidden activations for the backward pass.
    pub fn forward<R: Real>(
        &self,
        params: &[R],
        x: Rows<'_, R>,
        mut h1: RowsMut<'_, R>,
        mut h2: RowsMut<'_, R>,
        out: RowsMut<'_, R>,
    ) {
        self.hidden1.forward(params, x, h1.reborrow(), true);
        self.hidden2
            .forward(params, h1.as_rows(), h2.reborrow(), true);
        self.out.forward(params, h2.as_rows(), out, false);
    }

    /// Backpropagates `d_out`; accumulates parameter gradients into `grads` when given and
    /// writes the input gradient when asked. `d_h1`, `d_h2` are scratch of the hidden shape.
    #[allow(clippy::too_many_arguments)]
    pub fn backward<R: Real>(
        &self,
        params: &[R],
        x: Rows<'_, R>,
        h1: Rows<'_, R>,
        h2: Rows<'_, R>,
        d_out: Rows<'_, R>,
        mut d_h1: RowsMut<'_, R>,
        mut d_h2: RowsMut<'_, R>,
        mut grads: Option<&mut [R]>,
        input_grad: Option<InputGrad<'_, R>>,
    ) {
        if let Some(g) = grads.as_deref_mut() {
            self.out.backward_params(h2, d_out, g);
        }
        self.out
            .backward_input(params, d_out, d_h2.reborrow(), false, Some(h2));
        if let Some(g) = grads.as_deref_mut() {
            self.hidden2.backward_params(h1, d_h2.as_rows(), g);
        }
        self.hidden2
            .backward_input(params, d_h2.as_rows(), d_h1.reborrow(), false, Some(h1));
        if let Some(g) = grads {
            self.hidden1.backward_params(x, d_h1.as_rows(), g);
        }
        if let Some(InputGrad {
            dx,
            accumulate,
            through_input_relu,
        }) = input_grad
        {
            let mask = if through_input_relu { Some(x) } else { None };
            self.hidden1
                .backward_input(params, d_h1.as_rows(), dx, accumulate, mask);
        }
    }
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
