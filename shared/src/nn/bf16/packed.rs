//! Weight matrices packed once for many products.
//!
//! A product packs both operands every time (see `sgemm`), but within one phase of a gradient
//! step the same weights are read by several products: the policy's on s and on s', the
//! actor loss's Q1 on both half-batches. A [`PackedWeights`] holds the packed B operands of
//! such weights; while it is registered with
//! [`Bf16Products::with_weights`](super::Bf16Products::with_weights), a product whose
//! B is one of them (same address, shape and strides) reads the packed copy instead of
//! packing again. The copy is what `pack_b` would have written, so the product's result is
//! the same bit for bit.
//!
//! Nothing tracks later writes to the weights: whoever packs must keep the weights unchanged
//! while the set is registered (the registration borrows the set, so repacking ends it).

use super::kernel::{avx512_bf16_usable, pays, Bf16Kernel};
use super::layout::{at_least, Line};
use crate::nn::{Linear, Rows, Transpose};
use crate::Real;

/// Packed B operands, in a buffer that grows to the largest set packed and is then reused.
#[derive(Default)]
pub struct PackedWeights {
    lines: Vec<Line>,
    entries: Vec<Entry>,
    /// Packed values in use, a multiple of 32 (every operand starts on a line).
    used: usize,
}

/// One packed operand: what it was packed from, and where its packed form starts.
#[derive(Clone, Copy)]
struct Entry {
    address: usize,
    k: usize,
    n: usize,
    rs: isize,
    cs: isize,
    start: usize,
}

impl PackedWeights {
    pub fn new() -> Self {
        Self::default()
    }

    /// Forgets every operand (the buffer stays allocated).
    pub fn clear(&mut self) {
        self.entries.clear();
        self.used = 0;
    }

    /// Packs `op(b)` for the products that will read it as their B operand.
    ///
    /// # Panics
    /// If the CPU has no AVX512-BF16 (the packing's instructions): pack only for a usable
    /// kernel.
    pub fn add(&mut self, b: Rows<'_, f32>, tb: Transpose) {
        avx512_bf16_usable().expect("packing bf16 operands");
        let (k, n, rs, cs) = b.operand_strides(tb);
        let (k_pad, n_pad) = (k.next_multiple_of(32), n.next_multiple_of(16));
        let start = self.used;
        self.used += (k_pad * n_pad).next_multiple_of(32);
        let base = at_least(&mut self.lines, self.used);
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the CPU has AVX512-BF16 (checked above); the view was bounds-checked for
        // these strides, and the buffer holds `used` values.
        unsafe {
            super::pack::pack_b(k, n, b.as_ptr(), rs, cs, k_pad, n_pad, base.add(start))
        };
        self.entries.push(Entry {
            address: b.as_ptr() as usize,
            k,
            n,
            rs,
            cs,
            start,
        });
    }

    /// Packs the forms of `layer`'s weights (in `params`) that products on `rows` rows read
    /// in bf16 on `kernel`: W in `y = x W + b` when `form` is `No`, W^T in `dx = dy W^T` when
    /// `Yes`. Does nothing for other float types, which have no bf16 products.
    pub fn add_layer<R: Real>(
        &mut self,
        kernel: Bf16Kernel,
        layer: &Linear,
        params: &[R],
        rows: usize,
        form: Transpose,
    ) {
        let Some(params) = R::as_f32(params) else {
            return;
        };
        let k = match form {
            Transpose::No => layer.inputs,
            Transpose::Yes => layer.outputs,
        };
        if pays(kernel, rows, k) {
            let w = Rows::dense(layer.weights(params), layer.inputs, layer.outputs);
            self.add(w, form);
        }
    }

    /// The packed form of the k x n operand at `b` with these strides, if this set has it.
    pub(super) fn find(
        &self,
        b: *const f32,
        k: usize,
        n: usize,
        rs: isize,
        cs: isize,
    ) -> Option<*const u16> {
        let e = self
            .entries
            .iter()
            .find(|e| e.address == b as usize && (e.k, e.n, e.rs, e.cs) == (k, n, rs, cs))?;
        Some((self.lines.as_ptr() as *const u16).wrapping_add(e.start))
    }
}
