//! The products every layer goes through: the f32 kernel (AVX-512 where the CPU has it)
//! against the same product computed in f64 by the definition, over the shapes, strides,
//! transposes and fused epilogues the networks use, including ragged edges.

use hiu_shared::nn::{avx512, gemm_with, Epilogue, Rows, RowsMut, Transpose};
use hiu_shared::Rng;

fn random(n: usize, rng: &mut Rng) -> Vec<f32> {
    (0..n).map(|_| rng.normal() as f32).collect()
}

#[test]
fn fused_products_match_the_definition_on_every_shape_we_use() {
    eprintln!("AVX-512 kernel in use: {}", avx512::available());
    let mut rng = Rng::new(1);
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
    for &(m, k, n) in &shapes {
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
                gemm_with(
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
                        let mut x: f64 = (0..k).map(|p| at(i, p) as f64 * bt(p, j) as f64).sum();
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
                            (got - x).abs() <= 1e-5 * (k as f64).sqrt() * (1.0 + x.abs()),
                            "{m}x{k}x{n} {ta:?}/{tb:?} beta {beta} bias {with_bias} relu {relu} mask {with_mask}: C[{i},{j}] = {got} vs {x}"
                        );
                    }
                }
            }
        }
    }
}
