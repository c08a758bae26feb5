//! Adam with AMSGrad and coupled L2 weight decay, step for step as `torch.optim.Adam(amsgrad=True)`.

use hiu_shared::Real;

use crate::lanes::Lanes;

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
        self.step_on(params, grads, &Lanes::new(1));
    }

    /// One step with the parameters split in halves between the two lanes (the update is
    /// elementwise, so the split changes nothing but the time).
    pub fn step_on(&mut self, params: &mut [R], grads: &[R], lanes: &Lanes) {
        self.step_from(0, params, grads, lanes);
    }

    /// One step of the parameters from index `first` on; those before it (frozen ones) and
    /// their moments stay as they are.
    pub fn step_from(&mut self, first: usize, params: &mut [R], grads: &[R], lanes: &Lanes) {
        assert_eq!(params.len(), self.m.len());
        assert_eq!(grads.len(), self.m.len());
        let (params, grads) = (&mut params[first..], &grads[first..]);
        self.steps += 1;
        let t = self.steps as i32;
        let constants = StepConstants {
            b1: R::lit(self.beta1),
            b2: R::lit(self.beta2),
            weight_decay: R::lit(self.weight_decay),
            eps: R::lit(self.eps),
            step_size: R::lit(self.lr / (1.0 - self.beta1.powi(t))),
            inv_bias_correction2_sqrt: R::lit(1.0 / (1.0 - self.beta2.powi(t)).sqrt()),
        };
        let mid = if lanes.count() > 1 {
            params.len() / 2
        } else {
            params.len()
        };
        let (p0, p1) = params.split_at_mut(mid);
        let (g0, g1) = grads.split_at(mid);
        let (m0, m1) = self.m[first..].split_at_mut(mid);
        let (v0, v1) = self.v[first..].split_at_mut(mid);
        let (x0, x1) = self.v_max[first..].split_at_mut(mid);
        lanes.join(
            || constants.apply(p0, g0, m0, v0, x0),
            || constants.apply(p1, g1, m1, v1, x1),
        );
    }
}

/// The scalars of one Adam step.
#[derive(Clone, Copy)]
struct StepConstants<R> {
    b1: R,
    b2: R,
    weight_decay: R,
    eps: R,
    step_size: R,
    inv_bias_correction2_sqrt: R,
}

impl<R: Real> StepConstants<R> {
    fn apply(&self, params: &mut [R], grads: &[R], m: &mut [R], v: &mut [R], v_max: &mut [R]) {
        let StepConstants {
            b1,
            b2,
            weight_decay,
            eps,
            step_size,
            inv_bias_correction2_sqrt,
        } = *self;
        let one = R::one();
        // Zipped slices and a select for the max let this loop vectorise; it moves 36 bytes a
        // parameter, which at the Navigation2D size is a tenth of a gradient step.
        let state = m.iter_mut().zip(v.iter_mut()).zip(v_max.iter_mut());
        for ((p, &g), ((m, v), v_max)) in params.iter_mut().zip(grads).zip(state) {
            let g = g + weight_decay * *p;
            *m = b1 * *m + (one - b1) * g;
            *v = b2 * *v + (one - b2) * g * g;
            *v_max = if *v > *v_max { *v } else { *v_max };
            let denom = v_max.sqrt() * inv_bias_correction2_sqrt + eps;
            *p = *p - step_size * *m / denom;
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
        let v1 = (1.0 - 0.999) * 4.0; // 0.004 as the optimiser rounds it
        let v = 0.999 * v1 + 0.001 * g * g;
        let v_max = f64::max(v1, v);
        let p2 =
            p1 - 0.1 / (1.0 - 0.81) * m / (v_max.sqrt() / (1.0 - 0.999f64.powi(2)).sqrt() + 1e-8);
        assert!((p[0] - p2).abs() < 1e-12, "{} vs {p2}", p[0]);
        assert!(v < v1);
        assert_eq!(adam.v_max[0], v1);
    }
}
