//! The float type the networks are written over.
//!
//! Training runs in `f32`; the finite-difference gradient checks run the very same code in `f64`.

use num_traits::{Float, FromPrimitive};

/// A float the MLP engine can run on: arithmetic plus a dense matrix product.
pub trait Real: Float + FromPrimitive + Default + Send + Sync + std::fmt::Debug + 'static {
    /// `C = alpha * A B + beta * C` for row/column-strided matrices, A: m x k, B: k x n, C: m x n.
    ///
    /// # Safety
    /// The pointers with their strides must address valid, non-overlapping (for C) memory.
    #[allow(clippy::too_many_arguments)]
    unsafe fn gemm(
        m: usize,
        k: usize,
        n: usize,
        alpha: Self,
        a: *const Self,
        rsa: isize,
        csa: isize,
        b: *const Self,
        rsb: isize,
        csb: isize,
        beta: Self,
        c: *mut Self,
        rsc: isize,
        csc: isize,
    );

    /// Shorthand for literals in generic code.
    fn lit(x: f64) -> Self {
        Self::from_f64(x).expect("every f64 literal converts")
    }
}

impl Real for f32 {
    unsafe fn gemm(
        m: usize,
        k: usize,
        n: usize,
        alpha: f32,
        a: *const f32,
        rsa: isize,
        csa: isize,
        b: *const f32,
        rsb: isize,
        csb: isize,
        beta: f32,
        c: *mut f32,
        rsc: isize,
        csc: isize,
    ) {
        matrixmultiply::sgemm(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc)
    }
}

impl Real for f64 {
    unsafe fn gemm(
        m: usize,
        k: usize,
        n: usize,
        alpha: f64,
        a: *const f64,
        rsa: isize,
        csa: isize,
        b: *const f64,
        rsb: isize,
        csb: isize,
        beta: f64,
        c: *mut f64,
        rsc: isize,
        csc: isize,
    ) {
        matrixmultiply::dgemm(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc)
    }
}
