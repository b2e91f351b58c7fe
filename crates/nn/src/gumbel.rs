//! The 5-way movement head: Gumbel-softmax over logits, as the original's
//! `SoftCategoricalPd`, and the particle world's map from the 5-vector to a
//! planar control.

use rand::Rng;

use crate::linalg::{MatMut, MatRef};

/// Number of movement logits: no-op, +x, -x, +y, -y.
pub const MOVEMENT_DIM: usize = 5;

/// Numerically stable softmax of five values.
#[inline]
pub fn softmax(z: &[f32; MOVEMENT_DIM]) -> [f32; MOVEMENT_DIM] {
    let max = z.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut e = [0.0; MOVEMENT_DIM];
    let mut sum = 0.0;
    for (ei, &zi) in e.iter_mut().zip(z) {
        *ei = (zi - max).exp();
        sum += *ei;
    }
    let inv = 1.0 / sum;
    e.map(|v| v * inv)
}

fn as5(logits: &[f32]) -> [f32; MOVEMENT_DIM] {
    let mut z = [0.0; MOVEMENT_DIM];
    z.copy_from_slice(&logits[..MOVEMENT_DIM]);
    z
}

/// Deterministic mode: `softmax(logits)`.
pub fn mode(logits: &[f32]) -> [f32; MOVEMENT_DIM] {
    softmax(&as5(logits))
}

/// Exploring sample: `softmax(logits - ln(-ln U))` with fresh noise.
pub fn sample(logits: &[f32], rng: &mut impl Rng) -> [f32; MOVEMENT_DIM] {
    let mut z = as5(logits);
    for v in &mut z {
        *v += crate::rng::gumbel(rng);
    }
    softmax(&z)
}

/// The environment's control from a movement vector: `u = (a1 - a2, a3 - a4)`; `a0` is ignored.
#[inline]
pub fn control(a: &[f32; MOVEMENT_DIM]) -> [f32; 2] {
    [a[1] - a[2], a[3] - a[4]]
}

/// Gradient with respect to the movement vector of a loss whose gradient with respect to `u` is `du`.
#[inline]
pub fn control_backward(du: [f32; 2]) -> [f32; MOVEMENT_DIM] {
    [0.0, du[0], -du[0], du[1], -du[1]]
}

/// Gradient through `p = softmax(s)`: `ds = p ⊙ (dp - <p, dp>)`.
#[inline]
pub fn softmax_backward(p: &[f32; MOVEMENT_DIM], dp: &[f32; MOVEMENT_DIM]) -> [f32; MOVEMENT_DIM] {
    let inner: f32 = p.iter().zip(dp).map(|(a, b)| a * b).sum();
    let mut ds = [0.0; MOVEMENT_DIM];
    for k in 0..MOVEMENT_DIM {
        ds[k] = p[k] * (dp[k] - inner);
    }
    ds
}

/// Fills `noise` with standard Gumbel samples.
pub fn fill_noise(noise: &mut [f32], rng: &mut impl Rng) {
    crate::rng::fill_gumbel(noise, rng);
}

/// Batched sample with given noise: `probs[:, j] = softmax(logits[:, j] + noise[:, j])`,
/// and writes the critic's view of the action (`probs` or `control(probs)`) into `dst`.
pub fn sample_batch(logits: MatRef<'_>, noise: &[f32], probs: &mut [f32], mut dst: MatMut<'_>) {
    let n = logits.cols();
    debug_assert_eq!(logits.rows(), MOVEMENT_DIM);
    debug_assert!(noise.len() >= MOVEMENT_DIM * n && probs.len() >= MOVEMENT_DIM * n);
    let movement = dst.rows() == MOVEMENT_DIM;
    for j in 0..n {
        let mut s = as5(logits.col(j));
        for (v, g) in s
            .iter_mut()
            .zip(&noise[j * MOVEMENT_DIM..(j + 1) * MOVEMENT_DIM])
        {
            *v += g;
        }
        let p = softmax(&s);
        probs[j * MOVEMENT_DIM..(j + 1) * MOVEMENT_DIM].copy_from_slice(&p);
        let d = dst.col_mut(j);
        if movement {
            d.copy_from_slice(&p);
        } else {
            d.copy_from_slice(&control(&p));
        }
    }
}

/// Batched backward from the critic's action gradient `d_act` (2 or 5 rows)
/// to the logits, plus the regulariser `reg * mean(logits²)` with the mean
/// over `batch` samples (the columns given may be part of them); writes `d_logits`.
pub fn backward_batch(
    logits: MatRef<'_>,
    probs: &[f32],
    d_act: MatRef<'_>,
    reg: f32,
    batch: usize,
    mut d_logits: MatMut<'_>,
) {
    let n = logits.cols();
    let reg_scale = 2.0 * reg / (MOVEMENT_DIM * batch) as f32;
    let movement = d_act.rows() == MOVEMENT_DIM;
    for j in 0..n {
        let da = d_act.col(j);
        let dp = if movement {
            as5(da)
        } else {
            control_backward([da[0], da[1]])
        };
        let p = as5(&probs[j * MOVEMENT_DIM..(j + 1) * MOVEMENT_DIM]);
        let ds = softmax_backward(&p, &dp);
        let z = logits.col(j);
        for ((out, &d), &zk) in d_logits.col_mut(j).iter_mut().zip(&ds).zip(z) {
            *out = d + reg_scale * zk;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn mode_and_sample_are_distributions() {
        let z = [0.1, 2.0, -1.0, 0.5, 0.0];
        let p = mode(&z);
        assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert!(p[1] > p[3] && p[3] > p[0]);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let a = sample(&z, &mut rng);
        let b = sample(&z, &mut rng);
        assert!((a.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert_ne!(a, b, "fresh noise every call");
        // Over many samples the arg-max frequencies follow softmax(z) (the Gumbel-max trick).
        let mut counts = [0usize; 5];
        let n = 100_000;
        for _ in 0..n {
            let s = sample(&z, &mut rng);
            let k = (0..5).max_by(|&i, &j| s[i].total_cmp(&s[j])).unwrap();
            counts[k] += 1;
        }
        for k in 0..5 {
            assert!(
                (counts[k] as f32 / n as f32 - p[k]).abs() < 0.01,
                "{counts:?} {p:?}"
            );
        }
    }

    #[test]
    fn control_map() {
        assert_eq!(control(&[9.0, 0.5, 0.25, 0.1, 0.7]), [0.25, 0.1 - 0.7]);
        assert_eq!(control_backward([1.0, 2.0]), [0.0, 1.0, -1.0, 2.0, -2.0]);
    }

    #[test]
    fn extreme_logits_stay_finite() {
        let p = mode(&[1e30, -1e30, 0.0, 0.0, 0.0]);
        assert!(p.iter().all(|v| v.is_finite()));
        assert_eq!(p[0], 1.0);
    }
}
