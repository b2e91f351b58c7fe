//! A plain continuous head for stacks that want it: `u = tanh(out)` on two
//! outputs, exploration by clamped Gaussian noise.

use rand::Rng;

use crate::linalg::{MatMut, MatRef};

/// Number of outputs: the planar control.
pub const CONTROL_DIM: usize = maddpg_world::Control::DIM;

/// Deterministic control `tanh(out)`.
pub fn control(out: &[f32]) -> [f32; CONTROL_DIM] {
    [out[0].tanh(), out[1].tanh()]
}

/// Exploring control: `clamp(tanh(out) + N(0, std²), -1, 1)`.
pub fn explore(out: &[f32], noise_std: f32, rng: &mut impl Rng) -> [f32; CONTROL_DIM] {
    control(out).map(|u| (u + noise_std * crate::rng::standard_normal(rng)).clamp(-1.0, 1.0))
}

/// Batched deterministic control, written to `dst`; `u` keeps a copy for the backward pass.
pub fn forward_batch(out: MatRef<'_>, u: &mut [f32], mut dst: MatMut<'_>) {
    for j in 0..out.cols() {
        let c = control(out.col(j));
        u[j * CONTROL_DIM..(j + 1) * CONTROL_DIM].copy_from_slice(&c);
        dst.col_mut(j).copy_from_slice(&c);
    }
}

/// Batched backward: `d_out = du ⊙ (1 - u²) + 2 reg out / (2 batch)`, the
/// regulariser's mean being over `batch` samples (the columns given may be part of them).
pub fn backward_batch(
    out: MatRef<'_>,
    u: &[f32],
    du: MatRef<'_>,
    reg: f32,
    batch: usize,
    mut d_out: MatMut<'_>,
) {
    let n = out.cols();
    let reg_scale = 2.0 * reg / (CONTROL_DIM * batch) as f32;
    for j in 0..n {
        let (o, g) = (out.col(j), du.col(j));
        let d = d_out.col_mut(j);
        for k in 0..CONTROL_DIM {
            let uk = u[j * CONTROL_DIM + k];
            d[k] = g[k] * (1.0 - uk * uk) + reg_scale * o[k];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn exploration_is_clamped_and_centred() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let out = [3.0f32, -0.2];
        let base = control(&out);
        let n = 20_000;
        let mut mean1 = 0.0;
        for _ in 0..n {
            let u = explore(&out, 0.1, &mut rng);
            assert!(u.iter().all(|v| (-1.0..=1.0).contains(v)));
            mean1 += u[1] / n as f32;
        }
        assert!((mean1 - base[1]).abs() < 0.005);
        assert_eq!(explore(&out, 0.0, &mut rng), base);
    }

    // Finite differences of L = sum(c ⊙ tanh(out)) + reg * mean(out²), in f64.
    #[test]
    fn backward_matches_finite_differences() {
        let n = 3;
        let out = [0.3f32, -1.2, 2.0, 0.1, -0.5, 0.05];
        let c = [0.7f32, -0.4, 1.1, 0.2, -0.9, 0.6];
        let reg = 0.1;
        let mut u = [0.0; 6];
        let mut dst = [0.0; 6];
        forward_batch(
            MatRef::dense(&out, 2, n).unwrap(),
            &mut u,
            MatMut::dense(&mut dst, 2, n).unwrap(),
        );
        let mut d = [0.0; 6];
        backward_batch(
            MatRef::dense(&out, 2, n).unwrap(),
            &u,
            MatRef::dense(&c, 2, n).unwrap(),
            reg,
            n,
            MatMut::dense(&mut d, 2, n).unwrap(),
        );
        let loss = |o: &[f64]| -> f64 {
            o.iter()
                .zip(&c)
                .map(|(x, &cc)| x.tanh() * f64::from(cc))
                .sum::<f64>()
                + f64::from(reg) * o.iter().map(|x| x * x).sum::<f64>() / 6.0
        };
        let o64: Vec<f64> = out.iter().map(|&v| f64::from(v)).collect();
        for i in 0..6 {
            let mut p = o64.clone();
            p[i] += 1e-6;
            let lp = loss(&p);
            p[i] -= 2e-6;
            let num = (lp - loss(&p)) / 2e-6;
            assert!(
                crate::gradcheck::grad_close(f64::from(d[i]), num),
                "{i}: {} vs {num}",
                d[i]
            );
        }
    }
}
