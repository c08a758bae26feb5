//! Which bf16 kernel the CPU has and the OS allows, which one a thread's products use, and
//! which products pay for the conversion.

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;
use std::cell::Cell;
use std::marker::PhantomData;
use std::sync::OnceLock;

use super::PackedWeights;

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

pub(super) fn avx512_bf16_usable() -> Result<(), String> {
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

/// What the calling thread's products run on: the kernel (none: f32) and the packed weights
/// they look their B operands up in (null: none).
#[derive(Clone, Copy)]
pub struct ThreadProducts {
    kernel: Option<Bf16Kernel>,
    weights: [*const PackedWeights; MAX_WEIGHT_SETS],
}

// SAFETY: the pointers are only read, and `PackedWeights` is Sync.
unsafe impl Send for ThreadProducts {}
unsafe impl Sync for ThreadProducts {}

/// As many sets as one phase of a gradient step registers (the actor loss: the policy's and
/// Q1's layers, each shared out between two lanes).
const MAX_WEIGHT_SETS: usize = 4;

thread_local! {
    static THREAD_PRODUCTS: Cell<ThreadProducts> = const {
        Cell::new(ThreadProducts {
            kernel: None,
            weights: [std::ptr::null(); MAX_WEIGHT_SETS],
        })
    };
}

/// The bf16 kernel of the calling thread's products (none: f32).
pub fn thread_kernel() -> Option<Bf16Kernel> {
    THREAD_PRODUCTS.with(|t| t.get().kernel)
}

/// The calling thread's product setting, for another thread to take on with
/// [`Bf16Products::take_on`].
pub fn thread_products() -> ThreadProducts {
    THREAD_PRODUCTS.with(Cell::get)
}

/// The packed form of B (k x n at `b` with these strides) among the calling thread's
/// registered weights, if there.
pub(super) fn registered_b(
    b: *const f32,
    k: usize,
    n: usize,
    rs: isize,
    cs: isize,
) -> Option<*const u16> {
    let weights = THREAD_PRODUCTS.with(|t| t.get().weights);
    weights
        .iter()
        .take_while(|w| !w.is_null())
        // SAFETY: a registered set outlives its registration (the guard borrows it).
        .find_map(|&w| unsafe { &*w }.find(b, k, n, rs, cs))
}

/// While alive, the calling thread's f32 products run on `kernel` where [`pays`] says so
/// (`None`: all in f32), reading registered packed weights; on drop the previous setting
/// returns.
pub struct Bf16Products<'a> {
    saved: ThreadProducts,
    weights: PhantomData<&'a PackedWeights>,
}

impl Bf16Products<'static> {
    /// # Panics
    /// If `kernel` is not usable here: the caller checks [`Bf16Kernel::usable`] first.
    pub fn on_this_thread(kernel: Option<Bf16Kernel>) -> Self {
        if let Some(k) = kernel {
            if let Err(why) = k.usable() {
                panic!("{} products requested, but {why}", k.name());
            }
        }
        Self::set(ThreadProducts {
            kernel,
            weights: [std::ptr::null(); MAX_WEIGHT_SETS],
        })
    }

    /// Takes on another thread's setting (from [`thread_products`]).
    ///
    /// # Safety
    /// The weights registered in `setting` must outlive this guard: the thread that
    /// registered them keeps its registration until this guard is dropped.
    pub unsafe fn take_on(setting: ThreadProducts) -> Self {
        Self::set(setting)
    }
}

impl<'a> Bf16Products<'a> {
    /// Keeps the calling thread's kernel; its products read B from `sets` where they hold
    /// it, instead of packing it (see [`PackedWeights`]).
    ///
    /// # Panics
    /// With more than four sets.
    pub fn with_weights(sets: &[&'a PackedWeights]) -> Self {
        assert!(
            sets.len() <= MAX_WEIGHT_SETS,
            "{} weight sets registered, at most {MAX_WEIGHT_SETS} fit",
            sets.len()
        );
        let mut weights = [std::ptr::null(); MAX_WEIGHT_SETS];
        for (w, &set) in weights.iter_mut().zip(sets) {
            *w = set as *const PackedWeights;
        }
        Self::set(ThreadProducts {
            kernel: thread_kernel(),
            weights,
        })
    }

    fn set(setting: ThreadProducts) -> Self {
        Bf16Products {
            saved: THREAD_PRODUCTS.with(|t| t.replace(setting)),
            weights: PhantomData,
        }
    }
}

impl Drop for Bf16Products<'_> {
    fn drop(&mut self) {
        THREAD_PRODUCTS.with(|t| t.set(self.saved));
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
