//! The products every layer goes through: the f32 kernel (AVX-512 where the CPU has it) and
//! the bf16 kernels (AMX, AVX512-BF16) against the same product computed in f64 by the
//! definition, over the shapes, strides, transposes and fused epilogues the networks use,
//! including ragged edges.

use hiu_shared::nn::bf16::{self, Bf16Kernel, Bf16Products, PackedWeights};
use hiu_shared::nn::{avx512, gemm_with, Epilogue, Rows, RowsMut, Transpose};
use hiu_shared::Rng;

fn random(n: usize, rng: &mut Rng) -> Vec<f32> {
    (0..n).map(|_| rng.normal() as f32).collect()
}

/// `C = op(A) op(B) + beta C`, then the epilogue, computed by the kernel under test.
type Product<'a> = &'a dyn Fn(
    Rows<'_, f32>,
    Transpose,
    Rows<'_, f32>,
    Transpose,
    f32,
    RowsMut<'_, f32>,
    Epilogue<'_, f32>,
);

/// How far element C[i, j] may be from the f64 value `x` of the definition, given the
/// inner dimension and `sum_p |a_ip| |b_pj|`.
type Tolerance<'a> = &'a dyn Fn(usize, f64, f64) -> f64;

#[test]
fn fused_products_match_the_definition_on_every_shape_we_use() {
    eprintln!("AVX-512 kernel in use: {}", avx512::available());
    let shapes = [
        (1, 2, 64),
        (64, 64, 64),
        (64, 2, 64),
        (13, 7, 5),
        (256, 128, 1),
        (9, 33, 47),
        (256, 38, 256),
        (3, 64, 4),
    ];
    let f32_product: Product = &|a, ta, b, tb, beta, c, e| gemm_with(a, ta, b, tb, beta, c, e);
    check(
        &shapes,
        f32_product,
        &|k, _, x| 1e-5 * (k as f64).sqrt() * (1.0 + x.abs()),
        &|x| x,
    );
}

/// Tile edges and non-multiples of them: every dimension from {1, 15, 16, 17, 31, 32, 33, 64,
/// 100, 128, 256} appears in each of the three places.
fn tile_edge_shapes() -> Vec<(usize, usize, usize)> {
    const DIMS: [usize; 11] = [1, 15, 16, 17, 31, 32, 33, 64, 100, 128, 256];
    (0..DIMS.len())
        .flat_map(|i| {
            [
                (DIMS[i], DIMS[(i + 3) % 11], DIMS[(i + 7) % 11]),
                (DIMS[(i + 5) % 11], DIMS[i], DIMS[(i + 2) % 11]),
            ]
        })
        .chain([(256, 256, 256), (17, 33, 15), (128, 256, 128)])
        .collect()
}

/// Each bf16 kernel against the f64 product of the f32 operands, within bf16 rounding:
/// |error| <= 2^-7 sqrt(k) sum_p |a_ip b_pj| (the bound the kernels promise); and against the
/// f64 product of the bf16-rounded operands within f32 accumulation (k 2^-23 sum |a b|), which
/// catches a term dropped or counted twice.
#[test]
fn bf16_kernels_match_the_definition_within_bf16_rounding() {
    let shapes = tile_edge_shapes();
    for kernel in Bf16Kernel::ALL {
        if let Err(why) = kernel.usable() {
            eprintln!("SKIPPED the {} kernel: {why}", kernel.name());
            continue;
        }
        eprintln!(
            "testing the {} kernel on {} shapes",
            kernel.name(),
            shapes.len()
        );
        let product: Product =
            &|a, ta, b, tb, beta, c, e| bf16_product(kernel, a, ta, b, tb, beta, c, e);
        check(
            &shapes,
            product,
            &|k, sum_abs, x| 2f64.powi(-7) * (k as f64).sqrt() * sum_abs + 1e-6 * (1.0 + x.abs()),
            &|x| x,
        );
        check(
            &shapes,
            product,
            &|k, sum_abs, x| k as f64 * 2f64.powi(-23) * sum_abs + 1e-6 * (1.0 + x.abs()),
            &|x| bf16::from_bf16(bf16::to_bf16(x)),
        );
    }
}

