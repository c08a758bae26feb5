//! The packed layout of the bf16 products' operands: cache-line buffers, the conversion to
//! bf16, the product's padded sizes, and where each element of A and B goes. The kernels
//! (`amx`, `dot`), the packing (`pack`, `packed`) and the entry (`product`) all address it.

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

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
