//! A and B converted to bf16 into the packed layout (`a_at`, `b_at`).

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

use super::layout::{a_at, b_at, lanes, to_bf16};

/// A into `out` at `a_at`, zero outside `m x k`. Each packed element is written once
/// (padding included), so no pass clears the buffer first.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bf16,avx512bw")]
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn pack_a(
    m: usize,
    k: usize,
    a: *const f32,
    rsa: isize,
    csa: isize,
    m_pad: usize,
    k_pad: usize,
    out: *mut u16,
) {
    if csa == 1 {
        for i in 0..m_pad {
            let row = a.wrapping_offset(i as isize * rsa);
            let live = if i < m { k } else { 0 };
            // A block's row holds 32 k values, one line: two loads, one conversion, one store.
            for p in (0..k_pad).step_by(32) {
                let lo = _mm512_maskz_loadu_ps(lanes(live.saturating_sub(p)), row.wrapping_add(p));
                let hi = _mm512_maskz_loadu_ps(
                    lanes(live.saturating_sub(p + 16)),
                    row.wrapping_add(p + 16),
                );
                let h: __m512i = std::mem::transmute(_mm512_cvtne2ps_pbh(hi, lo));
                _mm512_storeu_si512(out.add(a_at(k_pad, i, p)) as *mut __m512i, h);
            }
        }
    } else if rsa == 1 {
        // A stored transposed (x^T of a weight gradient): a row of the storage is a column of A.
        // Pairs of storage rows become the (p, p + 1) pairs of 16 rows of A, one register per
        // pair; a transpose turns the 16 registers into the block's 16 rows.
        for i in (0..m_pad).step_by(16) {
            let live = lanes(m.saturating_sub(i));
            for p0 in (0..k_pad).step_by(32) {
                let mut r = [_mm512_setzero_si512(); 16];
                for (q, r) in r.iter_mut().enumerate() {
                    let p = p0 + 2 * q;
                    let row = |p: usize| {
                        let live = if p < k { live } else { 0 };
                        _mm512_maskz_loadu_ps(
                            live,
                            a.wrapping_offset(p as isize * csa).wrapping_add(i),
                        )
                    };
                    *r = interleave(row(p), row(p + 1));
                }
                store_block(transpose(r), out.add(a_at(k_pad, i, p0)));
            }
        }
    } else {
        std::ptr::write_bytes(out, 0, m_pad * k_pad);
        for i in 0..m {
            for p in 0..k {
                *out.add(a_at(k_pad, i, p)) =
                    to_bf16(*a.offset(i as isize * rsa + p as isize * csa));
            }
        }
    }
}

/// B into `out` at `b_at`, zero outside `k x n`, each element written once as in `pack_a`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bf16,avx512bw")]
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn pack_b(
    k: usize,
    n: usize,
    b: *const f32,
    rsb: isize,
    csb: isize,
    k_pad: usize,
    n_pad: usize,
    out: *mut u16,
) {
    if csb == 1 {
        for p in (0..k_pad).step_by(2) {
            let row = |p: usize, j: usize| {
                let live = if p < k { lanes(n.saturating_sub(j)) } else { 0 };
                _mm512_maskz_loadu_ps(live, b.wrapping_offset(p as isize * rsb).wrapping_add(j))
            };
            for j in (0..n_pad).step_by(16) {
                let dst = out.add(b_at(n_pad, p, j)) as *mut __m512i;
                _mm512_storeu_si512(dst, interleave(row(p, j), row(p + 1, j)));
            }
        }
    } else if rsb == 1 {
        // B stored transposed (W^T of an input gradient): column j of B is contiguous, its k
        // pairs already adjacent, so 32 k values convert into the 16 pairs of one register;
        // a transpose of 16 columns' registers gives the block's 16 rows of pairs.
        for p0 in (0..k_pad).step_by(32) {
            let (lo, hi) = (
                lanes(k.saturating_sub(p0)),
                lanes(k.saturating_sub(p0 + 16)),
            );
            for j0 in (0..n_pad).step_by(16) {
                let mut r = [_mm512_setzero_si512(); 16];
                for (c, r) in r.iter_mut().enumerate().take(n.saturating_sub(j0)) {
                    let col = b.offset((j0 + c) as isize * csb).wrapping_add(p0);
                    let x0 = _mm512_maskz_loadu_ps(lo, col);
                    let x1 = _mm512_maskz_loadu_ps(hi, col.wrapping_add(16));
                    *r = std::mem::transmute::<__m512bh, __m512i>(_mm512_cvtne2ps_pbh(x1, x0));
                }
                store_block(transpose(r), out.add(b_at(n_pad, p0, j0)));
            }
        }
    } else {
        std::ptr::write_bytes(out, 0, k_pad * n_pad);
        for p in 0..k {
            for j in 0..n {
                *out.add(b_at(n_pad, p, j)) =
                    to_bf16(*b.offset(p as isize * rsb + j as isize * csb));
            }
        }
    }
}

