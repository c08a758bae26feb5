//! The AMX kernel (`tdpbf16ps`).

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

use super::super::avx512::Epilogue;
use super::layout::{a_at, b_at, lanes, Dims};

/// The 64-byte AMX tile configuration: palette 1, tiles 0..8 all 16 rows of 64 bytes.
#[repr(C, align(64))]
struct TileConfig([u8; 64]);

impl TileConfig {
    fn all_full() -> Self {
        let mut cfg = [0u8; 64];
        cfg[0] = 1;
        for t in 0..8 {
            cfg[16 + 2 * t] = 64; // bytes per row (little-endian u16)
            cfg[48 + t] = 16; // rows
        }
        TileConfig(cfg)
    }
}

/// One 16 x 16 f32 tile as stored from an accumulator.
#[repr(C, align(64))]
struct CTile([f32; 256]);

/// The AMX product: tiles 0-3 accumulate a 32 x 32 block of C, 4-5 hold A, 6-7 hold B.
///
/// Without an epilogue, and with beta 0 or 1, a tile lying wholly inside C accumulates in
/// place: loaded from C (beta 1) or zeroed, then stored straight back, with no pass through
/// a stored copy. The summation order still depends only on the shape.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn amx(
    d: Dims,
    pa: *const u16,
    pb: *const u16,
    beta: f32,
    c: *mut f32,
    rsc: isize,
    e: &Epilogue,
) {
    use std::arch::asm;
    let cfg = TileConfig::all_full();
    asm!("ldtilecfg [{}]", in(reg) cfg.0.as_ptr(), options(nostack, readonly));
    let product = Product {
        d,
        pa,
        pb,
        beta,
        c,
        rsc,
        e,
        plain: e.bias.is_null() && !e.relu && e.mask.is_null() && (beta == 0.0 || beta == 1.0),
    };
    let mut tiles = [
        CTile([0.0; 256]),
        CTile([0.0; 256]),
        CTile([0.0; 256]),
        CTile([0.0; 256]),
    ];
    for i in (0..d.m_pad).step_by(32) {
        for j in (0..d.n_pad).step_by(32) {
            if i + 32 <= d.m_pad && j + 32 <= d.n_pad {
                product.block(i, j, &mut tiles);
            } else {
                // An edge: the 16 x 16 tiles of this block one at a time.
                for (di, dj) in [(0, 0), (0, 16), (16, 0), (16, 16)] {
                    if i + di < d.m_pad && j + dj < d.n_pad {
                        product.tile(i + di, j + dj, &mut tiles[0]);
                    }
                }
            }
        }
    }
    // Gives the tile state back, so that the kernel need not save 8 KiB of it at switches.
    asm!("tilerelease", options(nostack, nomem));
}

/// One AMX product's operands and destination.
struct Product<'a> {
    d: Dims,
    pa: *const u16,
    pb: *const u16,
    beta: f32,
    c: *mut f32,
    rsc: isize,
    e: &'a Epilogue,
    /// No epilogue and beta 0 or 1: tiles inside C may accumulate in place.
    plain: bool,
}

/// Bytes between a packed tile's rows.
const PACKED_STRIDE: usize = 64;

