//! The hierarchical policy: K composable Gaussian heads, an activation head, and their
//! composition into the compound Gaussian (docs/algorithm.md, sections 2-4).

mod buffers;
mod composition;
mod network;
mod tanh_gaussian;

pub use buffers::PolicyBuffers;
pub use composition::{Composition, MAX_COMPOSABLE};
pub use network::{PolicyNet, LOG_STD_MAX, LOG_STD_MIN};
pub use tanh_gaussian::{log_prob_grads, tanh_gaussian_log_prob};
