//! Mixed-precision products: operands rounded to bfloat16, products accumulated and returned
//! in f32.
//!
//! bf16 keeps f32's 8-bit exponent and 8 bits of its mantissa, so a rounded operand is within
//! 2^-9 of its value (relative) and a k-term dot product within about 2^-8 sqrt(k) of
//! `sum |a| |b|`; accumulation stays f32. Two kernels, chosen once by what the CPU has and the
//! OS allows (see [`Bf16Kernel::best`]):
//!
//! - AMX (`tdpbf16ps`, Sapphire Rapids and later): 16 x 16 f32 accumulator tiles, each step
//!   consuming 16 x 32 bf16 of A and 32 x 16 of B; four accumulators (a 32 x 32 block of C)
//!   fed by two A and two B tiles, the eight tile registers;
//! - AVX512-BF16 (`vdpbf16ps`, also on AMD Zen 4): the layout of the f32 kernel in
//!   `avx512.rs`, 8 x 32 outputs in 16 zmm accumulators, each instruction a pair of k terms.
//!
//! Both read the same packed operands, converted with round-to-nearest-even into per-thread
//! scratch that grows once and is then reused: A in blocks of 16 rows x 32 k, B in blocks of
//! 16 k pairs x 16 columns with each pair side by side (the "VNNI" layout both instructions
//! take), every block one 1 KiB tile (see `a_at`, `b_at`); padding to whole blocks is zero, so
//! it adds nothing to any sum. The summation order is fixed by the shape, so results are
//! deterministic.
//!
//! Which products run here is decided per shape by [`pays`], from measurements in
//! `hiu-bench gemm`.

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;
use std::cell::{Cell, RefCell};
use std::sync::OnceLock;

use super::avx512::Epilogue;

/// A bf16 product kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bf16Kernel {
    /// Intel AMX tiles (`tdpbf16ps`).
    Amx,
    /// AVX512-BF16 dot products (`vdpbf16ps`).
    Avx512Bf16,
}

impl Bf16Kernel {
    pub const ALL: [Bf16Kernel; 2] = [Bf16Kernel::Amx, Bf16Kernel::Avx512Bf16];

    pub fn name(self) -> &'static str {
        match self {
            Bf16Kernel::Amx => "amx-bf16",
            Bf16Kernel::Avx512Bf16 => "avx512-bf16",
        }
    }

    /// Whether this kernel can run in this process, or why not.
    pub fn usable(self) -> Result<(), String> {
        match self {
            Bf16Kernel::Amx => AMX.get_or_init(amx_usable).clone(),
            Bf16Kernel::Avx512Bf16 => avx512_bf16_usable(),
        }
    }

    /// The fastest kernel usable here: AMX, else AVX512-BF16, else none.
    pub fn best() -> Option<Bf16Kernel> {
        Self::ALL.into_iter().find(|k| k.usable().is_ok())
    }
}

/// Whether AMX was granted, asked once per process (the grant is process-wide).
static AMX: OnceLock<Result<(), String>> = OnceLock::new();

fn avx512_bf16_usable() -> Result<(), String> {
    #[cfg(target_arch = "x86_64")]
    {
        // avx512bw for the 16-bit permutes of the packing.
        if std::is_x86_feature_detected!("avx512bf16") && std::is_x86_feature_detected!("avx512bw")
        {
            return Ok(());
        }
    }
    Err("the CPU has no AVX512-BF16".into())
}

/// AMX needs the CPU's AMX-TILE and AMX-BF16, our packing's AVX512-BF16, and the kernel's
/// permission for the 8 KiB tile state: Linux grants it on `arch_prctl(ARCH_REQ_XCOMP_PERM,
/// XFEATURE_XTILEDATA)`; without it the first tile instruction faults.
fn amx_usable() -> Result<(), String> {
    #[cfg(all(target_arch = "x86_64", target_os = "linux"))]
    {
        // AVX512-BF16 first: it also tells that CPUID leaf 7 exists. Leaf 7, subleaf 0, EDX:
        // bit 22 AMX-BF16, bit 24 AMX-TILE.
        avx512_bf16_usable().map_err(|_| "the CPU has no AMX-BF16".to_string())?;
        let edx = __cpuid_count(7, 0).edx;
        if edx & (1 << 22) == 0 || edx & (1 << 24) == 0 {
            return Err("the CPU has no AMX-BF16".into());
        }
        const ARCH_REQ_XCOMP_PERM: libc::c_long = 0x1023;
        const XFEATURE_XTILEDATA: libc::c_long = 18;
        // SAFETY: a plain system call with integer arguments.
        let ret = unsafe {
            libc::syscall(
                libc::SYS_arch_prctl,
                ARCH_REQ_XCOMP_PERM,
                XFEATURE_XTILEDATA,
            )
        };
        if ret != 0 {
            return Err(format!(
                "Linux refused the AMX tile state (arch_prctl ARCH_REQ_XCOMP_PERM: {})",
                std::io::Error::last_os_error()
            ));
        }
        Ok(())
    }
    #[cfg(not(all(target_arch = "x86_64", target_os = "linux")))]
    {
        Err("AMX is used only on x86-64 Linux".into())
    }
}

