//! Subnormal floats flushed to zero while a guard lives, on the thread that holds it.
//!
//! A trained agent's gradients are full of subnormal numbers (below 1.2e-38 in f32):
//! at 67,500 Reacher steps 12% of the policy's Adam first moments were subnormal. x86 cores
//! take a slow path for every arithmetic operation that touches one. Our AVX-512 kernel at
//! 256x128x128 measured 89 GFLOP/s on normal inputs, 34 with 1% of A subnormal and 5.6 with
//! 10%. A Reacher run at 67,500 steps made 15 gradient steps per second where the benchmark on
//! fresh weights made 69 at the same time, and flushing halved a Pusher iteration at 30,000
//! steps (256 s to 124 s, side by side).
//! Flushing them (FTZ: results become zero; DAZ: inputs count as zero) loses nothing the
//! learning could use: a subnormal weight or gradient moves no loss that f32 can represent.
//!
//! On x86-64 this sets two bits of the thread's MXCSR; elsewhere it does nothing.

/// The calling thread's floating-point control word (x86-64: MXCSR; elsewhere 0).
pub fn float_mode() -> u32 {
    #[cfg(target_arch = "x86_64")]
    {
        let mut mode = 0u32;
        // SAFETY: stmxcsr stores the 4-byte MXCSR into `mode`, which is valid and writable.
        unsafe {
            std::arch::asm!("stmxcsr [{}]", in(reg) &mut mode, options(nostack, preserves_flags));
        }
        mode
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        0
    }
}

/// Gives the calling thread the subnormal handling (flushed or not) of `mode`, a value from
/// [`float_mode`]; every other bit of the thread's mode (rounding, exception masks) stays.
pub fn set_float_mode(mode: u32) {
    #[cfg(target_arch = "x86_64")]
    {
        let mode = (float_mode() & !FLUSH_BITS) | (mode & FLUSH_BITS);
        // SAFETY: ldmxcsr reads 4 bytes from `mode`, which is the thread's current MXCSR with
        // only FTZ and DAZ changed: no reserved bit is set (which would fault) and rounding
        // and exception masks stay as Rust expects them.
        unsafe {
            std::arch::asm!("ldmxcsr [{}]", in(reg) &mode, options(nostack, readonly, preserves_flags));
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = mode;
}

/// MXCSR's flush-to-zero (bit 15) and denormals-are-zero (bit 6).
const FLUSH_BITS: u32 = 0x8000 | 0x0040;

/// While alive, arithmetic on this thread treats subnormal inputs and results as zero; on drop
/// the thread's previous mode returns.
pub struct FlushSubnormals {
    saved: u32,
}

impl FlushSubnormals {
    pub fn on_this_thread() -> Self {
        let saved = float_mode();
        set_float_mode(saved | FLUSH_BITS);
        FlushSubnormals { saved }
    }
}

impl Drop for FlushSubnormals {
    fn drop(&mut self) {
        set_float_mode(self.saved);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Computed at run time so that the compiler cannot fold it.
    fn halve(x: f32) -> f32 {
        std::hint::black_box(x) * 0.5
    }

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn subnormals_are_zero_inside_the_guard_and_return_after_it() {
        let tiny = f32::MIN_POSITIVE; // the smallest normal float
        assert!(
            halve(tiny) > 0.0 && halve(tiny) < f32::MIN_POSITIVE,
            "subnormal by default"
        );
        let subnormal = std::hint::black_box(halve(tiny));
        {
            let _flush = FlushSubnormals::on_this_thread();
            assert_eq!(halve(tiny), 0.0, "FTZ: a subnormal result becomes zero");
            assert_eq!(
                std::hint::black_box(subnormal) * 4.0,
                0.0,
                "DAZ: a subnormal input counts as zero"
            );
            assert_eq!(halve(1.0), 0.5, "normal numbers are untouched");
        }
        assert!(halve(tiny) > 0.0, "the previous mode is back");
        assert_eq!(subnormal * 4.0, 2.0 * tiny);
    }
}
