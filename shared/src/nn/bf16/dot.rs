//! The AVX512-BF16 kernel (`vdpbf16ps`).

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

use super::super::avx512::Epilogue;
use super::layout::{a_at, b_at, lanes, Dims};

/// 32 bf16 values as the dot-product instruction takes them.
#[cfg(target_arch = "x86_64")]
#[inline]
fn bh(x: __m512i) -> __m512bh {
    // SAFETY: both are 64 bytes of plain data.
    unsafe { std::mem::transmute::<__m512i, __m512bh>(x) }
}

/// Rows per output tile of the AVX512-BF16 kernel.
const MR: usize = 8;

/// The AVX512-BF16 product: 8 x 32 blocks of C, one k pair per `vdpbf16ps`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bf16")]
pub(super) unsafe fn dot(
    d: Dims,
    pa: *const u16,
    pb: *const u16,
    beta: f32,
    c: *mut f32,
    rsc: isize,
    e: &Epilogue,
) {
    let mut j = 0;
    while j < d.n {
        let mut i = 0;
        while i < d.m {
            let mut acc0 = [_mm512_setzero_ps(); MR];
            let mut acc1 = [_mm512_setzero_ps(); MR];
            let two = j + 16 < d.n_pad;
            for q in 0..d.k_pad / 2 {
                let b_row = pb.add(b_at(d.n_pad, 2 * q, j));
                let b0 = bh(_mm512_loadu_si512(b_row as *const __m512i));
                let b1 = if two {
                    // The next 16 columns: the next block.
                    bh(_mm512_loadu_si512(b_row.add(512) as *const __m512i))
                } else {
                    bh(_mm512_setzero_si512())
                };
                // Rows i..i + 8 lie in one block, 32 values (16 pairs) apart.
                let a_col = pa.add(a_at(d.k_pad, i, 2 * q)) as *const i32;
                for r in 0..MR {
                    let av = bh(_mm512_set1_epi32(*a_col.add(r * 16)));
                    acc0[r] = _mm512_dpbf16_ps(acc0[r], av, b0);
                    acc1[r] = _mm512_dpbf16_ps(acc1[r], av, b1);
                }
            }
            for r in 0..MR.min(d.m - i) {
                super::super::avx512::finish(acc0[r], c, rsc, i + r, j, lanes(d.n - j), beta, e);
                if two {
                    super::super::avx512::finish(
                        acc1[r],
                        c,
                        rsc,
                        i + r,
                        j + 16,
                        lanes(d.n - j - 16),
                        beta,
                        e,
                    );
                }
            }
            i += MR;
        }
        j += 32;
    }
}
