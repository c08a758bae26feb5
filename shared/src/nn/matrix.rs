//! Row-major matrix views into larger buffers, and the one product everything goes through.

use crate::Real;

/// A read-only row-major matrix of `rows x cols` whose rows start `stride` elements apart.
#[derive(Clone, Copy, Debug)]
pub struct Rows<'a, R> {
    data: &'a [R],
    rows: usize,
    cols: usize,
    stride: usize,
}

/// A writable row-major matrix view.
#[derive(Debug)]
pub struct RowsMut<'a, R> {
    data: &'a mut [R],
    rows: usize,
    cols: usize,
    stride: usize,
}

fn check_extent(len: usize, rows: usize, cols: usize, stride: usize) {
    assert!(
        cols <= stride || rows <= 1,
        "row stride {stride} shorter than {cols} columns"
    );
    let needed = if rows == 0 {
        0
    } else {
        (rows - 1) * stride + cols
    };
    assert!(
        len >= needed,
        "view of {rows}x{cols} (stride {stride}) needs {needed} elements, buffer has {len}"
    );
}

impl<'a, R: Real> Rows<'a, R> {
    pub fn new(data: &'a [R], rows: usize, cols: usize, stride: usize) -> Self {
        check_extent(data.len(), rows, cols, stride);
        Rows {
            data,
            rows,
            cols,
            stride,
        }
    }

    /// A view of a contiguous `rows x cols` matrix.
    pub fn dense(data: &'a [R], rows: usize, cols: usize) -> Self {
        Self::new(data, rows, cols, cols)
    }

    pub fn rows(&self) -> usize {
        self.rows
    }

    pub fn cols(&self) -> usize {
        self.cols
    }

    pub fn row(&self, r: usize) -> &'a [R] {
        &self.data[r * self.stride..r * self.stride + self.cols]
    }

    /// Columns `start..start + cols` of every row.
    pub fn columns(&self, start: usize, cols: usize) -> Rows<'a, R> {
        assert!(start + cols <= self.cols);
        Rows::new(&self.data[start..], self.rows, cols, self.stride)
    }

    pub(crate) fn as_ptr(&self) -> *const R {
        self.data.as_ptr()
    }

    /// `op(self)`'s rows, columns, row stride and column stride, as a product reads it.
    pub(crate) fn operand_strides(&self, t: Transpose) -> (usize, usize, isize, isize) {
        strides(self, t)
    }

    /// Rows `start..start + rows`.
    pub fn row_range(&self, start: usize, rows: usize) -> Rows<'a, R> {
        assert!(start + rows <= self.rows);
        Rows::new(
            &self.data[start * self.stride..],
            rows,
            self.cols,
            self.stride,
        )
    }
}

impl<'a, R: Real> RowsMut<'a, R> {
    pub fn new(data: &'a mut [R], rows: usize, cols: usize, stride: usize) -> Self {
        check_extent(data.len(), rows, cols, stride);
        RowsMut {
            data,
            rows,
            cols,
            stride,
        }
    }

    pub fn dense(data: &'a mut [R], rows: usize, cols: usize) -> Self {
        Self::new(data, rows, cols, cols)
    }

    pub fn rows(&self) -> usize {
        self.rows
    }

    pub fn cols(&self) -> usize {
        self.cols
    }

    pub fn row_mut(&mut self, r: usize) -> &mut [R] {
        &mut self.data[r * self.stride..r * self.stride + self.cols]
    }

    /// A shorter-lived view of the same elements, so a view can be passed on and used again.
    pub fn reborrow(&mut self) -> RowsMut<'_, R> {
        RowsMut {
            data: self.data,
            rows: self.rows,
            cols: self.cols,
            stride: self.stride,
        }
    }

    pub fn as_rows(&self) -> Rows<'_, R> {
        Rows::new(self.data, self.rows, self.cols, self.stride)
    }
}

/// Whether a product reads an operand as stored or transposed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Transpose {
    No,
    Yes,
}

/// What a product does to its output before storing it (see `gemm_with`); the default
/// does nothing.
#[derive(Clone, Copy, Debug)]
pub struct Epilogue<'a, R> {
    /// Added to every row.
    pub bias: Option<&'a [R]>,
    /// `max(., 0)` after the bias.
    pub relu: bool,
    /// Zero where this matrix (a ReLU's output, same shape as C) is not positive: the ReLU's
    /// backward pass applied to the product.
    pub mask: Option<Rows<'a, R>>,
}

