//! Packing paths and in-place tiles against the reference conversion.
use super::kernel::*;
use super::layout::*;
use super::pack::*;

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
