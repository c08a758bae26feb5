//! Dense f32 GEMM rates: the machine's bound on large matrices, and the GEMM crates compared
//! at the shapes our networks use.

use std::time::Instant;

use hiu_shared::nn::bf16::Bf16Kernel;

/// Runs `f` repeatedly for about `seconds` and returns the calls per second.
pub fn rate(seconds: f64, mut f: impl FnMut()) -> f64 {
    f();
    let start = Instant::now();
    let mut calls = 0u64;
    while start.elapsed().as_secs_f64() < seconds {
        f();
        calls += 1;
    }
    calls as f64 / start.elapsed().as_secs_f64()
}

/// GFLOP/s of the whole machine: one large product per core, all cores at once, in f32
/// (matrixmultiply: the learner benchmark's bound) or, given a bf16 kernel, in bf16.
pub fn machine_gflops(bf16: Option<Bf16Kernel>, size: usize, seconds: f64) -> f64 {
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let kernel = bf16.map_or(Kernel::Matrixmultiply, Kernel::Bf16);
    let handles: Vec<_> = (0..cores)
        .map(|_| {
            std::thread::spawn(move || {
                kernel_gflops(kernel, size, size, size, Layout::AB, false, seconds)
            })
        })
        .collect();
    handles
        .into_iter()
        .map(|h| h.join().expect("GEMM thread"))
        .sum()
}

/// Products of one gradient step at the Navigation2D, Reacher and Tray sizes (shapes:
/// B or B/2 rows, H hidden, trunk inputs O + A, outputs 1 and 2A), as m x k x n.
const STEP_SHAPES: [(usize, usize, usize); 16] = [
    (32, 64, 64),
    (64, 64, 64),
    (64, 4, 64),
    (64, 64, 1),
    (128, 128, 128),
    (256, 128, 128),
    (128, 256, 128),
    (768, 11, 128),
    (11, 768, 128),
    (128, 128, 6),
    (256, 128, 1),
    (128, 256, 256),
    (256, 256, 256),
    (256, 45, 256),
    (256, 256, 14),
    (1, 256, 256),
];

pub fn compare() {
    println!("\n## GEMM kernels at our shapes (one core, GFLOP/s, machine shared: ratios from this run)\n");
    println!("Layouts, each with its step's epilogue: C = A B + bias, then ReLU (forward), A^T B");
    println!(
        "(weight gradient), A B^T zeroed where a ReLU output is not positive (input gradient).\n"
    );
    #[cfg(feature = "compare-gemm")]
    {
        println!("| m x k x n | matrixmultiply | gemm | gemm / mm |\n|---|---|---|---|");
        for (m, k, n) in STEP_SHAPES {
            let mm = kernel_gflops(Kernel::Matrixmultiply, m, k, n, Layout::AB, false, 0.3);
            let g = gemm_crate_gflops(m, k, n, 0.3);
            println!("| {m} x {k} x {n} | {mm:.1} | {g:.1} | {:.2} |", g / mm);
        }
        println!();
    }
    let mut kernels = vec![Kernel::Matrixmultiply];
    if hiu_shared::nn::avx512::available() {
        kernels.push(Kernel::Avx512);
    } else {
        println!("(no AVX-512 here: our f32 kernel left out)");
    }
    for k in Bf16Kernel::ALL {
        match k.usable() {
            Ok(()) => kernels.push(Kernel::Bf16(k)),
            Err(why) => println!("({} left out: {why})", k.name()),
        }
    }
    let names: Vec<&str> = kernels.iter().map(|k| k.name()).collect();
    println!(
        "| m x k x n | layout | {} | best / matrixmultiply |",
        names.join(" | ")
    );
    println!("|---|---|{}---|", "---|".repeat(kernels.len()));
    for (m, k, n) in STEP_SHAPES.into_iter().chain([(1024, 1024, 1024)]) {
        for layout in [Layout::AB, Layout::AtB, Layout::ABt] {
            let rates: Vec<f64> = kernels
                .iter()
                .map(|&kernel| kernel_gflops(kernel, m, k, n, layout, true, 0.2))
                .collect();
            let cells: Vec<String> = rates.iter().map(|r| format!("{r:.1}")).collect();
            let best = rates.iter().copied().fold(0.0, f64::max);
            println!(
                "| {m} x {k} x {n} | {} | {} | {:.2} |",
                layout.name(),
                cells.join(" | "),
                best / rates[0]
            );
        }
    }
    subnormal_inputs();
}

