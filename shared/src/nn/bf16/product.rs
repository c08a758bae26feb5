//! The product's entry: operands packed into per-thread scratch (`layout.rs`), then the
//! thread's kernel.

use std::cell::RefCell;

use super::super::avx512::Epilogue;
use super::layout::{at_least, Dims, Line};
use super::Bf16Kernel;
#[cfg(target_arch = "x86_64")]
use super::{amx::amx, dot::dot, kernel::registered_b, pack::pack_a, pack::pack_b};

thread_local! {
    /// Packed A and B (see the module doc); grow once, then reused.
    static PACKED: RefCell<(Vec<Line>, Vec<Line>)> = const { RefCell::new((Vec::new(), Vec::new())) };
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