/// Calls the kernel directly, whatever the shape (the per-shape choice of `gemm_with` would
/// send small products to f32).
#[allow(clippy::too_many_arguments)]
fn bf16_product(
    kernel: Bf16Kernel,
    a: Rows<'_, f32>,
    ta: Transpose,
    b: Rows<'_, f32>,
    tb: Transpose,
    beta: f32,
    mut c: RowsMut<'_, f32>,
    e: Epilogue<'_, f32>,
) {
    let strides = |x: &Rows<'_, f32>, t: Transpose| {
        let s = if x.rows() > 1 {
            (x.row(1).as_ptr() as isize - x.row(0).as_ptr() as isize) / 4
        } else {
            x.cols() as isize
        };
        match t {
            Transpose::No => (x.rows(), x.cols(), s, 1),
            Transpose::Yes => (x.cols(), x.rows(), 1, s),
        }
    };
    let (m, k, rsa, csa) = strides(&a, ta);
    let (_, n, rsb, csb) = strides(&b, tb);
    let rsc = c.cols() as isize;
    let (mask, rsm) = e.mask.map_or((std::ptr::null(), 0), |h| {
        (h.row(0).as_ptr(), h.cols() as isize)
    });
    let epilogue = avx512::Epilogue {
        bias: e.bias.map_or(std::ptr::null(), |b| b.as_ptr()),
        relu: e.relu,
        mask,
        rsm,
    };
    // SAFETY: the kernel is usable (checked by the caller); the views were bounds-checked for
    // these shapes; C is dense (the test allocates it so) and distinct from A and B.
    unsafe {
        bf16::sgemm(
            kernel,
            m,
            k,
            n,
            a.row(0).as_ptr(),
            rsa,
            csa,
            b.row(0).as_ptr(),
            rsb,
            csb,
            beta,
            c.row_mut(0).as_mut_ptr(),
            rsc,
            epilogue,
        )
    }
}

/// Runs `product` on random operands of every shape, transpose and epilogue, and compares
/// with the f64 definition computed on `round(operand)`.
fn check(
    shapes: &[(usize, usize, usize)],
    product: Product,
    tolerance: Tolerance,
    round: &dyn Fn(f32) -> f32,
) {
    let mut rng = Rng::new(1);
    for &(m, k, n) in shapes {
        for (ta, tb) in [
            (Transpose::No, Transpose::No),
            (Transpose::Yes, Transpose::No),
            (Transpose::No, Transpose::Yes),
        ] {
            for (beta, with_bias, relu, with_mask) in [
                (0.0, false, false, false),
                (1.0, false, false, false),
                (0.0, true, true, false),
                (1.0, false, false, true),
            ] {
                // Operands stored as given (transposed ones as their transpose), rows padded by 3.
                let (ar, ac) = if ta == Transpose::No { (m, k) } else { (k, m) };
                let (br, bc) = if tb == Transpose::No { (k, n) } else { (n, k) };
                let a = random(ar * (ac + 3), &mut rng);
                let b = random(br * (bc + 3), &mut rng);
                let bias = random(n, &mut rng);
                let mask = random(m * n, &mut rng);
                let c0 = random(m * n, &mut rng);
                let at = |i: usize, p: usize| {
                    if ta == Transpose::No {
                        a[i * (ac + 3) + p]
                    } else {
                        a[p * (ac + 3) + i]
                    }
                };
                let bt = |p: usize, j: usize| {
                    if tb == Transpose::No {
                        b[p * (bc + 3) + j]
                    } else {
                        b[j * (bc + 3) + p]
                    }
                };
                let mut c = c0.clone();
                let epilogue = Epilogue {
                    bias: with_bias.then_some(&bias[..]),
                    relu,
                    mask: with_mask.then(|| Rows::dense(&mask, m, n)),
                };
                product(
                    Rows::new(&a, ar, ac, ac + 3),
                    ta,
                    Rows::new(&b, br, bc, bc + 3),
                    tb,
                    beta,
                    RowsMut::dense(&mut c, m, n),
                    epilogue,
                );
                for i in 0..m {
                    for j in 0..n {
                        let term = |p: usize| round(at(i, p)) as f64 * round(bt(p, j)) as f64;
                        let mut x: f64 = (0..k).map(term).sum();
                        let sum_abs: f64 = (0..k)
                            .map(|p| (at(i, p) as f64 * bt(p, j) as f64).abs())
                            .sum();
                        x += beta as f64 * c0[i * n + j] as f64;
                        if with_bias {
                            x += bias[j] as f64;
                        }
                        if relu {
                            x = x.max(0.0);
                        }
                        if with_mask && mask[i * n + j] <= 0.0 {
                            x = 0.0;
                        }
                        let got = c[i * n + j] as f64;
                        assert!(
                            (got - x).abs() <= tolerance(k, sum_abs, x),
                            "{m}x{k}x{n} {ta:?}/{tb:?} beta {beta} bias {with_bias} relu {relu} mask {with_mask}: C[{i},{j}] = {got} vs {x}"
                        );
                    }
                }
            }
        }
    }
}