/// Why a gradient step flushes subnormals (`hiu_shared::nn::FlushSubnormals`): the product
/// at the Reacher size with a share of A's entries subnormal, as in a trained agent's backward
/// passes, in the default floating-point mode and flushed, in the same run.
fn subnormal_inputs() {
    use hiu_shared::nn::{gemm_with, Epilogue, FlushSubnormals, Rows, RowsMut, Transpose};
    let (m, k, n) = (256, 128, 128);
    let b: Vec<f32> = (0..k * n).map(|i| (i % 17) as f32 / 17.0 - 0.5).collect();
    let mut c = vec![0.0f32; m * n];
    println!("\n## Subnormal inputs ({m} x {k} x {n}, one core, GFLOP/s)\n");
    println!("| A subnormal | default | flushed | flushed / default |\n|---|---|---|---|");
    for every in [0usize, 1000, 100, 10] {
        let a: Vec<f32> = (0..m * k)
            .map(|i| {
                if every > 0 && i % every == 0 {
                    1e-39
                } else {
                    (i % 13) as f32 / 13.0 - 0.5
                }
            })
            .collect();
        let mut product = || {
            gemm_with(
                Rows::dense(&a, m, k),
                Transpose::No,
                Rows::dense(&b, k, n),
                Transpose::No,
                0.0,
                RowsMut::dense(&mut c, m, n),
                Epilogue::default(),
            )
        };
        let gflops = |calls: f64| 2.0 * (m * k * n) as f64 * calls / 1e9;
        let default = gflops(rate(0.5, &mut product));
        let flushed = {
            let _flush = FlushSubnormals::on_this_thread();
            gflops(rate(0.5, &mut product))
        };
        let share = if every == 0 {
            0.0
        } else {
            100.0 / every as f64
        };
        println!(
            "| {share}% | {default:.1} | {flushed:.1} | {:.1} |",
            flushed / default
        );
    }
}

#[derive(Clone, Copy)]
enum Layout {
    AB,
    /// A read transposed (the dW = x^T dy of a backward pass).
    AtB,
    /// B read transposed (the dx = dy W^T of a backward pass).
    ABt,
}

impl Layout {
    fn name(self) -> &'static str {
        match self {
            Layout::AB => "A B",
            Layout::AtB => "A^T B",
            Layout::ABt => "A B^T",
        }
    }
}

#[derive(Clone, Copy)]
enum Kernel {
    Matrixmultiply,
    /// Our f32 AVX-512 kernel.
    Avx512,
    Bf16(Bf16Kernel),
}

impl Kernel {
    fn name(self) -> &'static str {
        match self {
            Kernel::Matrixmultiply => "matrixmultiply",
            Kernel::Avx512 => "ours f32 (AVX-512)",
            Kernel::Bf16(k) => k.name(),
        }
    }
}

