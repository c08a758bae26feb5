//! A fully connected layer `y = x W + b` that owns no memory: its weights are a range of the
//! network's flat parameter vector, stored `inputs x outputs` row-major so that a batch in rows
//! multiplies without a transpose.

use super::{gemm_with, Epilogue, Rows, RowsMut, Transpose};
use crate::Real;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Linear {
    pub inputs: usize,
    pub outputs: usize,
    /// Where this layer's weights start in the flat parameter vector; biases follow them.
    pub offset: usize,
}

impl Linear {
    /// Parameters of the layer: weights then biases.
    pub fn len(&self) -> usize {
        self.inputs * self.outputs + self.outputs
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn weight_range(&self) -> std::ops::Range<usize> {
        self.offset..self.offset + self.inputs * self.outputs
    }

    fn bias_range(&self) -> std::ops::Range<usize> {
        let start = self.offset + self.inputs * self.outputs;
        start..start + self.outputs
    }

    pub fn weights<'a, R>(&self, params: &'a [R]) -> &'a [R] {
        &params[self.weight_range()]
    }

    pub fn weights_mut<'a, R>(&self, params: &'a mut [R]) -> &'a mut [R] {
        &mut params[self.weight_range()]
    }

    pub fn bias<'a, R>(&self, params: &'a [R]) -> &'a [R] {
        &params[self.bias_range()]
    }

    pub fn bias_mut<'a, R>(&self, params: &'a mut [R]) -> &'a mut [R] {
        &mut params[self.bias_range()]
    }

    /// `y = x W + b`, then ReLU when `relu`.
    pub fn forward<R: Real>(&self, params: &[R], x: Rows<'_, R>, y: RowsMut<'_, R>, relu: bool) {
        let w = Rows::dense(self.weights(params), self.inputs, self.outputs);
        let epilogue = Epilogue {
            bias: Some(self.bias(params)),
            relu,
            mask: None,
        };
        gemm_with(x, Transpose::No, w, Transpose::No, R::zero(), y, epilogue);
    }

    /// Writes `dW = x^T dy` and `db = sum_rows dy` into this layer's range of `grads` (the flat
    /// gradient vector laid out like the parameters). Overwrites: in our nets every layer is
    /// applied once per pass, so there is nothing to accumulate and no zeroing to pay for.
    pub fn backward_params<R: Real>(&self, x: Rows<'_, R>, dy: Rows<'_, R>, grads: &mut [R]) {
        let dw = RowsMut::dense(self.weights_mut(grads), self.inputs, self.outputs);
        gemm_with(
            x,
            Transpose::Yes,
            dy,
            Transpose::No,
            R::zero(),
            dw,
            Epilogue::default(),
        );
        let db = self.bias_mut(grads);
        db.iter_mut().for_each(|g| *g = R::zero());
        for r in 0..dy.rows() {
            for (g, &d) in db.iter_mut().zip(dy.row(r)) {
                *g = *g + d;
            }
        }
    }

    /// `dx = dy W^T`, added to what `dx` holds when `accumulate`; then, when `relu_output` is
    /// given (the ReLU output that `x` was), zeroed where it is not positive, which turns dx
    /// into the gradient of that ReLU's input. (Masking a sum equals summing masked terms, so
    /// heads that accumulate into one dx may each apply it.)
    pub fn backward_input<R: Real>(
        &self,
        params: &[R],
        dy: Rows<'_, R>,
        dx: RowsMut<'_, R>,
        accumulate: bool,
        relu_output: Option<Rows<'_, R>>,
    ) {
        let w = Rows::dense(self.weights(params), self.inputs, self.outputs);
        let beta = if accumulate { R::one() } else { R::zero() };
        let epilogue = Epilogue {
            bias: None,
            relu: false,
            mask: relu_output,
        };
        gemm_with(dy, Transpose::No, w, Transpose::Yes, beta, dx, epilogue);
    }
}
