//! A fully connected layer `y = x W + b` that owns no memory: its weights are a range of the
//! network's flat parameter vector, stored `inputs x outputs` row-major so that a batch in rows
//! multiplies without a transpose.

use super::{gemm, Rows, RowsMut, Transpose};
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
    pub fn forward<R: Real>(
        &self,
        params: &[R],
        x: Rows<'_, R>,
        mut y: RowsMut<'_, R>,
        relu: bool,
    ) {
        let w = Rows::dense(self.weights(params), self.inputs, self.outputs);
        let bias = self.bias(params);
        for r in 0..y.rows() {
            y.row_mut(r).copy_from_slice(bias);
        }
        gemm(
            R::one(),
            x,
            Transpose::No,
            w,
            Transpose::No,
            R::one(),
            y.reborrow(),
        );
        if relu {
            for r in 0..y.rows() {
                y.row_mut(r).iter_mut().for_each(|v| *v = v.max(R::zero()));
            }
        }
    }

    /// Accumulates `dW += x^T dy` and `db += sum_rows dy` into `grads` (the flat gradient vector
    /// laid out like the parameters).
    pub fn backward_params<R: Real>(&self, x: Rows<'_, R>, dy: Rows<'_, R>, grads: &mut [R]) {
        let dw = RowsMut::dense(self.weights_mut(grads), self.inputs, self.outputs);
        gemm(R::one(), x, Transpose::Yes, dy, Transpose::No, R::one(), dw);
        let db = self.bias_mut(grads);
        for r in 0..dy.rows() {
            for (g, &d) in db.iter_mut().zip(dy.row(r)) {
                *g = *g + d;
            }
        }
    }

    /// `dx = dy W^T`, added to what `dx` holds when `accumulate`.
    pub fn backward_input<R: Real>(
        &self,
        params: &[R],
        dy: Rows<'_, R>,
        dx: RowsMut<'_, R>,
        accumulate: bool,
    ) {
        let w = Rows::dense(self.weights(params), self.inputs, self.outputs);
        let beta = if accumulate { R::one() } else { R::zero() };
        gemm(R::one(), dy, Transpose::No, w, Transpose::Yes, beta, dx);
    }
}

/// Turns the gradient with respect to a ReLU's output into the gradient with respect to its
/// input, in place: `d = d * [h > 0]`, where `h` is the ReLU's output.
pub fn relu_backward<R: Real>(h: Rows<'_, R>, mut d: RowsMut<'_, R>) {
    for r in 0..d.rows() {
        for (dv, &hv) in d.row_mut(r).iter_mut().zip(h.row(r)) {
            if hv <= R::zero() {
                *dv = R::zero();
            }
        }
    }
}