/// Tiles accumulated in place (no epilogue, beta 0 or 1) into a C whose rows are wider than
/// n: each bf16 kernel matches the definition on the bf16-rounded operands, and leaves the
/// elements between C's rows as they were.
#[test]
fn bf16_products_into_a_strided_c_leave_the_gaps_alone() {
    let mut rng = Rng::new(5);
    for kernel in Bf16Kernel::ALL {
        if let Err(why) = kernel.usable() {
            eprintln!("SKIPPED the {} kernel: {why}", kernel.name());
            continue;
        }
        for (m, k, n) in [(64, 32, 48), (48, 64, 64), (32, 33, 17)] {
            let stride = n + 5;
            let a = random(m * k, &mut rng);
            let b = random(k * n, &mut rng);
            for beta in [0.0f32, 1.0] {
                let c0 = random(m * stride, &mut rng);
                let mut c = c0.clone();
                // SAFETY: the kernel is usable; A, B dense for these shapes, C m rows `stride`
                // apart, distinct from A and B.
                unsafe {
                    bf16::sgemm(
                        kernel,
                        m,
                        k,
                        n,
                        a.as_ptr(),
                        k as isize,
                        1,
                        b.as_ptr(),
                        n as isize,
                        1,
                        beta,
                        c.as_mut_ptr(),
                        stride as isize,
                        avx512::Epilogue::NONE,
                    )
                };
                let r = |x: f32| bf16::from_bf16(bf16::to_bf16(x)) as f64;
                for i in 0..m {
                    for j in 0..stride {
                        let got = c[i * stride + j] as f64;
                        if j >= n {
                            assert_eq!(got, c0[i * stride + j] as f64, "gap at ({i}, {j})");
                            continue;
                        }
                        let x: f64 = (0..k)
                            .map(|p| r(a[i * k + p]) * r(b[p * n + j]))
                            .sum::<f64>()
                            + beta as f64 * c0[i * stride + j] as f64;
                        let sum_abs: f64 = (0..k)
                            .map(|p| (r(a[i * k + p]) * r(b[p * n + j])).abs())
                            .sum();
                        assert!(
                            (got - x).abs()
                                <= k as f64 * 2f64.powi(-23) * sum_abs + 1e-6 * (1.0 + x.abs()),
                            "{} {m}x{k}x{n} beta {beta}: C[{i},{j}] = {got} vs {x}",
                            kernel.name()
                        );
                    }
                }
            }
        }
    }
}

/// A layer's two products (`y = relu(x W + b)`, and `dx = dy W^T` masked by a ReLU output)
/// read B from a registered packed copy of W exactly as they would pack it themselves: the
/// same bits of y and dx. The registered copy is what they read: after W changes it still gives the old
/// products, until W is packed again.
#[test]
fn products_reading_packed_weights_equal_products_that_pack_them() {
    for kernel in Bf16Kernel::ALL {
        if let Err(why) = kernel.usable() {
            eprintln!("SKIPPED the {} kernel: {why}", kernel.name());
            continue;
        }
        let _products = Bf16Products::on_this_thread(Some(kernel));
        let mut rng = Rng::new(7);
        // Every shape pays in both forms (at least 10 rows, inner dimensions at least 16).
        for (rows, inputs, outputs) in [(20, 32, 32), (33, 17, 50), (256, 128, 128), (48, 40, 16)] {
            let (x, dy) = (
                random(rows * inputs, &mut rng),
                random(rows * outputs, &mut rng),
            );
            let (bias, mask) = (random(outputs, &mut rng), random(rows * inputs, &mut rng));
            let layer = |w: &[f32]| {
                let (mut y, mut dx) = (vec![0.0; rows * outputs], vec![0.0; rows * inputs]);
                let w = Rows::dense(w, inputs, outputs);
                let forward = Epilogue {
                    bias: Some(&bias),
                    relu: true,
                    mask: None,
                };
                let x = Rows::dense(&x, rows, inputs);
                gemm_with(
                    x,
                    Transpose::No,
                    w,
                    Transpose::No,
                    0.0,
                    RowsMut::dense(&mut y, rows, outputs),
                    forward,
                );
                let backward = Epilogue {
                    mask: Some(Rows::dense(&mask, rows, inputs)),
                    ..Epilogue::default()
                };
                let dy = Rows::dense(&dy, rows, outputs);
                gemm_with(
                    dy,
                    Transpose::No,
                    w,
                    Transpose::Yes,
                    0.0,
                    RowsMut::dense(&mut dx, rows, inputs),
                    backward,
                );
                y.iter()
                    .chain(&dx)
                    .map(|v| v.to_bits())
                    .collect::<Vec<u32>>()
            };
            let pack = |set: &mut PackedWeights, w: &[f32]| {
                set.clear();
                for form in [Transpose::No, Transpose::Yes] {
                    set.add(Rows::dense(w, inputs, outputs), form);
                }
            };
            let mut w = random(inputs * outputs, &mut rng);
            let packing_itself = layer(&w);
            let mut set = PackedWeights::new();
            pack(&mut set, &w);
            let registered = || Bf16Products::with_weights(&[&set]);
            {
                let _weights = registered();
                assert!(layer(&w) == packing_itself, "{rows}x{inputs}x{outputs}");
            }
            w.iter_mut().for_each(|v| *v = 0.5 - *v);
            let changed = layer(&w);
            assert!(changed != packing_itself);
            {
                let _weights = registered();
                assert!(
                    layer(&w) == packing_itself,
                    "the registered copy was not read"
                );
            }
            pack(&mut set, &w);
            let _weights = Bf16Products::with_weights(&[&set]);
            assert!(layer(&w) == changed, "{rows}x{inputs}x{outputs} repacked");
        }
    }
}
