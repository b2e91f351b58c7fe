//! Helpers of the networks' gradient checks, for the tests of this crate and the learner's:
//! an f64 forward pass independent of the batched code, and the one closeness rule.

/// f64 reference forward pass of an MLP of layer `sizes` (ReLU between layers) on one sample.
pub fn forward_f64(sizes: &[usize], params: &[f64], x: &[f64]) -> Vec<f64> {
    let mut h = x.to_vec();
    let mut off = 0;
    for l in 0..sizes.len() - 1 {
        let (fi, fo) = (sizes[l], sizes[l + 1]);
        let w = &params[off..off + fi * fo];
        let b = &params[off + fi * fo..off + fi * fo + fo];
        off += fi * fo + fo;
        let mut out: Vec<f64> = b.to_vec();
        for (o, v) in out.iter_mut().enumerate() {
            for (i, hi) in h.iter().enumerate() {
                *v += w[i * fo + o] * hi;
            }
        }
        if l + 2 < sizes.len() {
            for v in &mut out {
                *v = v.max(0.0);
            }
        }
        h = out;
    }
    h
}

/// Relative-or-absolute closeness used by every gradient check.
pub fn grad_close(analytic: f64, numeric: f64) -> bool {
    (analytic - numeric).abs() <= 2e-3 * analytic.abs().max(numeric.abs()) + 2e-5
}
