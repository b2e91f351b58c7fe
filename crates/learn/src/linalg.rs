//! Column-major batch matrices and the three products a dense layer needs.
//!
//! Every batch matrix holds one sample per column, so a sample is contiguous.
//! Large products go through nalgebra's `gemm` on strided views: that is the
//! only nalgebra entry point that reaches matrixmultiply's `sgemm` (`tr_mul`
//! and `gemm_tr` do not), and a transposed operand is just a view with swapped
//! strides, never a copy. nalgebra drops to per-column `gemv` loops when any
//! dimension is 5 or less (the 5-way head, the critic's 1-wide output, a
//! 4-wide observation); those shapes are handled here by loops written so
//! that the innermost loop always runs over a contiguous, long dimension.

use nalgebra::{DMatrixView, DMatrixViewMut, Dyn};

/// nalgebra sends a product to matrixmultiply only when all of m, k and n exceed this.
pub const NALGEBRA_SMALL_DIM: usize = 5;

/// A read-only column-major matrix over a slice; column `j` starts at `j * col_stride`.
#[derive(Clone, Copy, Debug)]
pub struct MatRef<'a> {
    data: &'a [f32],
    rows: usize,
    cols: usize,
    col_stride: usize,
}

/// A mutable column-major matrix over a slice; column `j` starts at `j * col_stride`.
#[derive(Debug)]
pub struct MatMut<'a> {
    data: &'a mut [f32],
    rows: usize,
    cols: usize,
    col_stride: usize,
}

fn needed_len(rows: usize, cols: usize, col_stride: usize) -> usize {
    if rows == 0 || cols == 0 {
        0
    } else {
        (cols - 1) * col_stride + rows
    }
}

fn check_parts(len: usize, rows: usize, cols: usize, col_stride: usize) -> Result<(), String> {
    if col_stride < rows {
        return Err(format!(
            "column stride {col_stride} is smaller than the row count {rows}; columns would overlap"
        ));
    }
    let need = needed_len(rows, cols, col_stride);
    if len < need {
        return Err(format!(
            "a {rows}x{cols} matrix with column stride {col_stride} needs {need} values, the slice has {len}"
        ));
    }
    Ok(())
}

impl<'a> MatRef<'a> {
    /// Checked constructor for callers outside the crate.
    pub fn new(
        data: &'a [f32],
        rows: usize,
        cols: usize,
        col_stride: usize,
    ) -> Result<Self, crate::LearnError> {
        check_parts(data.len(), rows, cols, col_stride).map_err(crate::LearnError::Shape)?;
        Ok(Self::from_parts(data, rows, cols, col_stride))
    }

    /// Densely packed matrix (`col_stride == rows`), checked.
    pub fn dense(data: &'a [f32], rows: usize, cols: usize) -> Result<Self, crate::LearnError> {
        Self::new(data, rows, cols, rows)
    }

    pub(crate) fn from_parts(data: &'a [f32], rows: usize, cols: usize, col_stride: usize) -> Self {
        debug_assert!(check_parts(data.len(), rows, cols, col_stride).is_ok());
        Self {
            data,
            rows,
            cols,
            col_stride,
        }
    }

    /// Number of rows (features).
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns (samples).
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Distance between the starts of two consecutive columns.
    pub fn col_stride(&self) -> usize {
        self.col_stride
    }

    /// Column `j` as a contiguous slice.
    #[inline]
    pub fn col(&self, j: usize) -> &'a [f32] {
        let s = j * self.col_stride;
        &self.data[s..s + self.rows]
    }

    /// The underlying slice, including any padding between columns.
    pub fn data(&self) -> &'a [f32] {
        self.data
    }

    /// Element at row `r`, column `j`.
    #[inline]
    pub fn get(&self, r: usize, j: usize) -> f32 {
        self.data[j * self.col_stride + r]
    }

    /// Rows `start..start + n` of every column, as a strided view of the same data.
    pub(crate) fn row_block(&self, start: usize, n: usize) -> MatRef<'a> {
        debug_assert!(start + n <= self.rows);
        if self.cols == 0 || n == 0 {
            return MatRef::from_parts(&[], n, self.cols, self.col_stride.max(n));
        }
        MatRef::from_parts(&self.data[start..], n, self.cols, self.col_stride)
    }

    /// Columns `start..start + n`.
    pub(crate) fn col_block(&self, start: usize, n: usize) -> MatRef<'a> {
        debug_assert!(start + n <= self.cols);
        if n == 0 {
            return MatRef::from_parts(&[], self.rows, 0, self.col_stride);
        }
        let s = start * self.col_stride;
        MatRef::from_parts(
            &self.data[s..s + needed_len(self.rows, n, self.col_stride)],
            self.rows,
            n,
            self.col_stride,
        )
    }

    fn na(&self) -> DMatrixView<'a, f32, Dyn, Dyn> {
        DMatrixView::from_slice_with_strides(self.data, self.rows, self.cols, 1, self.col_stride)
    }

    /// The transpose as a view with swapped strides, so `sgemm` still runs.
    fn na_t(&self) -> DMatrixView<'a, f32, Dyn, Dyn> {
        DMatrixView::from_slice_with_strides(self.data, self.cols, self.rows, self.col_stride, 1)
    }
}

