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
//! deterministic. A B operand that several products share (a layer's weights) may instead be
//! packed once and registered for them (see [`PackedWeights`]).
//!
//! Which products run here is decided per shape by [`pays`], from measurements in
//! `hiu-bench gemm`.

mod amx;
mod dot;
mod kernel;
mod layout;
mod pack;
mod packed;
mod product;
#[cfg(test)]
mod tests;

pub use kernel::{pays, thread_kernel, thread_products, Bf16Kernel, Bf16Products, ThreadProducts};
pub use layout::{from_bf16, to_bf16};
pub use packed::PackedWeights;
#[cfg(target_arch = "x86_64")]
pub use product::sgemm;