thread_local! {
    /// The kernel this thread's products use, or none (f32).
    static THREAD_KERNEL: Cell<Option<Bf16Kernel>> = const { Cell::new(None) };
    /// Packed A and B (see the module doc); grow once, then reused.
    static PACKED: RefCell<(Vec<Line>, Vec<Line>)> = const { RefCell::new((Vec::new(), Vec::new())) };
}

/// 32 packed values, one cache line: packed operands are held in these so that every tile
/// row is one aligned line. A tile load of rows straddling two lines runs at half the rate
/// (measured on Sapphire Rapids: a 128 x 256 x 128 product's loads and `tdpbf16ps` alone at
/// ~520 GFLOP/s from buffers 16 bytes off a line, ~1100 aligned).
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Line([u16; 32]);

/// `buffer` grown to at least `len` values; its first value.
fn at_least(buffer: &mut Vec<Line>, len: usize) -> *mut u16 {
    let lines = len.div_ceil(32);
    if buffer.len() < lines {
        buffer.resize(lines, Line([0; 32]));
    }
    buffer.as_mut_ptr() as *mut u16
}

/// The bf16 kernel of the calling thread's products (none: f32).
pub fn thread_kernel() -> Option<Bf16Kernel> {
    THREAD_KERNEL.with(Cell::get)
}

/// While alive, the calling thread's f32 products run on `kernel` where [`pays`] says so
/// (`None`: all in f32); on drop the previous setting returns.
pub struct Bf16Products {
    saved: Option<Bf16Kernel>,
}

impl Bf16Products {
    /// # Panics
    /// If `kernel` is not usable here: the caller checks [`Bf16Kernel::usable`] first.
    pub fn on_this_thread(kernel: Option<Bf16Kernel>) -> Self {
        if let Some(k) = kernel {
            if let Err(why) = k.usable() {
                panic!("{} products requested, but {why}", k.name());
            }
        }
        Bf16Products {
            saved: THREAD_KERNEL.with(|t| t.replace(kernel)),
        }
    }
}

impl Drop for Bf16Products {
    fn drop(&mut self) {
        THREAD_KERNEL.with(|t| t.set(self.saved));
    }
}