impl<'a> MatMut<'a> {
    /// Checked constructor for callers outside the crate.
    pub fn new(
        data: &'a mut [f32],
        rows: usize,
        cols: usize,
        col_stride: usize,
    ) -> Result<Self, crate::LearnError> {
        check_parts(data.len(), rows, cols, col_stride).map_err(crate::LearnError::Shape)?;
        Ok(Self::from_parts(data, rows, cols, col_stride))
    }

    /// Densely packed matrix (`col_stride == rows`), checked.
    pub fn dense(data: &'a mut [f32], rows: usize, cols: usize) -> Result<Self, crate::LearnError> {
        Self::new(data, rows, cols, rows)
    }

    pub(crate) fn from_parts(
        data: &'a mut [f32],
        rows: usize,
        cols: usize,
        col_stride: usize,
    ) -> Self {
        debug_assert!(check_parts(data.len(), rows, cols, col_stride).is_ok());
        Self {
            data,
            rows,
            cols,
            col_stride,
        }
    }

    /// Number of rows (features).
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns (samples).
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Distance between the starts of two consecutive columns.
    pub fn col_stride(&self) -> usize {
        self.col_stride
    }

    /// Column `j` as a contiguous mutable slice.
    #[inline]
    pub fn col_mut(&mut self, j: usize) -> &mut [f32] {
        let s = j * self.col_stride;
        &mut self.data[s..s + self.rows]
    }

    /// The underlying slice, including any padding between columns.
    pub fn data_mut(&mut self) -> &mut [f32] {
        self.data
    }

    /// Read-only view of the same matrix.
    pub fn as_ref(&self) -> MatRef<'_> {
        MatRef::from_parts(self.data, self.rows, self.cols, self.col_stride)
    }

    /// Reborrow, so a `MatMut` can be passed on without being consumed.
    pub fn reborrow(&mut self) -> MatMut<'_> {
        MatMut::from_parts(self.data, self.rows, self.cols, self.col_stride)
    }

    fn na(&mut self) -> DMatrixViewMut<'_, f32, Dyn, Dyn> {
        DMatrixViewMut::from_slice_with_strides_mut(
            self.data,
            self.rows,
            self.cols,
            1,
            self.col_stride,
        )
    }
}

