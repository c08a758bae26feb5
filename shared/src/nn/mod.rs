//! Dense layers.