/// Whether an `m x k` by `k x n` product is worth converting to bf16, whatever n and the
/// operands' layouts.
///
/// Measured with `hiu-bench gemm` on one core of a Sapphire Rapids Xeon loaded by other work
/// (so only the ratios within one run count), AMX against the better f32 kernel: 256x128x128
/// 623 against 89 GFLOP/s, the weight gradient x^T dy at 128x256x128 523 against 125, the
/// input gradient dy W^T at 256x128x128 557 against 129; the outputs of width 1 and 2A gain
/// as well, as the f32 kernels fill few of their 32 columns (256x128x1 12 against 4; weight
/// gradients 256x256x14 94 against 47, 256x128x1 10 against 5). Packing costs a pass over both
/// operands, so the products that stay f32 are those with `k < 16` (the trunks' `O + A`
/// inputs and the output layers' input gradients, padded to 32: 64x4x64 32 against 48) and
/// `m < 10`: AMX pads m to 16, so its time is flat below 16 rows while the f32 kernels' falls
/// with m (batch-1 actor forwards, 1x256x256, 9 against 37; the trunks' weight gradients, 11
/// rows, 98 against 67, so break-even lies near 8).
///
/// AVX512-BF16 takes the same shapes. On Sapphire Rapids `vdpbf16ps` runs at the f32 FMA's
/// rate, so there it loses to f32 at every shape measured (AMX is chosen there anyway); on
/// AMD Zen 4 it has twice the FMA's rate, which is why it is kept: unmeasured here.
pub fn pays(_kernel: Bf16Kernel, m: usize, k: usize) -> bool {
    m >= 10 && k >= 16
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
        pack_b(k, n, b, rsb, csb, k_pad, n_pad, pb);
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
struct Dims {
    m: usize,
    n: usize,
    m_pad: usize,
    k_pad: usize,
    n_pad: usize,
}

/// Lanes `0..count` of 16 (count may exceed 16).
#[cfg(target_arch = "x86_64")]
fn lanes(count: usize) -> __mmask16 {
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
fn a_at(k_pad: usize, i: usize, p: usize) -> usize {
    ((i / 16) * (k_pad / 32) + p / 32) * 512 + (i % 16) * 32 + p % 32
}

/// Where element (p, j) of B goes: the pair (p, p + 1) of column j side by side, in blocks of
/// 16 pairs x 16 columns (one AMX tile each), block-row by block-row.
#[inline]
fn b_at(n_pad: usize, p: usize, j: usize) -> usize {
    let q = p / 2;
    ((q / 16) * (n_pad / 16) + j / 16) * 512 + (q % 16) * 32 + (j % 16) * 2 + p % 2
}

/// A into `out` at `a_at`, zero outside `m x k`. Each packed element is written once
/// (padding included), so no pass clears the buffer first.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bf16,avx512bw")]
#[allow(clippy::too_many_arguments)]
unsafe fn pack_a(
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
unsafe fn pack_b(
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
unsafe fn amx(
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
    let stride = 64usize; // bytes between a packed tile's rows
    let c_stride = rsc as usize * 4;
    let plain = e.bias.is_null() && !e.relu && e.mask.is_null() && (beta == 0.0 || beta == 1.0);
    // Whether the `size` x `size` block of C at (i, j) accumulates in place.
    let in_place = |i: usize, j: usize, size: usize| plain && i + size <= d.m && j + size <= d.n;
    // Wrapping: the corners of blocks at C's edges are computed but only used inside C.
    let at = |i: usize, j: usize| c.wrapping_offset(i as isize * rsc + j as isize);
    let mut tiles = [
        CTile([0.0; 256]),
        CTile([0.0; 256]),
        CTile([0.0; 256]),
        CTile([0.0; 256]),
    ];
    let mut i = 0;
    while i < d.m_pad {
        let mut j = 0;
        while j < d.n_pad {
            if i + 32 <= d.m_pad && j + 32 <= d.n_pad {
                let direct = in_place(i, j, 32);
                let c_tiles = [at(i, j), at(i, j + 16), at(i + 16, j), at(i + 16, j + 16)];
                if direct && beta == 1.0 {
                    asm!(
                        "tileloadd tmm0, [{t0} + {s}*1]",
                        "tileloadd tmm1, [{t1} + {s}*1]",
                        "tileloadd tmm2, [{t2} + {s}*1]",
                        "tileloadd tmm3, [{t3} + {s}*1]",
                        t0 = in(reg) c_tiles[0],
                        t1 = in(reg) c_tiles[1],
                        t2 = in(reg) c_tiles[2],
                        t3 = in(reg) c_tiles[3],
                        s = in(reg) c_stride,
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
                    (c_tiles, c_stride)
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
                        store_tile(d, tile, i + 16 * (t / 2), j + 16 * (t % 2), beta, c, rsc, e);
                    }
                }
                j += 32;
            } else {
                // An edge: the 16 x 16 tiles of this block one at a time.
                for (di, dj) in [(0, 0), (0, 16), (16, 0), (16, 16)] {
                    let (ti, tj) = (i + di, j + dj);
                    if ti >= d.m_pad || tj >= d.n_pad {
                        continue;
                    }
                    let direct = in_place(ti, tj, 16);
                    if direct && beta == 1.0 {
                        asm!(
                            "tileloadd tmm0, [{t} + {s}*1]",
                            t = in(reg) at(ti, tj),
                            s = in(reg) c_stride,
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
                        (at(ti, tj), c_stride)
                    } else {
                        (tiles[0].0.as_mut_ptr(), 64)
                    };
                    asm!(
                        "tilestored [{t} + {s}*1], tmm0",
                        t = in(reg) dst,
                        s = in(reg) s,
                        options(nostack),
                    );
                    if !direct {
                        store_tile(d, &tiles[0], ti, tj, beta, c, rsc, e);
                    }
                }
                j += 32;
            }
        }
        i += 32;
    }
    // Gives the tile state back, so that the kernel need not save 8 KiB of it at switches.
    asm!("tilerelease", options(nostack, nomem));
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
        super::avx512::finish(acc, c, rsc, i + r, j, cols, beta, e);
    }
}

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
unsafe fn dot(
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
                super::avx512::finish(acc0[r], c, rsc, i + r, j, lanes(d.n - j), beta, e);
                if two {
                    super::avx512::finish(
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Each packing path (row-major, transposed, any strides) against `to_bf16` placed at
    /// `a_at` / `b_at`, over tile edges, into a buffer left full of NaNs by an earlier product:
    /// every packed element, padding included, must be written (padding as zero).
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn every_packing_path_writes_the_whole_padded_block() {
        if avx512_bf16_usable().is_err() {
            eprintln!("SKIPPED: the CPU has no AVX512-BF16");
            return;
        }
        let mut rng = crate::Rng::new(3);
        for (rows, cols) in [
            (1usize, 1usize),
            (15, 33),
            (16, 32),
            (17, 31),
            (33, 64),
            (64, 17),
            (100, 2),
        ] {
            let (rows_pad_a, cols_pad_a) = (rows.next_multiple_of(16), cols.next_multiple_of(32));
            let (rows_pad_b, cols_pad_b) = (rows.next_multiple_of(32), cols.next_multiple_of(16));
            let x: Vec<f32> = (0..rows * cols).map(|_| rng.normal() as f32).collect();
            // The same matrix stored row-major, transposed (column-major) and with both
            // strides above one (every other element of a buffer twice as long).
            let xt: Vec<f32> = (0..rows * cols)
                .map(|t| x[(t % rows) * cols + t / rows])
                .collect();
            let spread: Vec<f32> = x.iter().flat_map(|&v| [v, f32::NAN]).collect();
            let stored: [(&[f32], isize, isize); 3] = [
                (&x, cols as isize, 1),
                (&xt, 1, rows as isize),
                (&spread, 2 * cols as isize, 2),
            ];
            for (data, rs, cs) in stored {
                let mut out = vec![0xFFFFu16; rows_pad_a * cols_pad_a];
                // SAFETY: the CPU has AVX512-BF16 (checked above); `data` holds the matrix at
                // these strides, and `out` the padded blocks.
                unsafe {
                    pack_a(
                        rows,
                        cols,
                        data.as_ptr(),
                        rs,
                        cs,
                        rows_pad_a,
                        cols_pad_a,
                        out.as_mut_ptr(),
                    )
                };
                for i in 0..rows_pad_a {
                    for p in 0..cols_pad_a {
                        let want = if i < rows && p < cols {
                            to_bf16(x[i * cols + p])
                        } else {
                            0
                        };
                        assert_eq!(
                            out[a_at(cols_pad_a, i, p)],
                            want,
                            "A {rows}x{cols} ({rs}, {cs}) at ({i}, {p})"
                        );
                    }
                }
                let mut out = vec![0xFFFFu16; rows_pad_b * cols_pad_b];
                // SAFETY: as above.
                unsafe {
                    pack_b(
                        rows,
                        cols,
                        data.as_ptr(),
                        rs,
                        cs,
                        rows_pad_b,
                        cols_pad_b,
                        out.as_mut_ptr(),
                    )
                };
                for p in 0..rows_pad_b {
                    for j in 0..cols_pad_b {
                        let want = if p < rows && j < cols {
                            to_bf16(x[p * cols + j])
                        } else {
                            0
                        };
                        assert_eq!(
                            out[b_at(cols_pad_b, p, j)],
                            want,
                            "B {rows}x{cols} ({rs}, {cs}) at ({p}, {j})"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn rounding_is_to_nearest_even() {
        assert_eq!(to_bf16(1.0), 0x3f80);
        // 1 + 2^-8 is halfway between 1 and 1 + 2^-7: ties go to the even mantissa (1.0).
        assert_eq!(from_bf16(to_bf16(1.0 + 2f32.powi(-8))), 1.0);
        // 1 + 3 2^-8 is halfway between 1 + 2^-7 and 1 + 2^-6: even is 1 + 2^-6.
        assert_eq!(
            from_bf16(to_bf16(1.0 + 3.0 * 2f32.powi(-8))),
            1.0 + 2f32.powi(-6)
        );
        assert_eq!(from_bf16(to_bf16(-2.5)), -2.5);
        assert_eq!(to_bf16(1e-39), 0);
        assert!(from_bf16(to_bf16(f32::NAN)).is_nan());
        assert_eq!(from_bf16(to_bf16(f32::INFINITY)), f32::INFINITY);
    }
}