/// Dot product with eight independent accumulators: without fast-math the
/// compiler will not reassociate a single running sum, so this is what lets
/// it use SIMD lanes.
#[inline]
pub(crate) fn dot(a: &[f32], b: &[f32]) -> f32 {
    debug_assert_eq!(a.len(), b.len());
    let mut acc = [0.0f32; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

/// `y += alpha * x`.
#[inline]
pub(crate) fn axpy(y: &mut [f32], alpha: f32, x: &[f32]) {
    debug_assert_eq!(y.len(), x.len());
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// Writes the transpose of `w` (m x k) densely into `out` (k x m), i.e. the rows of `w` become contiguous.
fn transpose_into(w: MatRef<'_>, out: &mut [f32]) {
    let (m, k) = (w.rows, w.cols);
    debug_assert!(out.len() >= m * k);
    for c in 0..k {
        let col = w.col(c);
        for (r, &v) in col.iter().enumerate() {
            out[r * k + c] = v;
        }
    }
}

/// Scratch length the product functions may need for weights of shape `m x k`.
pub fn scratch_len(m: usize, k: usize) -> usize {
    if m <= NALGEBRA_SMALL_DIM { m * k } else { 0 }
}

fn uses_gemm(m: usize, k: usize, n: usize) -> bool {
    m > NALGEBRA_SMALL_DIM && k > NALGEBRA_SMALL_DIM && n > NALGEBRA_SMALL_DIM
}

/// `out = w · x + bias` (bias added to every column). `w` is m x k, `x` is k x n.
///
/// `scratch` must hold at least `scratch_len(m, k)` values.
pub fn affine(w: MatRef<'_>, bias: &[f32], x: MatRef<'_>, mut out: MatMut<'_>, scratch: &mut [f32]) {
    let (m, k, n) = (w.rows, w.cols, x.cols);
    debug_assert_eq!(x.rows, k);
    debug_assert_eq!(bias.len(), m);
    debug_assert_eq!((out.rows, out.cols), (m, n));
    if m <= NALGEBRA_SMALL_DIM {
        // Few outputs: each is a long dot product of a weight row with a
        // contiguous input column, so make the weight rows contiguous once.
        let wt = &mut scratch[..m * k];
        transpose_into(w, wt);
        for j in 0..n {
            let xj = x.col(j);
            let oj = out.col_mut(j);
            for o in 0..m {
                oj[o] = bias[o] + dot(&wt[o * k..(o + 1) * k], xj);
            }
        }
        return;
    }
    if k <= NALGEBRA_SMALL_DIM {
        // Few inputs: every output column is a handful of scaled weight columns.
        for j in 0..n {
            let xj = x.col(j);
            let oj = out.col_mut(j);
            oj.copy_from_slice(bias);
            for (c, &xv) in xj.iter().enumerate() {
                axpy(oj, xv, w.col(c));
            }
        }
        return;
    }
    for j in 0..n {
        out.col_mut(j).copy_from_slice(bias);
    }
    if uses_gemm(m, k, n) {
        out.na().gemm(1.0, &w.na(), &x.na(), 1.0);
    } else {
        // Tiny batch: correctness only.
        for j in 0..n {
            let xj = x.col(j);
            let oj = out.col_mut(j);
            for (c, &xv) in xj.iter().enumerate() {
                axpy(oj, xv, w.col(c));
            }
        }
    }
}

/// `dw = dz · xᵀ` and `db = Σ_j dz[:, j]`, overwriting both. `dz` is m x n, `x` is k x n.
///
/// `scratch` must hold at least `scratch_len(m, k)` values.
pub fn grad_weights(
    dz: MatRef<'_>,
    x: MatRef<'_>,
    mut dw: MatMut<'_>,
    db: &mut [f32],
    scratch: &mut [f32],
) {
    let (m, n, k) = (dz.rows, dz.cols, x.rows);
    debug_assert_eq!(x.cols, n);
    debug_assert_eq!((dw.rows, dw.cols), (m, k));
    debug_assert_eq!(db.len(), m);
    db.fill(0.0);
    for j in 0..n {
        for (b, &g) in db.iter_mut().zip(dz.col(j)) {
            *b += g;
        }
    }
    if m <= NALGEBRA_SMALL_DIM {
        // Accumulate the transpose so the inner loop runs over the long,
        // contiguous input column; transpose back at the end.
        let dwt = &mut scratch[..m * k];
        dwt.fill(0.0);
        for j in 0..n {
            let xj = x.col(j);
            let dzj = dz.col(j);
            for o in 0..m {
                axpy(&mut dwt[o * k..(o + 1) * k], dzj[o], xj);
            }
        }
        for c in 0..k {
            let col = dw.col_mut(c);
            for (o, v) in col.iter_mut().enumerate() {
                *v = dwt[o * k + c];
            }
        }
        return;
    }
    if uses_gemm(m, n, k) {
        dw.na().gemm(1.0, &dz.na(), &x.na_t(), 0.0);
        return;
    }
    // Few inputs (or a tiny batch): each weight column is a sum of scaled dz columns.
    for c in 0..k {
        dw.col_mut(c).fill(0.0);
    }
    for j in 0..n {
        let dzj = dz.col(j);
        let xj = x.col(j);
        for (c, &xv) in xj.iter().enumerate() {
            axpy(dw.col_mut(c), xv, dzj);
        }
    }
}

/// `dx = wᵀ · dz`, overwriting `dx`. `w` is m x k, `dz` is m x n, `dx` is k x n.
///
/// `scratch` must hold at least `scratch_len(m, k)` values.
pub fn grad_input(w: MatRef<'_>, dz: MatRef<'_>, mut dx: MatMut<'_>, scratch: &mut [f32]) {
    let (m, k, n) = (w.rows, w.cols, dz.cols);
    debug_assert_eq!(dz.rows, m);
    debug_assert_eq!((dx.rows, dx.cols), (k, n));
    if m <= NALGEBRA_SMALL_DIM {
        // Few outputs: each input-gradient column is a handful of scaled weight rows.
        let wt = &mut scratch[..m * k];
        transpose_into(w, wt);
        for j in 0..n {
            let dzj = dz.col(j);
            let dxj = dx.col_mut(j);
            dxj.fill(0.0);
            for o in 0..m {
                axpy(dxj, dzj[o], &wt[o * k..(o + 1) * k]);
            }
        }
        return;
    }
    if uses_gemm(k, m, n) {
        dx.na().gemm(1.0, &w.na_t(), &dz.na(), 0.0);
        return;
    }
    // Few inputs (e.g. one agent's action rows) or a tiny batch: long dot
    // products of contiguous weight columns with contiguous dz columns.
    for j in 0..n {
        let dzj = dz.col(j);
        let dxj = dx.col_mut(j);
        for (c, v) in dxj.iter_mut().enumerate() {
            *v = dot(w.col(c), dzj);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn rand_vec(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
        (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect()
    }

    /// Naive f64 reference for `a (m x k, strided) · b (k x n, strided)`.
    fn naive(a: &dyn Fn(usize, usize) -> f32, b: &dyn Fn(usize, usize) -> f32, m: usize, k: usize, n: usize) -> Vec<f64> {
        let mut out = vec![0.0f64; m * n];
        for j in 0..n {
            for r in 0..m {
                let mut s = 0.0f64;
                for c in 0..k {
                    s += f64::from(a(r, c)) * f64::from(b(c, j));
                }
                out[j * m + r] = s;
            }
        }
        out
    }

    fn close(a: f32, b: f64) -> bool {
        (f64::from(a) - b).abs() <= 1e-4 * (1.0 + b.abs())
    }

    // Every branch (small m, small k, gemm, tiny batch) against the naive
    // product, with padded column strides to catch stride mistakes.
    #[test]
    fn products_match_naive_on_all_paths() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let shapes = [(1, 64, 9), (5, 64, 9), (64, 4, 9), (64, 64, 9), (7, 6, 9), (64, 2, 9), (8, 8, 3), (2, 3, 2)];
        for &(m, k, n) in &shapes {
            let pad = 3;
            let w = rand_vec(&mut rng, m * k);
            let wm = MatRef::from_parts(&w, m, k, m);
            let bias = rand_vec(&mut rng, m);
            let x = rand_vec(&mut rng, (k + pad) * n);
            let xm = MatRef::from_parts(&x, k, n, k + pad);
            let mut scratch = vec![0.0; scratch_len(m, k).max(1)];

            let mut out = vec![f32::NAN; (m + pad) * n];
            affine(wm, &bias, xm, MatMut::from_parts(&mut out, m, n, m + pad), &mut scratch);
            let want = naive(&|r, c| wm.get(r, c), &|r, c| xm.get(r, c), m, k, n);
            for j in 0..n {
                for r in 0..m {
                    assert!(close(out[j * (m + pad) + r], want[j * m + r] + f64::from(bias[r])), "affine {m}x{k}x{n}");
                }
            }

            let dz = rand_vec(&mut rng, m * n);
            let dzm = MatRef::from_parts(&dz, m, n, m);
            let mut dw = vec![f32::NAN; m * k];
            let mut db = vec![f32::NAN; m];
            grad_weights(dzm, xm, MatMut::from_parts(&mut dw, m, k, m), &mut db, &mut scratch);
            let want = naive(&|r, j| dzm.get(r, j), &|j, c| xm.get(c, j), m, n, k);
            for i in 0..m * k {
                assert!(close(dw[i], want[i]), "grad_weights {m}x{k}x{n}");
            }
            for r in 0..m {
                let s: f64 = (0..n).map(|j| f64::from(dzm.get(r, j))).sum();
                assert!(close(db[r], s));
            }

            let mut dx = vec![f32::NAN; (k + pad) * n];
            grad_input(wm, dzm, MatMut::from_parts(&mut dx, k, n, k + pad), &mut scratch);
            let want = naive(&|c, r| wm.get(r, c), &|r, j| dzm.get(r, j), k, m, n);
            for j in 0..n {
                for c in 0..k {
                    assert!(close(dx[j * (k + pad) + c], want[j * k + c]), "grad_input {m}x{k}x{n}");
                }
            }
        }
    }

    #[test]
    fn checked_constructors_reject_bad_shapes() {
        let d = [0.0f32; 5];
        assert!(MatRef::new(&d, 2, 3, 2).is_err());
        assert!(MatRef::new(&d, 3, 2, 2).is_err());
        assert!(MatRef::new(&d, 2, 2, 3).is_ok());
    }
}