/// `c = op(a) op(b) + beta c`, then the epilogue; fused into one pass where the float type
/// has a kernel for it, else applied after the product. Transposition is free: it only swaps
/// strides.
pub fn gemm_with<R: Real>(
    a: Rows<'_, R>,
    ta: Transpose,
    b: Rows<'_, R>,
    tb: Transpose,
    beta: R,
    mut c: RowsMut<'_, R>,
    epilogue: Epilogue<'_, R>,
) {
    let (m, k, rsa, csa) = strides(&a, ta);
    let (kb, n, rsb, csb) = strides(&b, tb);
    assert_eq!(k, kb, "inner dimensions differ");
    assert_eq!((c.rows, c.cols), (m, n), "output shape differs");
    if let Some(bias) = epilogue.bias {
        assert_eq!(bias.len(), n, "bias length differs from the output width");
    }
    if let Some(mask) = epilogue.mask {
        assert_eq!(
            (mask.rows, mask.cols),
            (m, n),
            "mask shape differs from the output"
        );
    }
    if m == 0 || n == 0 {
        return;
    }
    let bias_ptr = epilogue.bias.map_or(std::ptr::null(), |b| b.as_ptr());
    let (mask_ptr, rsm) = epilogue.mask.map_or((std::ptr::null(), 0), |h| {
        (h.data.as_ptr(), h.stride as isize)
    });
    // SAFETY: every view was bounds-checked against its buffer for these shapes and strides at
    // construction, the bias and mask shapes are checked above, and `c` is a unique borrow.
    let fused = unsafe {
        R::gemm_fused(
            m,
            k,
            n,
            a.data.as_ptr(),
            rsa,
            csa,
            b.data.as_ptr(),
            rsb,
            csb,
            beta,
            c.data.as_mut_ptr(),
            c.stride as isize,
            bias_ptr,
            epilogue.relu,
            mask_ptr,
            rsm,
        )
    };
    if !fused {
        product_then_epilogue(
            (m, k, n),
            (&a, rsa, csa),
            (&b, rsb, csb),
            beta,
            &mut c,
            &epilogue,
        );
    }
}

/// `gemm_with` where the float type has no fused kernel: the product, then the epilogue in a
/// second pass over C.
fn product_then_epilogue<R: Real>(
    (m, k, n): (usize, usize, usize),
    (a, rsa, csa): (&Rows<'_, R>, isize, isize),
    (b, rsb, csb): (&Rows<'_, R>, isize, isize),
    beta: R,
    c: &mut RowsMut<'_, R>,
    epilogue: &Epilogue<'_, R>,
) {
    if k == 0 {
        for r in 0..m {
            c.row_mut(r).iter_mut().for_each(|x| *x = *x * beta);
        }
    } else {
        // SAFETY: as above.
        unsafe {
            R::gemm(
                m,
                k,
                n,
                R::one(),
                a.data.as_ptr(),
                rsa,
                csa,
                b.data.as_ptr(),
                rsb,
                csb,
                beta,
                c.data.as_mut_ptr(),
                c.stride as isize,
                1,
            )
        }
    }
    for r in 0..m {
        let row = c.row_mut(r);
        if let Some(bias) = epilogue.bias {
            row.iter_mut().zip(bias).for_each(|(x, &b)| *x = *x + b);
        }
        if epilogue.relu {
            row.iter_mut().for_each(|x| *x = x.max(R::zero()));
        }
        if let Some(mask) = epilogue.mask {
            // A select, not a branch: signs are random, so a branch mispredicts half the time.
            row.iter_mut()
                .zip(mask.row(r))
                .for_each(|(x, &h)| *x = if h > R::zero() { *x } else { R::zero() });
        }
    }
}

impl<R> Default for Epilogue<'_, R> {
    fn default() -> Self {
        Epilogue {
            bias: None,
            relu: false,
            mask: None,
        }
    }
}

fn strides<R>(x: &Rows<'_, R>, t: Transpose) -> (usize, usize, isize, isize) {
    match t {
        Transpose::No => (x.rows, x.cols, x.stride as isize, 1),
        Transpose::Yes => (x.cols, x.rows, 1, x.stride as isize),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_with_transposes_and_strides_match_the_definition() {
        // a: 2x3 stored inside a 2x4 buffer; b: 3x2.
        let a = [1.0, 2.0, 3.0, 99.0, 4.0, 5.0, 6.0, 99.0];
        let b = [1.0, -1.0, 0.5, 2.0, -2.0, 1.0];
        let mut c = [10.0; 4];
        gemm_with(
            Rows::new(&a, 2, 3, 4),
            Transpose::No,
            Rows::dense(&b, 3, 2),
            Transpose::No,
            0.5,
            RowsMut::dense(&mut c, 2, 2),
            Epilogue::default(),
        );
        // [1 2 3; 4 5 6] [1 -1; .5 2; -2 1] = [-4 6; -5.5 12], plus 0.5 * 10.
        assert_eq!(c, [1.0, 11.0, -0.5, 17.0]);

        // a^T b^T with a: 3x2, b: 2x3 gives the same 2x2 product.
        let at = [1.0, 4.0, 2.0, 5.0, 3.0, 6.0];
        let bt = [1.0, 0.5, -2.0, -1.0, 2.0, 1.0];
        let mut c2 = [0.0; 4];
        gemm_with(
            Rows::dense(&at, 3, 2),
            Transpose::Yes,
            Rows::dense(&bt, 2, 3),
            Transpose::Yes,
            0.0,
            RowsMut::dense(&mut c2, 2, 2),
            Epilogue::default(),
        );
        assert_eq!(c2, [-4.0, 6.0, -5.5, 12.0]);
    }

    #[test]
    #[should_panic(expected = "needs")]
    fn a_view_larger_than_its_buffer_is_refused() {
        let a = [0.0f32; 5];
        let _ = Rows::new(&a, 2, 3, 3);
    }
}
