//! An AVX-512 f32 matrix product for the small shapes of our networks (m <= a few hundred,
//! k, n <= 512).
//!
//! Measured on the Xeon of our CI machines, `matrixmultiply` (AVX2 + FMA; the `gemm` crate
//! is no faster without nightly AVX-512) runs 64x64x64 at ~41 GFLOP/s and ~55 at best: its
//! 8-wide kernels and packing of both operands dominate at these sizes. This kernel keeps
//! 8 x 32 output tiles in 16 zmm accumulators, broadcasts A straight from memory (any strides,
//! so A transposed costs nothing) and packs B only when it is not already row-major. The
//! summation order is fixed, so results are deterministic.

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;
use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering};

/// Rows per output tile.
const MR: usize = 8;
/// Columns per output tile: two zmm vectors.
const NR: usize = 32;

thread_local! {
    /// Row-major copy of B when the caller's B is not; grows once, then is reused.
    static PACKED_B: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// Lets a benchmark measure the fallback (`matrixmultiply`) in the same run.
static ENABLED: AtomicBool = AtomicBool::new(true);

/// Turns this kernel on or off process-wide (on by default where the CPU has AVX-512).
pub fn set_enabled(enabled: bool) {
    ENABLED.store(enabled, Ordering::Relaxed);
}

/// Whether `sgemm` can run here and is enabled.
pub fn available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        ENABLED.load(Ordering::Relaxed) && std::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether this kernel beats `matrixmultiply` on a product with B `k x n` (column stride
/// `csb`). Measured with `hiu-bench gemm` (one core of a shared Sapphire Rapids Xeon, one run):
/// it wins where B is row-major and small (128x128x128 52 against 45 GFLOP/s, 64x64x64 46
/// against 34), since it streams B once per 8 rows of C without packing; it loses where B is
/// read transposed (its scalar repacking: 128x128x128 16 against 39) and where B outgrows
/// 64Ki elements (256x256x256 30 against 49), which matrixmultiply's cache blocking handles.
pub fn pays(k: usize, n: usize, csb: isize) -> bool {
    csb == 1 && k * n < 1 << 16
}

/// What the kernel does to each output element after the product, fused into its store so
/// that no layer makes a second pass over its output: `C = A B + beta C`, then `+ bias[j]`,
/// then `max(., 0)` when `relu`, then zero where `mask[i, j] <= 0` (a ReLU's backward).
#[derive(Clone, Copy)]
pub struct Epilogue {
    pub bias: *const f32,
    pub relu: bool,
    pub mask: *const f32,
    pub rsm: isize,
}

impl Epilogue {
    pub const NONE: Epilogue = Epilogue {
        bias: std::ptr::null(),
        relu: false,
        mask: std::ptr::null(),
        rsm: 0,
    };
}

/// `C = A B + beta C` (alpha = 1), then the epilogue, with C row-major (`rsc` apart, unit
/// column stride).
///
/// # Safety
/// `available()` must be true; the pointers and strides must address valid memory for the
/// shapes, and C must not overlap A or B.
#[cfg(target_arch = "x86_64")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn sgemm(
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
    epilogue: Epilogue,
) {
    if csb == 1 {
        kernel(m, k, n, a, rsa, csa, b, rsb, beta, c, rsc, epilogue);
        return;
    }
    PACKED_B.with(|packed| {
        let mut packed = packed.borrow_mut();
        if packed.len() < k * n {
            packed.resize(k * n, 0.0);
        }
        // B transposed (csb != 1): walk the source contiguously when its rows are (rsb == 1).
        if rsb == 1 {
            for j in 0..n {
                let src = b.offset(j as isize * csb);
                for p in 0..k {
                    *packed.get_unchecked_mut(p * n + j) = *src.add(p);
                }
            }
        } else {
            for p in 0..k {
                for j in 0..n {
                    *packed.get_unchecked_mut(p * n + j) =
                        *b.offset(p as isize * rsb + j as isize * csb);
                }
            }
        }
        kernel(
            m,
            k,
            n,
            a,
            rsa,
            csa,
            packed.as_ptr(),
            n as isize,
            beta,
            c,
            rsc,
            epilogue,
        );
    });
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
unsafe fn kernel(
    m: usize,
    k: usize,
    n: usize,
    a: *const f32,
    rsa: isize,
    csa: isize,
    b: *const f32,
    rsb: isize,
    beta: f32,
    c: *mut f32,
    rsc: isize,
    e: Epilogue,
) {
    let mut j = 0;
    while j < n {
        let width = (n - j).min(NR);
        let mask0: __mmask16 = if width >= 16 {
            0xFFFF
        } else {
            (1u32 << width) as u16 - 1
        };
        let mask1: __mmask16 = if width <= 16 {
            0
        } else if width == 32 {
            0xFFFF
        } else {
            (1u32 << (width - 16)) as u16 - 1
        };
        let mut i = 0;
        while i + MR <= m {
            tile::<MR>(i, j, k, a, rsa, csa, b, rsb, beta, c, rsc, e, mask0, mask1);
            i += MR;
        }
        match m - i {
            0 => {}
            1 => tile::<1>(i, j, k, a, rsa, csa, b, rsb, beta, c, rsc, e, mask0, mask1),
            2 => tile::<2>(i, j, k, a, rsa, csa, b, rsb, beta, c, rsc, e, mask0, mask1),
            3 => tile::<3>(i, j, k, a, rsa, csa, b, rsb, beta, c, rsc, e, mask0, mask1),
            4 => tile::<4>(i, j, k, a, rsa, csa, b, rsb, beta, c, rsc, e, mask0, mask1),
            5 => tile::<5>(i, j, k, a, rsa, csa, b, rsb, beta, c, rsc, e, mask0, mask1),
            6 => tile::<6>(i, j, k, a, rsa, csa, b, rsb, beta, c, rsc, e, mask0, mask1),
            _ => tile::<7>(i, j, k, a, rsa, csa, b, rsb, beta, c, rsc, e, mask0, mask1),
        }
        j += NR;
    }
}

/// One ROWS x 32 tile of C at (i, j); columns past n are masked off.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
#[allow(clippy::too_many_arguments)]
unsafe fn tile<const ROWS: usize>(
    i: usize,
    j: usize,
    k: usize,
    a: *const f32,
    rsa: isize,
    csa: isize,
    b: *const f32,
    rsb: isize,
    beta: f32,
    c: *mut f32,
    rsc: isize,
    e: Epilogue,
    mask0: __mmask16,
    mask1: __mmask16,
) {
    let mut acc0 = [_mm512_setzero_ps(); ROWS];
    let mut acc1 = [_mm512_setzero_ps(); ROWS];
    let a_tile = a.offset(i as isize * rsa);
    for p in 0..k {
        let b_row = b.offset(p as isize * rsb + j as isize);
        let b0 = _mm512_maskz_loadu_ps(mask0, b_row);
        let b1 = _mm512_maskz_loadu_ps(mask1, b_row.add(16));
        let a_col = a_tile.offset(p as isize * csa);
        for r in 0..ROWS {
            let av = _mm512_set1_ps(*a_col.offset(r as isize * rsa));
            acc0[r] = _mm512_fmadd_ps(av, b0, acc0[r]);
            acc1[r] = _mm512_fmadd_ps(av, b1, acc1[r]);
        }
    }
    for r in 0..ROWS {
        finish(acc0[r], c, rsc, i + r, j, mask0, beta, &e);
        finish(acc1[r], c, rsc, i + r, j + 16, mask1, beta, &e);
    }
}

/// Stores 16 finished outputs of row `row`, columns `j..j + 16` (lanes off in `cols` are
/// neither read nor written): `acc + beta C`, then the epilogue. Every kernel that accumulates
/// in zmm registers ends here, so all apply the epilogue in the same order.
///
/// # Safety
/// AVX-512F must be available; C, bias and mask must be valid at the lanes on in `cols`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn finish(
    acc: __m512,
    c: *mut f32,
    rsc: isize,
    row: usize,
    j: usize,
    cols: __mmask16,
    beta: f32,
    e: &Epilogue,
) {
    let c_row = c.offset(row as isize * rsc + j as isize);
    let mut out = acc;
    if beta != 0.0 {
        out = _mm512_fmadd_ps(
            _mm512_set1_ps(beta),
            _mm512_maskz_loadu_ps(cols, c_row),
            out,
        );
    }
    if !e.bias.is_null() {
        out = _mm512_add_ps(out, _mm512_maskz_loadu_ps(cols, e.bias.add(j)));
    }
    if e.relu {
        out = _mm512_max_ps(out, _mm512_setzero_ps());
    }
    if !e.mask.is_null() {
        let h_row = e.mask.offset(row as isize * e.rsm + j as isize);
        let live = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(
            _mm512_maskz_loadu_ps(cols, h_row),
            _mm512_setzero_ps(),
        );
        out = _mm512_maskz_mov_ps(live, out);
    }
    _mm512_mask_storeu_ps(c_row, cols, out);
}
