//! Column-major batch matrices and the three products a dense layer needs.
//!
//! Every batch matrix holds one sample per column, so a sample is contiguous.
//! Large products go to the `gemm` crate's f32 kernels on strided operands
//! (single-threaded, so the results do not depend on the thread count): a
//! transposed operand is just swapped strides, never a copy. Products with
//! any dimension of 5 or less (the 5-way head, the critic's 1-wide output, a
//! 4-wide observation) run loops written here so that the innermost loop
//! always runs over a contiguous, long dimension; sgemm is slower on them.
//!
//! The product functions are the learner's internals, public so benchmarks
//! can time them: they check shapes with `debug_assert` only, and a caller
//! passing inconsistent shapes gets a slice-bound panic (never undefined
//! behaviour, the AVX2 loads go through bounds-checked slices). `Mlp`'s
//! `forward`/`backward` are the checked entry points.

// Kernels index several arrays with one loop counter; iterator chains would
// hide the shared index that the register blocking is built around.
#![allow(clippy::needless_range_loop)]

/// A product goes to sgemm only when all of m, k and n exceed this; thinner
/// products (the 5-way head, the critic's 1-wide output, a 4-wide
/// observation) run the loops here, which keep the long dimension innermost.
pub const SMALL_DIM: usize = 5;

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

    pub fn from_parts(data: &'a [f32], rows: usize, cols: usize, col_stride: usize) -> Self {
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

    /// This matrix as an sgemm operand.
    fn strided(&self) -> Strided<'a> {
        Strided {
            data: self.data,
            rows: self.rows,
            cols: self.cols,
            row_stride: 1,
            col_stride: self.col_stride,
        }
    }

    /// The transpose as an sgemm operand: the same values, strides swapped.
    fn strided_t(&self) -> Strided<'a> {
        Strided {
            data: self.data,
            rows: self.cols,
            cols: self.rows,
            row_stride: self.col_stride,
            col_stride: 1,
        }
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

    pub fn from_parts(data: &'a mut [f32], rows: usize, cols: usize, col_stride: usize) -> Self {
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
}

/// A read-only sgemm operand: element (i, j) is `data[i * row_stride + j * col_stride]`.
#[derive(Clone, Copy, Debug)]
struct Strided<'a> {
    data: &'a [f32],
    rows: usize,
    cols: usize,
    row_stride: usize,
    col_stride: usize,
}

/// Whether every element (i, j) of a `rows x cols` matrix, at
/// `i * row_stride + j * col_stride`, lies below `len`, with strides that
/// fit an `isize` as sgemm takes them.
fn within(len: usize, rows: usize, cols: usize, row_stride: usize, col_stride: usize) -> bool {
    if rows == 0 || cols == 0 {
        return true;
    }
    let last = (rows - 1)
        .checked_mul(row_stride)
        .zip((cols - 1).checked_mul(col_stride))
        .and_then(|(a, b)| a.checked_add(b));
    last.is_some_and(|l| l < len)
        && isize::try_from(row_stride).is_ok()
        && isize::try_from(col_stride).is_ok()
}

/// `c = a · b` (only written, never read) by the `gemm` crate on one thread
/// (why this crate: README "Against the best BLAS here").
/// Panics if the shapes disagree or an operand reaches past its slice.
fn sgemm(a: Strided<'_>, b: Strided<'_>, c: &mut MatMut<'_>) {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    assert!(
        b.rows == k && c.rows == m && c.cols == n,
        "sgemm: {m}x{k} times {}x{n} into {}x{}",
        b.rows,
        c.rows,
        c.cols
    );
    assert!(
        within(a.data.len(), m, k, a.row_stride, a.col_stride)
            && within(b.data.len(), k, n, b.row_stride, b.col_stride)
            && within(c.data.len(), m, n, 1, c.col_stride),
        "sgemm: an operand reaches past its slice"
    );
    // SAFETY: by the asserts, every element gemm reads lies in `a.data` or
    // `b.data` and every element it writes lies in `c.data`, a unique borrow
    // that neither operand aliases; the strides fit an `isize`. gemm's
    // arguments: dst, its column and row strides, whether to read it (no:
    // alpha is then unused), lhs and rhs with theirs, alpha, beta (dst =
    // beta · lhs · rhs), no conjugation (real numbers), no threads.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c.data.as_mut_ptr(),
            c.col_stride as isize,
            1,
            false,
            a.data.as_ptr(),
            a.col_stride as isize,
            a.row_stride as isize,
            b.data.as_ptr(),
            b.col_stride as isize,
            b.row_stride as isize,
            0.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

// Kernel bodies are generic over the lane count `W` of their accumulators
// and compiled twice: W = 4 for the x86-64 baseline (SSE2, 16 registers,
// two-operand instructions) and W = 8 inside `#[target_feature(enable =
// "avx2")]` wrappers chosen at run time, as matrixmultiply does for sgemm.
// Accumulator blocks are sized so they fit the 16 registers either way.

#[inline(always)]
fn ld<const W: usize>(s: &[f32], at: usize) -> [f32; W] {
    s[at..at + W].try_into().expect("slice of exactly W values")
}

#[inline(always)]
fn fma<const W: usize>(acc: &mut [f32; W], a: [f32; W], b: [f32; W]) {
    for l in 0..W {
        acc[l] += a[l] * b[l];
    }
}

#[inline(always)]
fn fma_s<const W: usize>(acc: &mut [f32; W], a: [f32; W], s: f32) {
    for l in 0..W {
        acc[l] += a[l] * s;
    }
}

#[inline(always)]
fn hsum<const W: usize>(mut a: [f32; W]) -> f32 {
    let mut w = W;
    while w > 1 {
        w /= 2;
        for l in 0..w {
            a[l] += a[l + w];
        }
    }
    a[0]
}

