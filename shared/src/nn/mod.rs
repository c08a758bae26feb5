//! A small dense-MLP engine: strided matrix views, linear layers over one flat parameter
//! vector, and their hand-derived backward passes.

pub mod avx512;
pub mod bf16;
mod head;
mod init;
mod layout;
mod linear;
mod matrix;
mod subnormals;

pub use head::{init_trunk_and_heads, InputGrad, MlpHead};
pub use init::xavier_uniform;
pub use layout::ParamLayout;
pub use linear::Linear;
pub use matrix::{gemm_with, Epilogue, Rows, RowsMut, Transpose};
pub use subnormals::{float_mode, set_float_mode, FlushSubnormals};
