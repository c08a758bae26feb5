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

/// `c = alpha * op(a) op(b) + beta * c`. Transposition is free: it only swaps strides.
pub fn gemm<R: Real>(
    alpha: R,
    a: Rows<'_, R>,
    ta: Transpose,
    b: Rows<'_, R>,
    tb: Transpose,
    beta: R,
    c: RowsMut<'_, R>,
) {
    let (m, k, rsa, csa) = match ta {
        Transpose::No => (a.rows, a.cols, a.stride as isize, 1),
        Transpose::Yes => (a.cols, a.rows, 1, a.stride as isize),
    };
    let (kb, n, rsb, csb) = match tb {
        Transpose::No => (b.rows, b.cols, b.stride as isize, 1),
        Transpose::Yes => (b.cols, b.rows, 1, b.stride as isize),
    };
    assert_eq!(k, kb, "inner dimensions differ");
    assert_eq!((c.rows, c.cols), (m, n), "output shape differs");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        for r in 0..m {
            c.data[r * c.stride..r * c.stride + n]
                .iter_mut()
                .for_each(|x| *x = *x * beta);
        }
        return;
    }
    // SAFETY: the views were bounds-checked at construction against their buffers for exactly
    // these shapes and strides, and `c` is a unique borrow, so it overlaps neither input.
    unsafe {
        R::gemm(
            m,
            k,
            n,
            alpha,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_with_transposes_and_strides_match_the_definition() {
        // a: 2x3 stored inside a 2x4 buffer; b: 3x2.
        let a = [1.0, 2.0, 3.0, 99.0, 4.0, 5.0, 6.0, 99.0];
        let b = [1.0, -1.0, 0.5, 2.0, -2.0, 1.0];
        let mut c = [10.0; 4];
        gemm(
            1.0,
            Rows::new(&a, 2, 3, 4),
            Transpose::No,
            Rows::dense(&b, 3, 2),
            Transpose::No,
            0.5,
            RowsMut::dense(&mut c, 2, 2),
        );
        // [1 2 3; 4 5 6] [1 -1; .5 2; -2 1] = [-4 6; -5.5 12], plus 0.5 * 10.
        assert_eq!(c, [1.0, 11.0, -0.5, 17.0]);

        // a^T b^T with a: 3x2, b: 2x3 gives the same 2x2 product.
        let at = [1.0, 4.0, 2.0, 5.0, 3.0, 6.0];
        let bt = [1.0, 0.5, -2.0, -1.0, 2.0, 1.0];
        let mut c2 = [0.0; 4];
        gemm(
            1.0,
            Rows::dense(&at, 3, 2),
            Transpose::Yes,
            Rows::dense(&bt, 2, 3),
            Transpose::Yes,
            0.0,
            RowsMut::dense(&mut c2, 2, 2),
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
