//! The float type the networks are written over.
//!
//! Training runs in `f32` (its products optionally in bf16, see `nn::bf16`); the
//! finite-difference gradient checks run the very same code in `f64`.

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

    /// `C = A B + beta C` with C row-major, then `+ bias`, ReLU, and the ReLU-backward mask
    /// `[mask > 0]`, all in the product's own store; returns false (having done nothing) where
    /// this type has no such kernel here or `matrixmultiply` is faster at this shape, and the
    /// caller then applies the steps itself. In f32 the product runs in bf16 where the calling
    /// thread asked for it (`nn::bf16::Bf16Products`) and the shape pays.
    ///
    /// # Safety
    /// As for `gemm`; `bias` (n values) and `mask` (m x n, rows `rsm` apart) may be null.
    #[allow(clippy::too_many_arguments)]
    unsafe fn gemm_fused(
        _m: usize,
        _k: usize,
        _n: usize,
        _a: *const Self,
        _rsa: isize,
        _csa: isize,
        _b: *const Self,
        _rsb: isize,
        _csb: isize,
        _beta: Self,
        _c: *mut Self,
        _rsc: isize,
        _bias: *const Self,
        _relu: bool,
        _mask: *const Self,
        _rsm: isize,
    ) -> bool {
        false
    }

    /// The values as f32 when this is f32: bf16 products take f32 operands only.
    fn as_f32(x: &[Self]) -> Option<&[f32]> {
        let _ = x;
        None
    }

    /// Shorthand for literals in generic code.
    fn lit(x: f64) -> Self {
        Self::from_f64(x).expect("every f64 literal converts")
    }
}

impl Real for f32 {
    fn as_f32(x: &[f32]) -> Option<&[f32]> {
        Some(x)
    }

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
        // Where a faster kernel exists, `gemm_fused` took the product already.
        matrixmultiply::sgemm(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc)
    }

    unsafe fn gemm_fused(
        m: usize,
        k: usize,
        n: usize,
        a: *const f32,
        rsa: isize,
        csa: isize,
        b: *const f32,
        rsb: isize,
        csb: isize,
        beta: f32,
        c: *mut f32,
        rsc: isize,
        bias: *const f32,
        relu: bool,
        mask: *const f32,
        rsm: isize,
    ) -> bool {
        #[cfg(target_arch = "x86_64")]
        if let Some(kernel) = crate::nn::bf16::thread_kernel() {
            if crate::nn::bf16::pays(kernel, m, k) {
                let epilogue = crate::nn::avx512::Epilogue {
                    bias,
                    relu,
                    mask,
                    rsm,
                };
                crate::nn::bf16::sgemm(
                    kernel, m, k, n, a, rsa, csa, b, rsb, csb, beta, c, rsc, epilogue,
                );
                return true;
            }
        }
        #[cfg(target_arch = "x86_64")]
        if k > 0 && crate::nn::avx512::available() && crate::nn::avx512::pays(k, n, csb) {
            let epilogue = crate::nn::avx512::Epilogue {
                bias,
                relu,
                mask,
                rsm,
            };
            crate::nn::avx512::sgemm(m, k, n, a, rsa, csa, b, rsb, csb, beta, c, rsc, epilogue);
            return true;
        }
        let _ = (
            m, k, n, a, rsa, csa, b, rsb, csb, beta, c, rsc, bias, relu, mask, rsm,
        );
        false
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