#[cfg(target_arch = "x86_64")]
impl Product<'_> {
    /// Whether the `size` x `size` block of C at (i, j) accumulates in place.
    fn in_place(&self, i: usize, j: usize, size: usize) -> bool {
        self.plain && i + size <= self.d.m && j + size <= self.d.n
    }

    /// C's element (i, j); wrapping: the corners of blocks at C's edges are computed but only
    /// used inside C.
    fn at(&self, i: usize, j: usize) -> *mut f32 {
        self.c.wrapping_offset(i as isize * self.rsc + j as isize)
    }

    fn c_stride(&self) -> usize {
        self.rsc as usize * 4
    }

    /// The 32 x 32 block of C at (i, j), in tiles 0-3 (`tiles` holds them when C cannot).
    #[target_feature(enable = "avx512f")]
    unsafe fn block(&self, i: usize, j: usize, tiles: &mut [CTile; 4]) {
        use std::arch::asm;
        let (d, pa, pb, stride) = (self.d, self.pa, self.pb, PACKED_STRIDE);
        let direct = self.in_place(i, j, 32);
        let c_tiles = [
            self.at(i, j),
            self.at(i, j + 16),
            self.at(i + 16, j),
            self.at(i + 16, j + 16),
        ];
        if direct && self.beta == 1.0 {
            asm!(
                "tileloadd tmm0, [{t0} + {s}*1]",
                "tileloadd tmm1, [{t1} + {s}*1]",
                "tileloadd tmm2, [{t2} + {s}*1]",
                "tileloadd tmm3, [{t3} + {s}*1]",
                t0 = in(reg) c_tiles[0],
                t1 = in(reg) c_tiles[1],
                t2 = in(reg) c_tiles[2],
                t3 = in(reg) c_tiles[3],
                s = in(reg) self.c_stride(),
                options(nostack, readonly),
            );
        } else {
            asm!(
                "tilezero tmm0",
                "tilezero tmm1",
                "tilezero tmm2",
                "tilezero tmm3",
                options(nostack)
            );
        }
        for kk in (0..d.k_pad).step_by(32) {
            asm!(
                "tileloadd tmm4, [{a0} + {sa}*1]",
                "tileloadd tmm6, [{b0} + {sb}*1]",
                "tileloadd tmm5, [{a1} + {sa}*1]",
                "tileloadd tmm7, [{b1} + {sb}*1]",
                "tdpbf16ps tmm0, tmm4, tmm6",
                "tdpbf16ps tmm1, tmm4, tmm7",
                "tdpbf16ps tmm2, tmm5, tmm6",
                "tdpbf16ps tmm3, tmm5, tmm7",
                a0 = in(reg) pa.add(a_at(d.k_pad, i, kk)),
                a1 = in(reg) pa.add(a_at(d.k_pad, i + 16, kk)),
                b0 = in(reg) pb.add(b_at(d.n_pad, kk, j)),
                b1 = in(reg) pb.add(b_at(d.n_pad, kk, j + 16)),
                sa = in(reg) stride,
                sb = in(reg) stride,
                options(nostack, readonly),
            );
        }
        let (dst, s) = if direct {
            (c_tiles, self.c_stride())
        } else {
            (tiles.each_mut().map(|t| t.0.as_mut_ptr()), 64)
        };
        asm!(
            "tilestored [{t0} + {s}*1], tmm0",
            "tilestored [{t1} + {s}*1], tmm1",
            "tilestored [{t2} + {s}*1], tmm2",
            "tilestored [{t3} + {s}*1], tmm3",
            t0 = in(reg) dst[0],
            t1 = in(reg) dst[1],
            t2 = in(reg) dst[2],
            t3 = in(reg) dst[3],
            s = in(reg) s,
            options(nostack),
        );
        if !direct {
            for (t, tile) in tiles.iter().enumerate() {
                let (ti, tj) = (i + 16 * (t / 2), j + 16 * (t % 2));
                store_tile(d, tile, ti, tj, self.beta, self.c, self.rsc, self.e);
            }
        }
    }

    /// The 16 x 16 tile of C at (ti, tj), in tile 0 (`tile` holds it when C cannot).
    #[target_feature(enable = "avx512f")]
    unsafe fn tile(&self, ti: usize, tj: usize, tile: &mut CTile) {
        use std::arch::asm;
        let (d, pa, pb, stride) = (self.d, self.pa, self.pb, PACKED_STRIDE);
        let direct = self.in_place(ti, tj, 16);
        if direct && self.beta == 1.0 {
            asm!(
                "tileloadd tmm0, [{t} + {s}*1]",
                t = in(reg) self.at(ti, tj),
                s = in(reg) self.c_stride(),
                options(nostack, readonly),
            );
        } else {
            asm!("tilezero tmm0", options(nostack));
        }
        for kk in (0..d.k_pad).step_by(32) {
            asm!(
                "tileloadd tmm4, [{a} + {sa}*1]",
                "tileloadd tmm6, [{b} + {sb}*1]",
                "tdpbf16ps tmm0, tmm4, tmm6",
                a = in(reg) pa.add(a_at(d.k_pad, ti, kk)),
                b = in(reg) pb.add(b_at(d.n_pad, kk, tj)),
                sa = in(reg) stride,
                sb = in(reg) stride,
                options(nostack, readonly),
            );
        }
        let (dst, s) = if direct {
            (self.at(ti, tj), self.c_stride())
        } else {
            (tile.0.as_mut_ptr(), 64)
        };
        asm!(
            "tilestored [{t} + {s}*1], tmm0",
            t = in(reg) dst,
            s = in(reg) s,
            options(nostack),
        );
        if !direct {
            store_tile(d, tile, ti, tj, self.beta, self.c, self.rsc, self.e);
        }
    }
}

/// The rows and columns of a stored 16 x 16 tile at (i, j) that lie inside C.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
#[allow(clippy::too_many_arguments)]
unsafe fn store_tile(
    d: Dims,
    tile: &CTile,
    i: usize,
    j: usize,
    beta: f32,
    c: *mut f32,
    rsc: isize,
    e: &Epilogue,
) {
    if i >= d.m || j >= d.n {
        return;
    }
    let cols = lanes(d.n - j);
    for r in 0..16.min(d.m - i) {
        let acc = _mm512_load_ps(tile.0.as_ptr().add(16 * r));
        super::super::avx512::finish(acc, c, rsc, i + r, j, cols, beta, e);
    }
}