/// Dot product with independent accumulators: without fast-math the
/// compiler will not reassociate a single running sum, so this is what lets
/// it use SIMD lanes.
#[inline(always)]
fn dot<const W: usize>(a: &[f32], b: &[f32]) -> f32 {
    debug_assert_eq!(a.len(), b.len());
    let nw = a.len() / W * W;
    let mut acc = [0.0f32; W];
    for c in (0..nw).step_by(W) {
        fma(&mut acc, ld(a, c), ld(b, c));
    }
    let mut tail = 0.0;
    for c in nw..a.len() {
        tail += a[c] * b[c];
    }
    hsum(acc) + tail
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

/// At most this many outputs: no sgemm, the few-output kernels run.
pub const FEW_OUTPUTS: usize = SMALL_DIM;

/// At most this many inputs: the few-input kernels run. From 6 on sgemm is
/// faster than them (see `benches/kernels.rs`), so this is also sgemm's limit.
pub const FEW_INPUTS: usize = SMALL_DIM;

/// Scratch length the product functions may need for weights of shape `m x k`.
pub fn scratch_len(m: usize, k: usize) -> usize {
    if m <= FEW_OUTPUTS { m * k } else { 0 }
}

/// Calls `$body` with `$M` bound to the compile-time value of `$m` (1..=5),
/// so the small dimension's loops unroll and its accumulators stay in
/// registers; other sizes take `$fallback`.
macro_rules! with_const {
    ($m:expr, $M:ident, $body:expr, $fallback:expr) => {
        match $m {
            1 => {
                const $M: usize = 1;
                $body
            }
            2 => {
                const $M: usize = 2;
                $body
            }
            3 => {
                const $M: usize = 3;
                $body
            }
            4 => {
                const $M: usize = 4;
                $body
            }
            5 => {
                const $M: usize = 5;
                $body
            }
            _ => $fallback,
        }
    };
}

/// Whether the AVX2/FMA kernels may run (detected once, then a cached load).
#[cfg(target_arch = "x86_64")]
#[inline]
fn avx2_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// Runs kernel `$f` from `avx2_kernels` when the CPU has AVX2 and FMA, else
/// the portable body with 4 lanes (SSE2, always present on x86-64).
macro_rules! simd {
    ($f:ident ( $($arg:expr),* )) => {{
        #[cfg(target_arch = "x86_64")]
        {
            if avx2_fma() {
                // SAFETY: these kernels only require AVX2 and FMA, which
                // `avx2_fma()` has just confirmed this CPU supports.
                return unsafe { avx2_kernels::$f($($arg),*) };
            }
        }
        $f::<4>($($arg),*)
    }};
}

/// The six small-dimension kernels written with AVX2/FMA intrinsics: the
/// auto-vectorised bodies spill and shuffle (LLVM's SLP pass handles the
/// small accumulator arrays badly), these keep every accumulator in a
/// register. Same loop structure and arguments as the portable bodies.
#[cfg(target_arch = "x86_64")]
mod avx2_kernels {
    use std::arch::x86_64::*;

    use super::{MatMut, MatRef};

    const W: usize = 8;

    /// Loads 8 values at `s[at..at + 8]`; the slice index keeps it in bounds.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn load(s: &[f32], at: usize) -> __m256 {
        let v = &s[at..at + W];
        // SAFETY: `v` holds exactly 8 readable f32s; loadu needs no alignment.
        unsafe { _mm256_loadu_ps(v.as_ptr()) }
    }

    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn store(s: &mut [f32], at: usize, x: __m256) {
        let v = &mut s[at..at + W];
        // SAFETY: `v` holds exactly 8 writable f32s; storeu needs no alignment.
        unsafe { _mm256_storeu_ps(v.as_mut_ptr(), x) }
    }

    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn hsum(x: __m256) -> f32 {
        let s = _mm_add_ps(_mm256_castps256_ps128(x), _mm256_extractf128_ps(x, 1));
        let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
        let s = _mm_add_ss(s, _mm_movehdup_ps(s));
        _mm_cvtss_f32(s)
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn affine_few_outputs_body(
        wt: &[f32],
        bias: &[f32],
        x: MatRef<'_>,
        mut out: MatMut<'_>,
    ) {
        let (m, k, n) = (bias.len(), x.rows, x.cols);
        let kw = k / W * W;
        with_const!(
            m,
            M,
            {
                // Two columns at a time: each weight load feeds two FMAs.
                let mut j = 0;
                while j < n {
                    let j1 = (j + 1).min(n - 1);
                    let (x0, x1) = (x.col(j), x.col(j1));
                    let mut a0 = [_mm256_setzero_ps(); M];
                    let mut a1 = [_mm256_setzero_ps(); M];
                    for c in (0..kw).step_by(W) {
                        let (v0, v1) = (load(x0, c), load(x1, c));
                        for o in 0..M {
                            let w = load(wt, o * k + c);
                            a0[o] = _mm256_fmadd_ps(w, v0, a0[o]);
                            a1[o] = _mm256_fmadd_ps(w, v1, a1[o]);
                        }
                    }
                    for o in 0..M {
                        let t0: f32 = (kw..k).map(|c| wt[o * k + c] * x0[c]).sum();
                        out.col_mut(j)[o] = bias[o] + hsum(a0[o]) + t0;
                        if j1 != j {
                            let t1: f32 = (kw..k).map(|c| wt[o * k + c] * x1[c]).sum();
                            out.col_mut(j1)[o] = bias[o] + hsum(a1[o]) + t1;
                        }
                    }
                    j += 2;
                }
            },
            super::affine_few_outputs_body::<W>(wt, bias, x, out)
        )
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn affine_few_inputs_body(
        w: MatRef<'_>,
        bias: &[f32],
        x: MatRef<'_>,
        mut out: MatMut<'_>,
    ) {
        let (m, k) = (w.rows, w.cols);
        let mw = m / W * W;
        with_const!(
            k,
            K,
            for j in 0..x.cols {
                let xj = x.col(j);
                let xb: [__m256; K] = std::array::from_fn(|c| _mm256_set1_ps(xj[c]));
                let oj = out.col_mut(j);
                for r in (0..mw).step_by(W) {
                    let mut acc = load(bias, r);
                    for c in 0..K {
                        acc = _mm256_fmadd_ps(load(w.col(c), r), xb[c], acc);
                    }
                    store(oj, r, acc);
                }
                for r in mw..m {
                    oj[r] = bias[r] + (0..K).map(|c| w.get(r, c) * xj[c]).sum::<f32>();
                }
            },
            // Any number of inputs (a batch too small for sgemm, e.g. one
            // observation when acting): per column, blocks of output rows
            // accumulate in registers over all inputs.
            for j in 0..x.cols {
                let xj = x.col(j);
                let oj = out.col_mut(j);
                let mut r = 0;
                while r + 8 * W <= m {
                    affine_rows::<8>(w, bias, xj, oj, r);
                    r += 8 * W;
                }
                while r + 2 * W <= m {
                    affine_rows::<2>(w, bias, xj, oj, r);
                    r += 2 * W;
                }
                while r + W <= m {
                    affine_rows::<1>(w, bias, xj, oj, r);
                    r += W;
                }
                for r in r..m {
                    oj[r] = bias[r] + (0..k).map(|c| w.get(r, c) * xj[c]).sum::<f32>();
                }
            }
        )
    }

    /// Rows `r..r + NB * 8` of `w · xj + bias` into `oj`.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn affine_rows<const NB: usize>(
        w: MatRef<'_>,
        bias: &[f32],
        xj: &[f32],
        oj: &mut [f32],
        r: usize,
    ) {
        let mut acc: [__m256; NB] = std::array::from_fn(|q| load(bias, r + q * W));
        for (c, &xc) in xj.iter().enumerate() {
            let xb = _mm256_set1_ps(xc);
            let col = w.col(c);
            for q in 0..NB {
                acc[q] = _mm256_fmadd_ps(load(col, r + q * W), xb, acc[q]);
            }
        }
        for q in 0..NB {
            store(oj, r + q * W, acc[q]);
        }
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn grad_weights_few_outputs_body(
        dz: MatRef<'_>,
        x: MatRef<'_>,
        mut dw: MatMut<'_>,
        dwt: &mut [f32],
    ) {
        let (m, n, k) = (dz.rows, dz.cols, x.rows);
        let kw = k / (2 * W) * (2 * W);
        with_const!(
            m,
            M,
            {
                for c in (0..kw).step_by(2 * W) {
                    let mut a0 = [_mm256_setzero_ps(); M];
                    let mut a1 = [_mm256_setzero_ps(); M];
                    for j in 0..n {
                        let xj = x.col(j);
                        let (v0, v1) = (load(xj, c), load(xj, c + W));
                        let dzj = dz.col(j);
                        for o in 0..M {
                            let g = _mm256_set1_ps(dzj[o]);
                            a0[o] = _mm256_fmadd_ps(v0, g, a0[o]);
                            a1[o] = _mm256_fmadd_ps(v1, g, a1[o]);
                        }
                    }
                    for o in 0..M {
                        store(dwt, o * k + c, a0[o]);
                        store(dwt, o * k + c + W, a1[o]);
                    }
                }
                for o in 0..M {
                    for c in kw..k {
                        dwt[o * k + c] = (0..n).map(|j| dz.get(o, j) * x.get(c, j)).sum();
                    }
                }
                for c in 0..k {
                    for (o, v) in dw.col_mut(c).iter_mut().enumerate() {
                        *v = dwt[o * k + c];
                    }
                }
            },
            super::grad_weights_few_outputs_body::<W>(dz, x, dw, dwt)
        )
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn grad_weights_few_inputs_body(
        dz: MatRef<'_>,
        x: MatRef<'_>,
        mut dw: MatMut<'_>,
    ) {
        let (m, n, k) = (dz.rows, dz.cols, x.rows);
        let mw = m / (2 * W) * (2 * W);
        with_const!(
            k,
            K,
            {
                for r in (0..mw).step_by(2 * W) {
                    let mut a0 = [_mm256_setzero_ps(); K];
                    let mut a1 = [_mm256_setzero_ps(); K];
                    for j in 0..n {
                        let dzj = dz.col(j);
                        let (g0, g1) = (load(dzj, r), load(dzj, r + W));
                        let xj = x.col(j);
                        for c in 0..K {
                            let xb = _mm256_set1_ps(xj[c]);
                            a0[c] = _mm256_fmadd_ps(g0, xb, a0[c]);
                            a1[c] = _mm256_fmadd_ps(g1, xb, a1[c]);
                        }
                    }
                    for c in 0..K {
                        let col = dw.col_mut(c);
                        store(col, r, a0[c]);
                        store(col, r + W, a1[c]);
                    }
                }
                for r in mw..m {
                    for c in 0..K {
                        dw.col_mut(c)[r] = (0..n).map(|j| dz.get(r, j) * x.get(c, j)).sum();
                    }
                }
            },
            super::grad_weights_few_inputs_body::<W>(dz, x, dw)
        )
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn grad_input_few_outputs_body(
        wt: &[f32],
        dz: MatRef<'_>,
        mut dx: MatMut<'_>,
    ) {
        let (m, k) = (dz.rows, dx.rows);
        let kw = k / W * W;
        with_const!(
            m,
            M,
            for j in 0..dz.cols {
                let dzj = dz.col(j);
                let g: [__m256; M] = std::array::from_fn(|o| _mm256_set1_ps(dzj[o]));
                let dxj = dx.col_mut(j);
                for c in (0..kw).step_by(W) {
                    let mut acc = _mm256_setzero_ps();
                    for o in 0..M {
                        acc = _mm256_fmadd_ps(load(wt, o * k + c), g[o], acc);
                    }
                    store(dxj, c, acc);
                }
                for c in kw..k {
                    dxj[c] = (0..M).map(|o| dzj[o] * wt[o * k + c]).sum();
                }
            },
            super::grad_input_few_outputs_body::<W>(wt, dz, dx)
        )
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn grad_input_few_inputs_body(
        w: MatRef<'_>,
        dz: MatRef<'_>,
        mut dx: MatMut<'_>,
    ) {
        let (m, k, n) = (w.rows, w.cols, dz.cols);
        let mw = m / W * W;
        with_const!(
            k,
            K,
            {
                // Two columns at a time: each weight load feeds two FMAs.
                let mut j = 0;
                while j < n {
                    let j1 = (j + 1).min(n - 1);
                    let (d0, d1) = (dz.col(j), dz.col(j1));
                    let mut a0 = [_mm256_setzero_ps(); K];
                    let mut a1 = [_mm256_setzero_ps(); K];
                    for r in (0..mw).step_by(W) {
                        let (g0, g1) = (load(d0, r), load(d1, r));
                        for c in 0..K {
                            let wv = load(w.col(c), r);
                            a0[c] = _mm256_fmadd_ps(wv, g0, a0[c]);
                            a1[c] = _mm256_fmadd_ps(wv, g1, a1[c]);
                        }
                    }
                    for c in 0..K {
                        let t0: f32 = (mw..m).map(|r| w.get(r, c) * d0[r]).sum();
                        dx.col_mut(j)[c] = hsum(a0[c]) + t0;
                        if j1 != j {
                            let t1: f32 = (mw..m).map(|r| w.get(r, c) * d1[r]).sum();
                            dx.col_mut(j1)[c] = hsum(a1[c]) + t1;
                        }
                    }
                    j += 2;
                }
            },
            super::grad_input_few_inputs_body::<W>(w, dz, dx)
        )
    }
}

fn uses_gemm(m: usize, k: usize, n: usize) -> bool {
    m > SMALL_DIM && k > SMALL_DIM && n > SMALL_DIM
}

/// Whether a product with an `m x k` weight matrix over `n` batch columns goes to sgemm,
/// in `affine`, `grad_weights` and `grad_input` alike; every other shape runs this
/// module's loops. What `crate::speed` counts as a round's GEMM floor.
pub fn takes_sgemm(m: usize, k: usize, n: usize) -> bool {
    m > FEW_OUTPUTS && k > FEW_INPUTS && uses_gemm(m, k, n)
}

// ---------------------------------------------------------------- forward

/// `out = w · x + bias` through sgemm, ReLU applied if asked.
///
/// `beta = 0` so sgemm only writes `out`; bias (and ReLU) then go in one
/// pass instead of a bias fill, a read-modify-write sgemm and a ReLU pass.
fn affine_gemm(w: MatRef<'_>, bias: &[f32], x: MatRef<'_>, mut out: MatMut<'_>, relu: bool) {
    debug_assert!(uses_gemm(w.rows, w.cols, x.cols));
    sgemm(w.strided(), x.strided(), &mut out);
    for j in 0..x.cols {
        let oj = out.col_mut(j);
        if relu {
            for (v, &b) in oj.iter_mut().zip(bias) {
                *v = (*v + b).max(0.0);
            }
        } else {
            for (v, &b) in oj.iter_mut().zip(bias) {
                *v += b;
            }
        }
    }
}

/// `out = w · x + bias` for few outputs (m <= 5): dot products of weight
/// rows (transposed once into `scratch`, so contiguous) with contiguous
/// input columns, all m accumulated at once.
pub fn affine_few_outputs(
    w: MatRef<'_>,
    bias: &[f32],
    x: MatRef<'_>,
    out: MatMut<'_>,
    scratch: &mut [f32],
) {
    let m = w.rows;
    let wt = &mut scratch[..m * w.cols];
    transpose_into(w, wt);
    simd!(affine_few_outputs_body(wt, bias, x, out));
}

#[inline(always)]
fn affine_few_outputs_body<const W: usize>(
    wt: &[f32],
    bias: &[f32],
    x: MatRef<'_>,
    mut out: MatMut<'_>,
) {
    let (m, k) = (bias.len(), x.rows);
    let kw = k / W * W;
    with_const!(
        m,
        M,
        for j in 0..x.cols {
            let xj = x.col(j);
            let mut acc = [[0.0f32; W]; M];
            for c in (0..kw).step_by(W) {
                let v = ld(xj, c);
                for o in 0..M {
                    fma(&mut acc[o], ld(wt, o * k + c), v);
                }
            }
            let oj = out.col_mut(j);
            for o in 0..M {
                let tail: f32 = (kw..k).map(|c| wt[o * k + c] * xj[c]).sum();
                oj[o] = bias[o] + hsum(acc[o]) + tail;
            }
        },
        for j in 0..x.cols {
            let xj = x.col(j);
            let oj = out.col_mut(j);
            for o in 0..m {
                oj[o] = bias[o] + dot::<W>(&wt[o * k..(o + 1) * k], xj);
            }
        }
    );
}

/// `out = w · x + bias` for few inputs (k <= 5): per block of output rows,
/// the k scaled weight columns accumulate in registers.
pub fn affine_few_inputs(w: MatRef<'_>, bias: &[f32], x: MatRef<'_>, out: MatMut<'_>) {
    simd!(affine_few_inputs_body(w, bias, x, out));
}

#[inline(always)]
fn affine_few_inputs_body<const W: usize>(
    w: MatRef<'_>,
    bias: &[f32],
    x: MatRef<'_>,
    mut out: MatMut<'_>,
) {
    let (m, k) = (w.rows, w.cols);
    let mw = m / W * W;
    with_const!(
        k,
        K,
        for j in 0..x.cols {
            let xj: [f32; K] = x.col(j).try_into().expect("K rows");
            let oj = out.col_mut(j);
            for r in (0..mw).step_by(W) {
                let mut acc: [f32; W] = ld(bias, r);
                for c in 0..K {
                    fma_s(&mut acc, ld(w.col(c), r), xj[c]);
                }
                oj[r..r + W].copy_from_slice(&acc);
            }
            for r in mw..m {
                let mut s = bias[r];
                for c in 0..K {
                    s += w.get(r, c) * xj[c];
                }
                oj[r] = s;
            }
        },
        for j in 0..x.cols {
            let xj = x.col(j);
            let oj = out.col_mut(j);
            oj.copy_from_slice(bias);
            for (c, &xv) in xj.iter().enumerate() {
                axpy(oj, xv, w.col(c));
            }
        }
    );
}

/// `out = w · x + bias`. `w` is m x k, `x` is k x n.
///
/// `scratch` must hold at least `scratch_len(m, k)` values.
pub fn affine(w: MatRef<'_>, bias: &[f32], x: MatRef<'_>, out: MatMut<'_>, scratch: &mut [f32]) {
    affine_act(w, bias, x, out, scratch, false);
}

/// `out = max(w · x + bias, 0)`: a hidden layer.
pub fn affine_relu(
    w: MatRef<'_>,
    bias: &[f32],
    x: MatRef<'_>,
    out: MatMut<'_>,
    scratch: &mut [f32],
) {
    affine_act(w, bias, x, out, scratch, true);
}

fn affine_act(
    w: MatRef<'_>,
    bias: &[f32],
    x: MatRef<'_>,
    mut out: MatMut<'_>,
    scratch: &mut [f32],
    relu: bool,
) {
    let (m, k, n) = (w.rows, w.cols, x.cols);
    debug_assert_eq!(x.rows, k);
    debug_assert_eq!(bias.len(), m);
    debug_assert_eq!((out.rows, out.cols), (m, n));
    if takes_sgemm(m, k, n) {
        return affine_gemm(w, bias, x, out, relu);
    }
    if m <= FEW_OUTPUTS {
        affine_few_outputs(w, bias, x, out.reborrow(), scratch);
    } else {
        affine_few_inputs(w, bias, x, out.reborrow());
    }
    if relu {
        for j in 0..n {
            for v in out.col_mut(j) {
                *v = v.max(0.0);
            }
        }
    }
}

// ------------------------------------------------------- weight gradients

/// `db = Σ_j dz[:, j]`.
pub fn bias_grad(dz: MatRef<'_>, db: &mut [f32]) {
    db.fill(0.0);
    for j in 0..dz.cols {
        for (b, &g) in db.iter_mut().zip(dz.col(j)) {
            *b += g;
        }
    }
}

/// `dw = dz · xᵀ` through sgemm, the transpose being swapped strides.
fn grad_weights_gemm(dz: MatRef<'_>, x: MatRef<'_>, mut dw: MatMut<'_>) {
    debug_assert!(uses_gemm(dz.rows, dz.cols, x.rows));
    sgemm(dz.strided(), x.strided_t(), &mut dw);
}

/// `dw = dz · xᵀ` for few outputs (m <= 5): for each block of 2W inputs,
/// the m x 2W block of `dw` accumulates in registers over the whole batch.
pub fn grad_weights_few_outputs(
    dz: MatRef<'_>,
    x: MatRef<'_>,
    dw: MatMut<'_>,
    scratch: &mut [f32],
) {
    let dwt = &mut scratch[..dz.rows * x.rows];
    simd!(grad_weights_few_outputs_body(dz, x, dw, dwt));
}

#[inline(always)]
fn grad_weights_few_outputs_body<const W: usize>(
    dz: MatRef<'_>,
    x: MatRef<'_>,
    mut dw: MatMut<'_>,
    dwt: &mut [f32],
) {
    let (m, n, k) = (dz.rows, dz.cols, x.rows);
    let kw = k / (2 * W) * (2 * W);
    with_const!(
        m,
        M,
        {
            for c in (0..kw).step_by(2 * W) {
                let mut a0 = [[0.0f32; W]; M];
                let mut a1 = [[0.0f32; W]; M];
                for j in 0..n {
                    let xj = x.col(j);
                    let (v0, v1): ([f32; W], [f32; W]) = (ld(xj, c), ld(xj, c + W));
                    let dzj = dz.col(j);
                    for o in 0..M {
                        fma_s(&mut a0[o], v0, dzj[o]);
                        fma_s(&mut a1[o], v1, dzj[o]);
                    }
                }
                for o in 0..M {
                    dwt[o * k + c..o * k + c + W].copy_from_slice(&a0[o]);
                    dwt[o * k + c + W..o * k + c + 2 * W].copy_from_slice(&a1[o]);
                }
            }
            for o in 0..M {
                for c in kw..k {
                    dwt[o * k + c] = (0..n).map(|j| dz.get(o, j) * x.get(c, j)).sum();
                }
            }
        },
        {
            dwt.fill(0.0);
            for j in 0..n {
                let (xj, dzj) = (x.col(j), dz.col(j));
                for o in 0..m {
                    axpy(&mut dwt[o * k..(o + 1) * k], dzj[o], xj);
                }
            }
        }
    );
    for c in 0..k {
        for (o, v) in dw.col_mut(c).iter_mut().enumerate() {
            *v = dwt[o * k + c];
        }
    }
}

/// `dw = dz · xᵀ` for few inputs (k <= 5): for each block of 2W outputs,
/// the 2W x k block of `dw` accumulates in registers over the whole batch.
pub fn grad_weights_few_inputs(dz: MatRef<'_>, x: MatRef<'_>, dw: MatMut<'_>) {
    simd!(grad_weights_few_inputs_body(dz, x, dw));
}

#[inline(always)]
fn grad_weights_few_inputs_body<const W: usize>(dz: MatRef<'_>, x: MatRef<'_>, mut dw: MatMut<'_>) {
    let (m, n, k) = (dz.rows, dz.cols, x.rows);
    let m8 = m / (2 * W) * (2 * W);
    with_const!(
        k,
        K,
        {
            for r in (0..m8).step_by(2 * W) {
                let mut a0 = [[0.0f32; W]; K];
                let mut a1 = [[0.0f32; W]; K];
                for j in 0..n {
                    let dzj = dz.col(j);
                    let (g0, g1): ([f32; W], [f32; W]) = (ld(dzj, r), ld(dzj, r + W));
                    let xj: [f32; K] = x.col(j).try_into().expect("K rows");
                    for c in 0..K {
                        fma_s(&mut a0[c], g0, xj[c]);
                        fma_s(&mut a1[c], g1, xj[c]);
                    }
                }
                for c in 0..K {
                    let col = dw.col_mut(c);
                    col[r..r + W].copy_from_slice(&a0[c]);
                    col[r + W..r + 2 * W].copy_from_slice(&a1[c]);
                }
            }
            for r in m8..m {
                for c in 0..K {
                    let mut s = 0.0;
                    for j in 0..n {
                        s += dz.get(r, j) * x.get(c, j);
                    }
                    dw.col_mut(c)[r] = s;
                }
            }
        },
        {
            for c in 0..k {
                dw.col_mut(c).fill(0.0);
            }
            for j in 0..n {
                let (dzj, xj) = (dz.col(j), x.col(j));
                for (c, &xv) in xj.iter().enumerate() {
                    axpy(dw.col_mut(c), xv, dzj);
                }
            }
        }
    );
}

/// `dw = dz · xᵀ` and `db = Σ_j dz[:, j]`, overwriting both. `dz` is m x n, `x` is k x n.
///
/// `scratch` must hold at least `scratch_len(m, k)` values.
pub fn grad_weights(
    dz: MatRef<'_>,
    x: MatRef<'_>,
    dw: MatMut<'_>,
    db: &mut [f32],
    scratch: &mut [f32],
) {
    let (m, n, k) = (dz.rows, dz.cols, x.rows);
    debug_assert_eq!(x.cols, n);
    debug_assert_eq!((dw.rows, dw.cols), (m, k));
    debug_assert_eq!(db.len(), m);
    bias_grad(dz, db);
    if m <= FEW_OUTPUTS {
        grad_weights_few_outputs(dz, x, dw, scratch);
    } else if k <= FEW_INPUTS || !uses_gemm(m, n, k) {
        grad_weights_few_inputs(dz, x, dw);
    } else {
        grad_weights_gemm(dz, x, dw);
    }
}

// -------------------------------------------------------- input gradients

/// `dx = wᵀ · dz` through sgemm, the transpose being swapped strides.
fn grad_input_gemm(w: MatRef<'_>, dz: MatRef<'_>, mut dx: MatMut<'_>) {
    debug_assert!(uses_gemm(w.rows, w.cols, dz.cols));
    sgemm(w.strided_t(), dz.strided(), &mut dx);
}

/// `dx = wᵀ · dz` for few outputs (m <= 5): each input-gradient column is m
/// scaled rows of `w` (transposed once into `scratch`, so contiguous).
pub fn grad_input_few_outputs(w: MatRef<'_>, dz: MatRef<'_>, dx: MatMut<'_>, scratch: &mut [f32]) {
    let wt = &mut scratch[..w.rows * w.cols];
    transpose_into(w, wt);
    simd!(grad_input_few_outputs_body(wt, dz, dx));
}

#[inline(always)]
fn grad_input_few_outputs_body<const W: usize>(wt: &[f32], dz: MatRef<'_>, mut dx: MatMut<'_>) {
    let (m, k) = (dz.rows, dx.rows);
    let kw = k / W * W;
    with_const!(
        m,
        M,
        for j in 0..dz.cols {
            let dzj: [f32; M] = dz.col(j).try_into().expect("M rows");
            let dxj = dx.col_mut(j);
            for c in (0..kw).step_by(W) {
                let mut acc = [0.0f32; W];
                for o in 0..M {
                    fma_s(&mut acc, ld(wt, o * k + c), dzj[o]);
                }
                dxj[c..c + W].copy_from_slice(&acc);
            }
            for c in kw..k {
                dxj[c] = (0..M).map(|o| dzj[o] * wt[o * k + c]).sum();
            }
        },
        for j in 0..dz.cols {
            let dzj = dz.col(j);
            let dxj = dx.col_mut(j);
            dxj.fill(0.0);
            for o in 0..m {
                axpy(dxj, dzj[o], &wt[o * k..(o + 1) * k]);
            }
        }
    );
}

/// `dx = wᵀ · dz` for few inputs (k <= 5, e.g. one agent's action rows):
/// k dot products of contiguous weight columns with a contiguous `dz`
/// column, accumulated together.
pub fn grad_input_few_inputs(w: MatRef<'_>, dz: MatRef<'_>, dx: MatMut<'_>) {
    simd!(grad_input_few_inputs_body(w, dz, dx));
}

#[inline(always)]
fn grad_input_few_inputs_body<const W: usize>(w: MatRef<'_>, dz: MatRef<'_>, mut dx: MatMut<'_>) {
    let (m, k) = (w.rows, w.cols);
    let mw = m / W * W;
    with_const!(
        k,
        K,
        for j in 0..dz.cols {
            let dzj = dz.col(j);
            let mut acc = [[0.0f32; W]; K];
            for r in (0..mw).step_by(W) {
                let g = ld(dzj, r);
                for c in 0..K {
                    fma(&mut acc[c], ld(w.col(c), r), g);
                }
            }
            let dxj = dx.col_mut(j);
            for c in 0..K {
                let tail: f32 = (mw..m).map(|r| w.get(r, c) * dzj[r]).sum();
                dxj[c] = hsum(acc[c]) + tail;
            }
        },
        for j in 0..dz.cols {
            let dzj = dz.col(j);
            let dxj = dx.col_mut(j);
            for (c, v) in dxj.iter_mut().enumerate() {
                *v = dot::<W>(w.col(c), dzj);
            }
        }
    );
}

/// `dx = wᵀ · dz`, overwriting `dx`. `w` is m x k, `dz` is m x n, `dx` is k x n.
///
/// `scratch` must hold at least `scratch_len(m, k)` values.
pub fn grad_input(w: MatRef<'_>, dz: MatRef<'_>, dx: MatMut<'_>, scratch: &mut [f32]) {
    let (m, k, n) = (w.rows, w.cols, dz.cols);
    debug_assert_eq!(dz.rows, m);
    debug_assert_eq!((dx.rows, dx.cols), (k, n));
    if m <= FEW_OUTPUTS {
        grad_input_few_outputs(w, dz, dx, scratch);
    } else if k <= FEW_INPUTS || !uses_gemm(k, m, n) {
        grad_input_few_inputs(w, dz, dx);
    } else {
        grad_input_gemm(w, dz, dx);
    }
}

/// `y += alpha * x`.
#[inline]
fn axpy(y: &mut [f32], alpha: f32, x: &[f32]) {
    debug_assert_eq!(y.len(), x.len());
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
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
    fn naive(
        a: &dyn Fn(usize, usize) -> f32,
        b: &dyn Fn(usize, usize) -> f32,
        m: usize,
        k: usize,
        n: usize,
    ) -> Vec<f64> {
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

    // Every kernel variant (and the dispatcher) on shapes that hit the
    // register-blocked bodies, their tails, the generic fallbacks and tiny
    // batches, with padded column strides to catch stride mistakes.
    #[test]
    fn every_kernel_matches_naive_products() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let shapes = [
            (1, 64, 9),
            (5, 64, 9),
            (3, 13, 9),
            (64, 4, 9),
            (13, 3, 9),
            (64, 8, 9),
            (64, 9, 9),
            (64, 64, 9),
            (7, 6, 9),
            (64, 2, 9),
            (8, 8, 3),
            (6, 10, 4),
            (2, 3, 2),
            (9, 11, 1),
            (64, 34, 1),
            (64, 64, 1),
            (91, 7, 2),
            (4, 21, 7),
            (21, 4, 7),
            (40, 3, 6),
        ];
        type Fwd = fn(MatRef<'_>, &[f32], MatRef<'_>, MatMut<'_>, &mut [f32]);
        type Gw = fn(MatRef<'_>, MatRef<'_>, MatMut<'_>, &mut [f32]);
        type Gi = fn(MatRef<'_>, MatRef<'_>, MatMut<'_>, &mut [f32]);
        for &(m, k, n) in &shapes {
            let pad = 3;
            let w = rand_vec(&mut rng, m * k);
            let wm = MatRef::from_parts(&w, m, k, m);
            let bias = rand_vec(&mut rng, m);
            let x = rand_vec(&mut rng, (k + pad) * n);
            let xm = MatRef::from_parts(&x, k, n, k + pad);
            let dz = rand_vec(&mut rng, m * n);
            let dzm = MatRef::from_parts(&dz, m, n, m);
            let mut scratch = vec![0.0; m * k];

            let mut fwd: Vec<(&str, Fwd)> = vec![
                ("affine", affine),
                ("affine_few_inputs", |w, b, x, o, _| {
                    affine_few_inputs(w, b, x, o)
                }),
            ];
            let mut gw: Vec<(&str, Gw)> = vec![("grad_weights_few_inputs", |d, x, o, _| {
                grad_weights_few_inputs(d, x, o)
            })];
            let mut gi: Vec<(&str, Gi)> = vec![
                ("grad_input", grad_input),
                ("grad_input_few_inputs", |w, d, o, _| {
                    grad_input_few_inputs(w, d, o)
                }),
            ];
            if uses_gemm(m, k, n) {
                fwd.push(("affine_gemm", |w, b, x, o, _| {
                    affine_gemm(w, b, x, o, false)
                }));
                gw.push(("grad_weights_gemm", |d, x, o, _| grad_weights_gemm(d, x, o)));
                gi.push(("grad_input_gemm", |w, d, o, _| grad_input_gemm(w, d, o)));
            }
            // Both lane widths of every body, whatever this CPU dispatches to.
            fwd.push(("affine_few_inputs_body::<4>", |w, b, x, o, _| {
                affine_few_inputs_body::<4>(w, b, x, o)
            }));
            fwd.push(("affine_few_inputs_body::<8>", |w, b, x, o, _| {
                affine_few_inputs_body::<8>(w, b, x, o)
            }));
            gw.push(("grad_weights_few_inputs_body::<4>", |d, x, o, _| {
                grad_weights_few_inputs_body::<4>(d, x, o)
            }));
            gw.push(("grad_weights_few_inputs_body::<8>", |d, x, o, _| {
                grad_weights_few_inputs_body::<8>(d, x, o)
            }));
            gi.push(("grad_input_few_inputs_body::<4>", |w, d, o, _| {
                grad_input_few_inputs_body::<4>(w, d, o)
            }));
            gi.push(("grad_input_few_inputs_body::<8>", |w, d, o, _| {
                grad_input_few_inputs_body::<8>(w, d, o)
            }));
            if m <= 8 {
                fwd.push(("affine_few_outputs", affine_few_outputs));
                gw.push(("grad_weights_few_outputs", grad_weights_few_outputs));
                gi.push(("grad_input_few_outputs", grad_input_few_outputs));
                fwd.push(("affine_few_outputs_body::<4>", |w, b, x, o, s| {
                    transpose_into(w, s);
                    affine_few_outputs_body::<4>(s, b, x, o)
                }));
                fwd.push(("affine_few_outputs_body::<8>", |w, b, x, o, s| {
                    transpose_into(w, s);
                    affine_few_outputs_body::<8>(s, b, x, o)
                }));
                gw.push(("grad_weights_few_outputs_body::<4>", |d, x, o, s| {
                    grad_weights_few_outputs_body::<4>(d, x, o, s)
                }));
                gw.push(("grad_weights_few_outputs_body::<8>", |d, x, o, s| {
                    grad_weights_few_outputs_body::<8>(d, x, o, s)
                }));
                gi.push(("grad_input_few_outputs_body::<4>", |w, d, o, s| {
                    transpose_into(w, s);
                    grad_input_few_outputs_body::<4>(s, d, o)
                }));
                gi.push(("grad_input_few_outputs_body::<8>", |w, d, o, s| {
                    transpose_into(w, s);
                    grad_input_few_outputs_body::<8>(s, d, o)
                }));
            }

            let want = naive(&|r, c| wm.get(r, c), &|r, c| xm.get(r, c), m, k, n);
            for (name, f) in &fwd {
                let mut out = vec![f32::NAN; (m + pad) * n];
                f(
                    wm,
                    &bias,
                    xm,
                    MatMut::from_parts(&mut out, m, n, m + pad),
                    &mut scratch,
                );
                for j in 0..n {
                    for r in 0..m {
                        let v = out[j * (m + pad) + r];
                        assert!(
                            close(v, want[j * m + r] + f64::from(bias[r])),
                            "{name} {m}x{k}x{n}"
                        );
                    }
                }
            }

            let want = naive(&|r, j| dzm.get(r, j), &|j, c| xm.get(c, j), m, n, k);
            for (name, f) in &gw {
                let mut dw = vec![f32::NAN; m * k];
                f(dzm, xm, MatMut::from_parts(&mut dw, m, k, m), &mut scratch);
                for i in 0..m * k {
                    assert!(close(dw[i], want[i]), "{name} {m}x{k}x{n}");
                }
            }
            let mut dw = vec![f32::NAN; m * k];
            let mut db = vec![f32::NAN; m];
            grad_weights(
                dzm,
                xm,
                MatMut::from_parts(&mut dw, m, k, m),
                &mut db,
                &mut scratch,
            );
            for i in 0..m * k {
                assert!(close(dw[i], want[i]), "grad_weights {m}x{k}x{n}");
            }
            for r in 0..m {
                let s: f64 = (0..n).map(|j| f64::from(dzm.get(r, j))).sum();
                assert!(close(db[r], s));
            }

            let want = naive(&|c, r| wm.get(r, c), &|r, j| dzm.get(r, j), k, m, n);
            for (name, f) in &gi {
                let mut dx = vec![f32::NAN; (k + pad) * n];
                f(
                    wm,
                    dzm,
                    MatMut::from_parts(&mut dx, k, n, k + pad),
                    &mut scratch,
                );
                for j in 0..n {
                    for c in 0..k {
                        assert!(
                            close(dx[j * (k + pad) + c], want[j * k + c]),
                            "{name} {m}x{k}x{n}"
                        );
                    }
                }
            }
        }
    }

    // sgemm on the strided views the layers pass (padded column strides, both
    // transposes) gives the f64 product to f32 accuracy (1e-4 relative), writes
    // only its view (the padding stays NaN), and the same bits when called again.
    #[test]
    fn sgemm_products_are_close_to_the_f64_product_on_strided_views() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for &(m, k, n) in &[
            (6, 6, 6),
            (64, 34, 512),
            (64, 64, 512),
            (7, 69, 13),
            (128, 9, 1024),
        ] {
            let pad = 3;
            let w = rand_vec(&mut rng, m * k);
            let wm = MatRef::from_parts(&w, m, k, m);
            let x = rand_vec(&mut rng, (k + pad) * n);
            let xm = MatRef::from_parts(&x, k, n, k + pad);
            let dz = rand_vec(&mut rng, m * n);
            let dzm = MatRef::from_parts(&dz, m, n, m);
            let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            // (name, a, b, rows, cols, column stride of the output, reference)
            let cases = [
                (
                    "w·x",
                    wm.strided(),
                    xm.strided(),
                    m,
                    n,
                    m + pad,
                    naive(&|r, c| wm.get(r, c), &|r, j| xm.get(r, j), m, k, n),
                ),
                (
                    "dz·xᵀ",
                    dzm.strided(),
                    xm.strided_t(),
                    m,
                    k,
                    m,
                    naive(&|r, j| dzm.get(r, j), &|j, c| xm.get(c, j), m, n, k),
                ),
                (
                    "wᵀ·dz",
                    wm.strided_t(),
                    dzm.strided(),
                    k,
                    n,
                    k + pad,
                    naive(&|c, r| wm.get(r, c), &|r, j| dzm.get(r, j), k, m, n),
                ),
            ];
            for (name, a, b, rows, cols, stride, want) in cases {
                let mut out = vec![f32::NAN; stride * cols];
                sgemm(a, b, &mut MatMut::from_parts(&mut out, rows, cols, stride));
                for j in 0..cols {
                    for i in 0..stride {
                        let got = out[j * stride + i];
                        if i < rows {
                            assert!(
                                close(got, want[j * rows + i]),
                                "{name} {m}x{k}x{n} at ({i}, {j})"
                            );
                        } else {
                            assert!(got.is_nan(), "{name} {m}x{k}x{n} wrote its padding");
                        }
                    }
                }
                let mut again = vec![f32::NAN; stride * cols];
                sgemm(
                    a,
                    b,
                    &mut MatMut::from_parts(&mut again, rows, cols, stride),
                );
                assert_eq!(bits(&out), bits(&again), "{name} {m}x{k}x{n} repeats");
            }
        }
    }

    // sgemm takes raw pointers: an operand that reaches past its slice is
    // refused before the call, also in release builds.
    #[test]
    #[should_panic(expected = "reaches past its slice")]
    fn sgemm_refuses_an_operand_past_its_slice() {
        let (a, b) = (vec![1.0f32; 6 * 6], vec![1.0f32; 6 * 6 - 1]);
        let mut c = vec![0.0f32; 6 * 6];
        let am = MatRef {
            data: &a,
            rows: 6,
            cols: 6,
            col_stride: 6,
        };
        let bm = MatRef {
            data: &b,
            rows: 6,
            cols: 6,
            col_stride: 6,
        };
        sgemm(
            am.strided(),
            bm.strided(),
            &mut MatMut::from_parts(&mut c, 6, 6, 6),
        );
    }

    #[test]
    fn checked_constructors_reject_bad_shapes() {
        let d = [0.0f32; 5];
        assert!(MatRef::new(&d, 2, 3, 2).is_err());
        assert!(MatRef::new(&d, 3, 2, 2).is_err());
        assert!(MatRef::new(&d, 2, 2, 3).is_ok());
    }
}
