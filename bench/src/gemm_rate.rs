//! Dense f32 GEMM rates: the machine's bound on large matrices, and the GEMM crates compared
//! at the shapes our networks use.

use std::time::Instant;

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

fn matrixmultiply_product(m: usize, k: usize, n: usize, a: &[f32], b: &[f32], c: &mut [f32]) {
    // SAFETY: a is m x k, b is k x n, c is m x n, all row-major and distinct.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            k as isize,
            1,
            b.as_ptr(),
            n as isize,
            1,
            0.0,
            c.as_mut_ptr(),
            n as isize,
            1,
        )
    }
}

/// GFLOP/s of one m x k x n product on the calling thread.
pub fn single_core_gflops(m: usize, k: usize, n: usize, seconds: f64) -> f64 {
    let a = vec![0.5f32; m * k];
    let b = vec![0.25f32; k * n];
    let mut c = vec![0.0f32; m * n];
    2.0 * (m * k * n) as f64 * rate(seconds, || matrixmultiply_product(m, k, n, &a, &b, &mut c))
        / 1e9
}

/// GFLOP/s of the whole machine: one large product per core, all cores at once.
pub fn machine_gflops(size: usize, seconds: f64) -> f64 {
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let handles: Vec<_> = (0..cores)
        .map(|_| std::thread::spawn(move || single_core_gflops(size, size, size, seconds)))
        .collect();
    handles
        .into_iter()
        .map(|h| h.join().expect("GEMM thread"))
        .sum()
}

pub fn compare() {
    println!("\n## GEMM crates at our shapes (one core, f32, GFLOP/s)\n");
    let shapes = [
        (64, 64, 64),
        (256, 64, 64),
        (64, 256, 64),
        (64, 64, 256),
        (64, 64, 32),
        (64, 2, 64),
        (256, 128, 128),
        (256, 256, 256),
        (256, 38, 256),
        (128, 256, 128),
        (1024, 1024, 1024),
    ];
    #[cfg(feature = "compare-gemm")]
    println!("| m x k x n | matrixmultiply | gemm | gemm / mm | ours (AVX-512) | ours / mm | ours, A^T | ours, B^T |\n|---|---|---|---|---|---|---|---|");
    #[cfg(not(feature = "compare-gemm"))]
    println!("(build with --features compare-gemm to add the `gemm` crate's column)\n\n| m x k x n | matrixmultiply | ours (AVX-512) | ours / mm | ours, A^T | ours, B^T |\n|---|---|---|---|---|---|");
    let avx512 = hiu_shared::nn::avx512::available();
    for (m, k, n) in shapes {
        let mm = single_core_gflops(m, k, n, 0.5);
        let [ours, ours_at, ours_bt] = if avx512 {
            [Transpose::No, Transpose::Yes, Transpose::Both].map(|t| ours_gflops(m, k, n, t, 0.5))
        } else {
            [f64::NAN; 3]
        };
        #[cfg(feature = "compare-gemm")]
        {
            let g = gemm_crate_gflops(m, k, n, 0.5);
            println!("| {m} x {k} x {n} | {mm:.1} | {g:.1} | {:.2} | {ours:.1} | {:.2} | {ours_at:.1} | {ours_bt:.1} |", g / mm, ours / mm);
        }
        #[cfg(not(feature = "compare-gemm"))]
        println!(
            "| {m} x {k} x {n} | {mm:.1} | {ours:.1} | {:.2} | {ours_at:.1} | {ours_bt:.1} |",
            ours / mm
        );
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
enum Transpose {
    No,
    /// A read transposed (the dW = x^T dy of a backward pass).
    Yes,
    /// B read transposed (the dx = dy W^T of a backward pass).
    Both,
}

fn ours_gflops(m: usize, k: usize, n: usize, t: Transpose, seconds: f64) -> f64 {
    let a = vec![0.5f32; m * k];
    let b = vec![0.25f32; k * n];
    let mut c = vec![0.0f32; m * n];
    let (rsa, csa) = match t {
        Transpose::Yes => (1, m as isize),
        _ => (k as isize, 1),
    };
    let (rsb, csb) = match t {
        Transpose::Both => (1, k as isize),
        _ => (n as isize, 1),
    };
    let calls = rate(seconds, || unsafe {
        // SAFETY: AVX-512 is available (checked by the caller); shapes match the buffers.
        hiu_shared::nn::avx512::sgemm(
            m,
            k,
            n,
            a.as_ptr(),
            rsa,
            csa,
            b.as_ptr(),
            rsb,
            csb,
            0.0,
            c.as_mut_ptr(),
            n as isize,
            hiu_shared::nn::avx512::Epilogue::NONE,
        )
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
