//! The tanh-squashed Gaussian (docs/algorithm.md, section 4), per action dimension.

use crate::Real;

/// ln sqrt(2 pi).
const LN_SQRT_2PI: f64 = 0.918_938_533_204_672_8;
/// Keeps the tanh correction finite where tanh saturates.
const SQUASH_EPS: f64 = 1e-6;

/// `1 - tanh(u)^2`, computed as `4 t / (1 + t)^2` with `t = exp(-2 |u|)`.
///
/// Equal to `1 - a^2` for `a = tanh(u)`, but without the cancellation of `1 - a^2` near
/// saturation (where `a` rounds towards 1 and `1 - a^2` keeps few correct digits). The
/// reference's clip to [0, 1] is then a no-op, but stays for fidelity.
fn one_minus_tanh_sq<R: Real>(u: R) -> R {
    let t = (R::lit(-2.0) * u.abs()).exp();
    R::lit(4.0) * t / ((R::one() + t) * (R::one() + t))
}

/// Log-density contribution of one action dimension of `a = tanh(u)`, `u = m + sigma eps`:
/// `-eps^2 / 2 - ln sigma - ln sqrt(2 pi) - ln(clip(1 - a^2, 0, 1) + 1e-6)`.
///
/// The Gaussian term uses `eps` for `(u - m) / sigma`, which it equals exactly; its gradient
/// with respect to m and sigma through u cancels, as in the reparameterised reference.
pub fn tanh_gaussian_log_prob<R: Real>(eps: R, sigma: R, u: R) -> R {
    let squash = one_minus_tanh_sq(u).max(R::zero()).min(R::one());
    -R::lit(0.5) * eps * eps - sigma.ln() - R::lit(LN_SQRT_2PI) - (squash + R::lit(SQUASH_EPS)).ln()
}

/// Gradients `(d m, d sigma)` of one action dimension, given the loss gradients with respect to
/// the action `a = tanh(u)` and to the summed log-probability. The clip in the correction acts
/// on the value only; its gradient is taken as the identity (docs/algorithm.md, section 4).
pub fn log_prob_grads<R: Real>(eps: R, sigma: R, u: R, d_a: R, d_log_prob: R) -> (R, R) {
    let a = u.tanh();
    let one_minus_a2 = one_minus_tanh_sq(u);
    let squash = one_minus_a2.max(R::zero()).min(R::one());
    // d/du of -ln(1 - tanh(u)^2 + 1e-6) = 2 a (1 - a^2) / (1 - a^2 + 1e-6).
    let correction = R::lit(2.0) * a * one_minus_a2 / (squash + R::lit(SQUASH_EPS));
    let d_u = d_a * one_minus_a2 + d_log_prob * correction;
    (d_u, d_u * eps - d_log_prob / sigma)
}
