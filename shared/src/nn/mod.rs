//! A small dense-MLP engine: strided matrix views, linear layers over one flat parameter
//! vector, and their hand-derived backward passes.

mod head;
mod init;
mod layout;
mod linear;
mod matrix;

pub use head::{InputGrad, MlpHead};
pub use init::xavier_uniform;
pub use layout::ParamLayout;
pub use linear::{relu_backward, Linear};
pub use matrix::{gemm, Rows, RowsMut, Transpose};
