//! Adam with AMSGrad and coupled L2 weight decay, step for step as `torch.optim.Adam(amsgrad=True)`.

use hiu_shared::Real;

#[derive(Clone, Debug, PartialEq)]
pub struct Adam<R> {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    /// Added to the gradient as `weight_decay * param` (coupled, not AdamW).
    pub weight_decay: f64,
    pub steps: u64,
    pub m: Vec<R>,
    pub v: Vec<R>,
    pub v_max: Vec<R>,
}

impl<R: Real> Adam<R> {
    pub fn new(n_params: usize, lr: f64, weight_decay: f64) -> Self {
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay,
            steps: 0,
            m: vec![R::zero(); n_params],
            v: vec![R::zero(); n_params],
            v_max: vec![R::zero(); n_params],
        }
    }

    pub fn step(&mut self, params: &mut [R], grads: &[R]) {
        assert_eq!(params.len(), self.m.len());
        assert_eq!(grads.len(), self.m.len());
        self.steps += 1;
        let t = self.steps as i32;
        let (b1, b2) = (R::lit(self.beta1), R::lit(self.beta2));
        let (one, wd, eps) = (R::one(), R::lit(self.weight_decay), R::lit(self.eps));
        let step_size = R::lit(self.lr / (1.0 - self.beta1.powi(t)));
        let bias_correction2_sqrt = R::lit((1.0 - self.beta2.powi(t)).sqrt());
        for i in 0..params.len() {
            let g = grads[i] + wd * params[i];
            self.m[i] = b1 * self.m[i] + (one - b1) * g;
            self.v[i] = b2 * self.v[i] + (one - b2) * g * g;
            self.v_max[i] = self.v_max[i].max(self.v[i]);
            let denom = self.v_max[i].sqrt() / bias_correction2_sqrt + eps;
            params[i] = params[i] - step_size * self.m[i] / denom;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_steps_match_hand_computed_amsgrad_with_weight_decay() {
        let mut adam = Adam::<f64>::new(1, 0.1, 0.5);
        let mut p = [2.0];
        // Step 1: g = 1 + 0.5 * 2 = 2; m = 0.2, v = 0.004; m_hat = 2, sqrt(v_hat) = 2:
        // p = 2 - 0.1 * 2 / (2 + 1e-8).
        adam.step(&mut p, &[1.0]);
        let p1 = 2.0 - 0.1 * 2.0 / (2.0 + 1e-8);
        assert!((p[0] - p1).abs() < 1e-12, "{}", p[0]);
        // Step 2 with a raw gradient that cancels the decay: g = 0, so v shrinks below step 1's
        // 0.004 and AMSGrad keeps dividing by the old maximum.
        adam.step(&mut p, &[-0.5 * p1]);
        let g = 0.0;
        let m = 0.9 * 0.2 + 0.1 * g;
        let v = 0.999 * 0.004 + 0.001 * g * g;
        let v_max = f64::max(0.004, v);
        let p2 =
            p1 - 0.1 / (1.0 - 0.81) * m / (v_max.sqrt() / (1.0 - 0.999f64.powi(2)).sqrt() + 1e-8);
        assert!((p[0] - p2).abs() < 1e-12, "{} vs {p2}", p[0]);
        assert!(v < 0.004);
        assert_eq!(adam.v_max[0], 0.004);
    }
}
