//! HIU-SAC's hyper-parameters: the `[sac]` section of a config.

/// The scalars of docs/algorithm.md, sections 5-6 (the `[sac]` section of a config).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Hyper {
    pub gamma: f64,
    pub tau: f64,
    pub lr_q: f64,
    pub lr_policy: f64,
    pub lr_alpha: f64,
    /// Coupled L2 on Q and policy parameters; none on the temperatures.
    pub weight_decay: f64,
    /// The same target entropy for every task (docs/algorithm.md, section 8).
    pub target_entropy: f64,
    pub log_alpha_init: f64,
    pub log_alpha_min: f64,
    pub log_alpha_max: f64,
}

impl Default for Hyper {
    fn default() -> Self {
        Hyper {
            gamma: 0.99,
            tau: 0.005,
            lr_q: 3e-4,
            lr_policy: 3e-4,
            lr_alpha: 3e-4,
            weight_decay: 1e-5,
            target_entropy: 0.0,
            log_alpha_init: 0.0,
            log_alpha_min: 0.01f64.ln(),
            log_alpha_max: 10f64.ln(),
        }
    }
}