/// GFLOP/s of `kernel` on one m x k x n product in `layout` on the calling thread, with the
/// layout's epilogue in a gradient step when `epilogue` (matrixmultiply, which has none
/// fused, then takes the pass `gemm_with` makes after it).
fn kernel_gflops(
    kernel: Kernel,
    m: usize,
    k: usize,
    n: usize,
    layout: Layout,
    epilogue: bool,
    seconds: f64,
) -> f64 {
    use hiu_shared::nn::{gemm_with, Epilogue, Rows, RowsMut, Transpose};
    let a: Vec<f32> = (0..m * k).map(|i| (i % 13) as f32 / 13.0 - 0.5).collect();
    let b: Vec<f32> = (0..k * n).map(|i| (i % 17) as f32 / 17.0 - 0.5).collect();
    let bias: Vec<f32> = (0..n).map(|j| (j % 7) as f32 / 7.0 - 0.5).collect();
    // A third of a ReLU output positive.
    let relu_output: Vec<f32> = (0..m * n).map(|i| (i % 3) as f32 - 1.0).collect();
    let step = Epilogue {
        bias: (epilogue && matches!(layout, Layout::AB)).then_some(&bias[..]),
        relu: epilogue && matches!(layout, Layout::AB),
        mask: (epilogue && matches!(layout, Layout::ABt)).then(|| Rows::dense(&relu_output, m, n)),
    };
    let fused = hiu_shared::nn::avx512::Epilogue {
        bias: step.bias.map_or(std::ptr::null(), |b| b.as_ptr()),
        relu: step.relu,
        mask: step.mask.map_or(std::ptr::null(), |h| h.row(0).as_ptr()),
        rsm: n as isize,
    };
    let mut c = vec![0.0f32; m * n];
    let (rsa, csa) = match layout {
        Layout::AtB => (1, m as isize),
        _ => (k as isize, 1),
    };
    let (rsb, csb) = match layout {
        Layout::ABt => (1, k as isize),
        _ => (n as isize, 1),
    };
    let (pa, pb, pc) = (a.as_ptr(), b.as_ptr(), c.as_mut_ptr());
    let calls = rate(seconds, || unsafe {
        // SAFETY: the kernel is available (checked by the caller); the strides address the
        // m x k, k x n and m x n buffers above, and C is distinct from A and B.
        match kernel {
            Kernel::Matrixmultiply if epilogue => {
                let (ta, a) = match layout {
                    Layout::AtB => (Transpose::Yes, Rows::dense(&a, k, m)),
                    _ => (Transpose::No, Rows::dense(&a, m, k)),
                };
                let (tb, b) = match layout {
                    Layout::ABt => (Transpose::Yes, Rows::dense(&b, n, k)),
                    _ => (Transpose::No, Rows::dense(&b, k, n)),
                };
                // The f32 kernel off: matrixmultiply, then the epilogue's own pass.
                hiu_shared::nn::avx512::set_enabled(false);
                let c = RowsMut::dense(std::slice::from_raw_parts_mut(pc, m * n), m, n);
                gemm_with(a, ta, b, tb, 0.0, c, step);
                hiu_shared::nn::avx512::set_enabled(true);
            }
            Kernel::Matrixmultiply => matrixmultiply::sgemm(
                m, k, n, 1.0, pa, rsa, csa, pb, rsb, csb, 0.0, pc, n as isize, 1,
            ),
            Kernel::Avx512 => hiu_shared::nn::avx512::sgemm(
                m, k, n, pa, rsa, csa, pb, rsb, csb, 0.0, pc, n as isize, fused,
            ),
            Kernel::Bf16(kernel) => hiu_shared::nn::bf16::sgemm(
                kernel, m, k, n, pa, rsa, csa, pb, rsb, csb, 0.0, pc, n as isize, fused,
            ),
        }
    });
    2.0 * (m * k * n) as f64 * calls / 1e9
}

#[cfg(feature = "compare-gemm")]
fn gemm_crate_gflops(m: usize, k: usize, n: usize, seconds: f64) -> f64 {
    let a = vec![0.5f32; m * k];
    let b = vec![0.25f32; k * n];
    let mut c = vec![0.0f32; m * n];
    let calls = rate(seconds, || unsafe {
        // SAFETY: as for matrixmultiply; strides in elements, row-major.
        gemm::gemm(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            n as isize,
            false,
            a.as_ptr(),
            1,
            k as isize,
            b.as_ptr(),
            1,
            n as isize,
            0.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        )
    });
    2.0 * (m * k * n) as f64 * calls / 1e9
}
