//! The product's entry: operands packed into per-thread scratch, then the thread's kernel;
//! the packed layout's addressing.

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;
use std::cell::RefCell;

use super::super::avx512::Epilogue;
use super::Bf16Kernel;
#[cfg(target_arch = "x86_64")]
use super::{amx::amx, dot::dot, kernel::registered_b, pack::pack_a, pack::pack_b};

thread_local! {
    /// Packed A and B (see the module doc); grow once, then reused.
    static PACKED: RefCell<(Vec<Line>, Vec<Line>)> = const { RefCell::new((Vec::new(), Vec::new())) };
}

/// 32 packed values, one cache line: packed operands are held in these so that every tile
/// row is one aligned line. A tile load of rows straddling two lines runs at half the rate
/// (measured on Sapphire Rapids: a 128 x 256 x 128 product's loads and `tdpbf16ps` alone at
/// ~520 GFLOP/s from buffers 16 bytes off a line, ~1100 aligned).
#[derive(Clone, Copy)]
#[repr(C, align(64))]
pub(super) struct Line([u16; 32]);

/// `buffer` grown to at least `len` values; its first value.
pub(super) fn at_least(buffer: &mut Vec<Line>, len: usize) -> *mut u16 {
    let lines = len.div_ceil(32);
    if buffer.len() < lines {
        buffer.resize(lines, Line([0; 32]));
    }
    buffer.as_mut_ptr() as *mut u16
}

/// Rounds to the nearest bf16, ties to even, with subnormals flushed to zero as the
/// hardware conversion (`vcvtneps2bf16`) does; NaN stays NaN.
pub fn to_bf16(x: f32) -> u16 {
    let bits = x.to_bits();
    if x.is_nan() {
        return ((bits >> 16) | 0x40) as u16;
    }
    if bits & 0x7f80_0000 == 0 {
        return ((bits >> 16) & 0x8000) as u16;
    }
    let rounded = bits.wrapping_add(0x7fff + ((bits >> 16) & 1));
    (rounded >> 16) as u16
}

pub fn from_bf16(x: u16) -> f32 {
    f32::from_bits((x as u32) << 16)
}

/// `C = bf16(A) bf16(B) + beta C`, accumulated in f32, then the epilogue; C row-major (`rsc`
/// apart, unit column stride). A and B may have any strides.
///
/// # Safety
/// `kernel.usable()` must be Ok; the pointers and strides must address valid memory for the
/// shapes, and C must not overlap A or B.
#[cfg(target_arch = "x86_64")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn sgemm(
    kernel: Bf16Kernel,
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
    if m == 0 || n == 0 {
        return;
    }
    let (m_pad, k_pad, n_pad) = (
        m.next_multiple_of(16),
        k.next_multiple_of(32),
        n.next_multiple_of(16),
    );
    PACKED.with(|packed| {
        let (lines_a, lines_b) = &mut *packed.borrow_mut();
        let (pa, pb) = (
            at_least(lines_a, m_pad * k_pad),
            at_least(lines_b, k_pad * n_pad),
        );
        pack_a(m, k, a, rsa, csa, m_pad, k_pad, pa);
        let pb = match registered_b(b, k, n, rsb, csb) {
            Some(packed) => packed,
            None => {
                pack_b(k, n, b, rsb, csb, k_pad, n_pad, pb);
                pb as *const u16
            }
        };
        let dims = Dims {
            m,
            n,
            m_pad,
            k_pad,
            n_pad,
        };
        match kernel {
            Bf16Kernel::Amx => amx(dims, pa, pb, beta, c, rsc, &epilogue),
            Bf16Kernel::Avx512Bf16 => dot(dims, pa, pb, beta, c, rsc, &epilogue),
        }
    });
}

#[derive(Clone, Copy)]
pub(super) struct Dims {
    pub m: usize,
    pub n: usize,
    pub m_pad: usize,
    pub k_pad: usize,
    pub n_pad: usize,
}

/// Lanes `0..count` of 16 (count may exceed 16).
#[cfg(target_arch = "x86_64")]
pub(super) fn lanes(count: usize) -> __mmask16 {
    if count >= 16 {
        0xFFFF
    } else {
        ((1u32 << count) - 1) as u16
    }
}

/// Where element (i, p) of A goes in its packed form: blocks of 16 rows x 32 k, one AMX tile
/// (1 KiB) each, so that a tile load reads contiguous memory (rows 4 KiB apart would all fall
/// in the same L1 set), row-major inside a block and block-row by block-row.
#[inline]
pub(super) fn a_at(k_pad: usize, i: usize, p: usize) -> usize {
    ((i / 16) * (k_pad / 32) + p / 32) * 512 + (i % 16) * 32 + p % 32
}

/// Where element (p, j) of B goes: the pair (p, p + 1) of column j side by side, in blocks of
/// 16 pairs x 16 columns (one AMX tile each), block-row by block-row.
#[inline]
pub(super) fn b_at(n_pad: usize, p: usize, j: usize) -> usize {
    let q = p / 2;
    ((q / 16) * (n_pad / 16) + j / 16) * 512 + (q % 16) * 32 + (j % 16) * 2 + p % 2
}
