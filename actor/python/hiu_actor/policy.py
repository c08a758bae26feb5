"""The hierarchical policy's forward pass in numpy, on the learner's flat parameter vector.

The layout is `shared/src/policy/network.rs`'s: a shared trunk `Linear(O -> H) + ReLU`, then
K composable heads `Linear(H->H)+ReLU, Linear(H->H)+ReLU, Linear(H -> 2A)` giving
[mean | log_std], then an activation head of the same shape ending in `Linear(H -> K A)`
(the logit of policy k for action dimension i at k A + i). Each `Linear` is its
`inputs x outputs` weights, row-major (so `y = x W + b`), then its `outputs` biases. The SAC
baseline has one Gaussian head and no activation head. Everything is f32, as on the Rust side.
"""

import numpy as np

# log_std is clamped to [ln 0.001, 2]; the compound sigma to [0.001, e^2].
LOG_STD_MIN = np.float32(-6.907755278982137)
LOG_STD_MAX = np.float32(2.0)
COMPOUND_STD_MIN = np.float32(0.001)
COMPOUND_STD_MAX = np.float32(7.38905609893065)

WEIGHTED_SUM = "weighted_sum"  # HIUSAC-1: softmax activations, sum of Gaussian variables
PRODUCT = "product"  # HIUSAC-2: sigmoid activations, product of Gaussians
COMPOSITIONS = {"hiusac-1": WEIGHTED_SUM, "hiusac-2": PRODUCT, "sac": None}


class PolicyNet:
    """The policy's shapes and where each layer sits in the parameter vector."""

    def __init__(self, obs_dim, action_dim, hidden, n_composable, composition):
        if min(obs_dim, action_dim, hidden) <= 0:
            raise ValueError(
                f"policy dims must be positive (obs {obs_dim}, action {action_dim}, hidden {hidden})"
            )
        if (composition is None) != (n_composable == 0):
            raise ValueError(f"{n_composable} composable policies with composition {composition}")
        self.obs_dim, self.action_dim, self.hidden = obs_dim, action_dim, hidden
        self.composition = composition
        self.n_gaussian = max(n_composable, 1)
        self._offset = 0
        self.trunk = self._linear(obs_dim, hidden)
        outputs = [2 * action_dim] * self.n_gaussian
        if composition is not None:
            outputs.append(n_composable * action_dim)
        self.heads = [
            [self._linear(hidden, hidden), self._linear(hidden, hidden), self._linear(hidden, out)]
            for out in outputs
        ]
        self.n_params = self._offset

    def _linear(self, inputs, outputs):
        """Reserves a layer's weights and biases: (offset, inputs, outputs)."""
        layer = (self._offset, inputs, outputs)
        self._offset += inputs * outputs + outputs
        return layer

    @property
    def n_tasks(self):
        """Policies held: K composable plus the compound, or 1 for SAC."""
        return self.n_gaussian + (self.composition is not None)

    @property
    def behaviour_task(self):
        """The policy that acts: the compound (or SAC's only) policy, always the last."""
        return self.n_tasks - 1

    def forward(self, params, obs, eps):
        """Every task's mean, std and action `tanh(mean + std eps)` for `obs` (rows x O), with
        the one noise draw `eps` (rows x A) shared by all tasks. Returns three arrays of shape
        (tasks, rows, A); row `behaviour_task` is the policy that acts."""
        a_dim = self.action_dim
        trunk = _layer(params, self.trunk, obs, relu=True)
        outs = []
        for h1, h2, out in self.heads:
            x = _layer(params, h1, trunk, relu=True)
            x = _layer(params, h2, x, relu=True)
            outs.append(_layer(params, out, x, relu=False))
        rows = obs.shape[0]
        means = np.empty((self.n_tasks, rows, a_dim), np.float32)
        stds = np.empty_like(means)
        for k in range(self.n_gaussian):
            means[k] = outs[k][:, :a_dim]
            stds[k] = np.exp(np.clip(outs[k][:, a_dim:], LOG_STD_MIN, LOG_STD_MAX))
        if self.composition is not None:
            c = self.n_gaussian
            logits = outs[c].reshape(rows, c, a_dim)
            means[c], variance = compose(self.composition, logits, means[:c], stds[:c])
            stds[c] = np.clip(np.sqrt(variance), COMPOUND_STD_MIN, COMPOUND_STD_MAX)
        actions = np.tanh(means + stds * eps)
        return means, stds, actions


def activations(composition, logits):
    """Activation logits (rows, K, A) -> activations: softmax across k, or element-wise sigmoid."""
    if composition == WEIGHTED_SUM:
        z = np.exp(logits - logits.max(axis=1, keepdims=True))
        return z / z.sum(axis=1, keepdims=True)
    return np.float32(1.0) / (np.float32(1.0) + np.exp(-logits))


def compose(composition, logits, means, stds):
    """The compound mean and variance per action dimension (paper eq. 1 and 2), from the
    activation logits (rows, K, A) and the composable means and stds (K, rows, A):
    weighted sum  m = sum_k w_k m_k,  c = sum_k (w_k sigma_k)^2;
    product       c = (sum_k w_k / sigma_k^2)^-1,  m = c sum_k w_k m_k / sigma_k^2."""
    w = activations(composition, logits).transpose(1, 0, 2)
    if composition == WEIGHTED_SUM:
        return (w * means).sum(axis=0), ((w * stds) ** 2).sum(axis=0)
    p = w / (stds * stds)
    c = np.float32(1.0) / p.sum(axis=0)
    return c * (p * means).sum(axis=0), c


def _layer(params, layer, x, relu):
    offset, inputs, outputs = layer
    w = params[offset : offset + inputs * outputs].reshape(inputs, outputs)
    b = params[offset + inputs * outputs : offset + inputs * outputs + outputs]
    y = x @ w + b
    return np.maximum(y, np.float32(0.0)) if relu else y


def policy_for(algo, obs_dim, action_dim, n_tasks, hidden):
    """The policy a run with `algo` trains for an env of these sizes (as `train::build_policy`)."""
    if algo not in COMPOSITIONS:
        raise ValueError(f"run.algo = {algo!r}: must be one of {', '.join(COMPOSITIONS)}")
    composition = COMPOSITIONS[algo]
    k = 0 if composition is None else n_tasks - 1
    return PolicyNet(obs_dim, action_dim, hidden, k, composition)
