//! The two ways of composing K Gaussians into one (paper eq. 1 and 2), per action dimension.
//!
//! Everything here acts on the K values of a single action dimension; the network gathers them.
//! The composable means and standard deviations enter as constants (the reference detaches them),
//! so the backward pass only produces the gradient with respect to the activations `w`.

use crate::Real;

/// More composable policies than this are refused at construction (stack scratch is this big).
pub const MAX_COMPOSABLE: usize = 16;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Composition {
    /// HIUSAC-1: the compound action is the w-weighted sum of composable samples;
    /// activations are a softmax across the K policies.
    WeightedSum,
    /// HIUSAC-2: the compound density is the product of composable densities raised to w;
    /// activations are element-wise sigmoids.
    Product,
}

impl Composition {
    /// Activation logits -> activations, for the K values of one action dimension.
    pub fn activate<R: Real>(self, logits: &[R], w: &mut [R]) {
        match self {
            Composition::WeightedSum => {
                let max = logits.iter().fold(R::neg_infinity(), |m, &z| m.max(z));
                let mut sum = R::zero();
                for (wk, &z) in w.iter_mut().zip(logits) {
                    *wk = (z - max).exp();
                    sum = sum + *wk;
                }
                w.iter_mut().for_each(|wk| *wk = *wk / sum);
            }
            Composition::Product => {
                for (wk, &z) in w.iter_mut().zip(logits) {
                    *wk = R::one() / (R::one() + (-z).exp());
                }
            }
        }
    }

    /// Gradient of the logits from the gradient of the activations.
    pub fn activate_backward<R: Real>(self, w: &[R], d_w: &[R], d_logits: &mut [R]) {
        match self {
            Composition::WeightedSum => {
                // Softmax Jacobian: d z_k = w_k (d w_k - sum_l w_l d w_l).
                let dot = w
                    .iter()
                    .zip(d_w)
                    .fold(R::zero(), |s, (&wl, &dl)| s + wl * dl);
                for ((dz, &wk), &dwk) in d_logits.iter_mut().zip(w).zip(d_w) {
                    *dz = wk * (dwk - dot);
                }
            }
            Composition::Product => {
                for ((dz, &wk), &dwk) in d_logits.iter_mut().zip(w).zip(d_w) {
                    *dz = dwk * wk * (R::one() - wk);
                }
            }
        }
    }

    /// The compound mean and variance from activations `w` and composable means and stds.
    pub fn compose<R: Real>(self, w: &[R], mean: &[R], std: &[R]) -> (R, R) {
        match self {
            Composition::WeightedSum => {
                // c = sum_k (w_k sigma_k)^2, m = sum_k w_k m_k.
                let mut m = R::zero();
                let mut c = R::zero();
                for k in 0..w.len() {
                    m = m + w[k] * mean[k];
                    c = c + (w[k] * std[k]).powi(2);
                }
                (m, c)
            }
            Composition::Product => {
                // c = (sum_k w_k / sigma_k^2)^-1, m = c sum_k w_k m_k / sigma_k^2.
                let mut precision = R::zero();
                let mut weighted = R::zero();
                for k in 0..w.len() {
                    let p = w[k] / (std[k] * std[k]);
                    precision = precision + p;
                    weighted = weighted + p * mean[k];
                }
                let c = R::one() / precision;
                (c * weighted, c)
            }
        }
    }

    /// Gradient with respect to `w` given the gradients of the compound mean `m` and variance `c`.
    #[allow(clippy::too_many_arguments)]
    pub fn compose_backward<R: Real>(
        self,
        w: &[R],
        mean: &[R],
        std: &[R],
        m: R,
        c: R,
        d_m: R,
        d_c: R,
        d_w: &mut [R],
    ) {
        match self {
            Composition::WeightedSum => {
                // dm/dw_k = m_k, dc/dw_k = 2 w_k sigma_k^2.
                for k in 0..w.len() {
                    d_w[k] = d_m * mean[k] + d_c * R::lit(2.0) * w[k] * std[k] * std[k];
                }
            }
            Composition::Product => {
                // dm/dw_k = c (m_k - m) / sigma_k^2, dc/dw_k = -c^2 / sigma_k^2.
                for k in 0..w.len() {
                    let inv_var = R::one() / (std[k] * std[k]);
                    d_w[k] = d_m * c * (mean[k] - m) * inv_var - d_c * c * c * inv_var;
                }
            }
        }
    }
}