/// The 16 x 16 transpose of 32-bit lanes: lane l of register r goes to lane r of register l.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn transpose(mut r: [__m512i; 16]) -> [__m512i; 16] {
    // Pairs of rows interleaved at 32, then 64 bits, then 128-bit lanes exchanged twice.
    let mut t = [_mm512_setzero_si512(); 16];
    for i in 0..8 {
        t[2 * i] = _mm512_unpacklo_epi32(r[2 * i], r[2 * i + 1]);
        t[2 * i + 1] = _mm512_unpackhi_epi32(r[2 * i], r[2 * i + 1]);
    }
    for i in 0..4 {
        r[4 * i] = _mm512_unpacklo_epi64(t[4 * i], t[4 * i + 2]);
        r[4 * i + 1] = _mm512_unpackhi_epi64(t[4 * i], t[4 * i + 2]);
        r[4 * i + 2] = _mm512_unpacklo_epi64(t[4 * i + 1], t[4 * i + 3]);
        r[4 * i + 3] = _mm512_unpackhi_epi64(t[4 * i + 1], t[4 * i + 3]);
    }
    for i in 0..2 {
        for c in 0..4 {
            t[8 * i + c] = _mm512_shuffle_i32x4::<0x88>(r[8 * i + c], r[8 * i + 4 + c]);
            t[8 * i + 4 + c] = _mm512_shuffle_i32x4::<0xdd>(r[8 * i + c], r[8 * i + 4 + c]);
        }
    }
    for c in 0..8 {
        r[c] = _mm512_shuffle_i32x4::<0x88>(t[c], t[8 + c]);
        r[c + 8] = _mm512_shuffle_i32x4::<0xdd>(t[c], t[8 + c]);
    }
    r
}

/// The 16 rows of one packed block (1 KiB, rows 64 bytes apart).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn store_block(rows: [__m512i; 16], block: *mut u16) {
    for (r, row) in rows.iter().enumerate() {
        _mm512_storeu_si512(block.add(32 * r) as *mut __m512i, *row);
    }
}

/// bf16 pairs `(x0[l], x1[l])` in 32-bit lane l.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bf16,avx512bw")]
#[inline]
unsafe fn interleave(x0: __m512, x1: __m512) -> __m512i {
    // cvtne2ps puts x0 in the 16-bit lanes 0..16 and x1 in 16..32; the permute interleaves.
    let halves: __m512i = std::mem::transmute(_mm512_cvtne2ps_pbh(x1, x0));
    let order = _mm512_set_epi16(
        31, 15, 30, 14, 29, 13, 28, 12, 27, 11, 26, 10, 25, 9, 24, 8, 23, 7, 22, 6, 21, 5, 20, 4,
        19, 3, 18, 2, 17, 1, 16, 0,
    );
    _mm512_permutexvar_epi16(order, halves)
}
