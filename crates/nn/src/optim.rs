//! TF1 `AdamOptimizer`, per-tensor `clip_by_norm` and Polyak target updates,
//! each a single pass over flat parameter slices.

use serde::{Deserialize, Serialize};

use crate::LearnError;

/// Adam hyper-parameters; defaults are the original's (lr 1e-2) and TF1's.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct AdamConfig {
    /// Learning rate.
    pub lr: f32,
    /// Decay of the first moment.
    pub beta1: f32,
    /// Decay of the second moment.
    pub beta2: f32,
    /// Added to `sqrt(v)`; TF1 adds it after the square root, not inside.
    pub eps: f32,
}

impl Default for AdamConfig {
    fn default() -> Self {
        Self {
            lr: 1e-2,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }
}

impl AdamConfig {
    /// Checks every value is in range.
    pub fn validate(&self) -> Result<(), LearnError> {
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err(LearnError::Config(format!(
                "Adam lr must be positive and finite, got {}",
                self.lr
            )));
        }
        for (name, b) in [("beta1", self.beta1), ("beta2", self.beta2)] {
            if !(0.0..1.0).contains(&b) {
                return Err(LearnError::Config(format!(
                    "Adam {name} must be in [0, 1), got {b}"
                )));
            }
        }
        if !(self.eps.is_finite() && self.eps > 0.0) {
            return Err(LearnError::Config(format!(
                "Adam eps must be positive and finite, got {}",
                self.eps
            )));
        }
        Ok(())
    }
}

/// Adam state for one parameter vector, with its own step counter `t`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Adam {
    config: AdamConfig,
    t: u64,
    m: Vec<f32>,
    v: Vec<f32>,
}

impl Adam {
    /// Fresh state (t = 0, zero moments) for `n` parameters.
    pub fn new(config: AdamConfig, n: usize) -> Self {
        Self {
            config,
            t: 0,
            m: vec![0.0; n],
            v: vec![0.0; n],
        }
    }

    /// Hyper-parameters.
    pub fn config(&self) -> &AdamConfig {
        &self.config
    }

    /// Replaces the hyper-parameters, keeping t and the moments (e.g. a new lr on resume).
    pub fn set_config(&mut self, config: AdamConfig) {
        self.config = config;
    }

    /// Number of steps taken.
    pub fn t(&self) -> u64 {
        self.t
    }

    /// First-moment estimates.
    pub fn m(&self) -> &[f32] {
        &self.m
    }

    /// Second-moment estimates.
    pub fn v(&self) -> &[f32] {
        &self.v
    }

    /// Number of parameters this state is for.
    pub fn len(&self) -> usize {
        self.m.len()
    }

    /// Whether the state covers no parameters.
    pub fn is_empty(&self) -> bool {
        self.m.is_empty()
    }

    /// One Adam step: `params -= lr_t * m / (sqrt(v) + eps)`.
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) -> Result<(), LearnError> {
        if params.len() != self.m.len() || grads.len() != self.m.len() {
            return Err(LearnError::Shape(format!(
                "Adam state is for {} parameters, got {} parameters and {} gradients",
                self.m.len(),
                params.len(),
                grads.len()
            )));
        }
        self.step_unchecked(params, grads);
        Ok(())
    }

    pub fn step_unchecked(&mut self, params: &mut [f32], grads: &[f32]) {
        debug_assert!(params.len() == self.m.len() && grads.len() == self.m.len());
        let (lr_t, b1, b2, eps) = self.next_step();
        let (ob1, ob2) = (1.0 - b1, 1.0 - b2);
        for (((p, &g), m), v) in params
            .iter_mut()
            .zip(grads)
            .zip(&mut self.m)
            .zip(&mut self.v)
        {
            *m = b1 * *m + ob1 * g;
            *v = b2 * *v + ob2 * g * g;
            *p -= lr_t * *m / (v.sqrt() + eps);
        }
    }

    /// One Adam step, then the Polyak update of `target` towards the new
    /// `params`, in a single pass: the same values as `step` followed by
    /// `soft_update`.
    pub fn step_then_soft_update_unchecked(
        &mut self,
        params: &mut [f32],
        grads: &[f32],
        target: &mut [f32],
        tau: f32,
    ) {
        debug_assert!(params.len() == self.m.len() && grads.len() == self.m.len());
        debug_assert_eq!(target.len(), params.len());
        let (lr_t, b1, b2, eps) = self.next_step();
        let (ob1, ob2) = (1.0 - b1, 1.0 - b2);
        let keep = 1.0 - tau;
        for ((((p, &g), m), v), t) in params
            .iter_mut()
            .zip(grads)
            .zip(&mut self.m)
            .zip(&mut self.v)
            .zip(target)
        {
            *m = b1 * *m + ob1 * g;
            *v = b2 * *v + ob2 * g * g;
            *p -= lr_t * *m / (v.sqrt() + eps);
            *t = keep * *t + tau * *p;
        }
    }

    /// Advances `t`; returns the step size and the decays.
    fn next_step(&mut self) -> (f32, f32, f32, f32) {
        self.t += 1;
        let c = self.config;
        // Bias correction folded into the step size, as TF1 does, rather than into m and v.
        let t = self.t.min(i32::MAX as u64) as i32;
        let lr_t = (f64::from(c.lr) * (1.0 - f64::from(c.beta2).powi(t)).sqrt()
            / (1.0 - f64::from(c.beta1).powi(t))) as f32;
        (lr_t, c.beta1, c.beta2, c.eps)
    }
}

/// Sum of squares in f64, with independent accumulators so it vectorises.
fn sum_sq(g: &[f32]) -> f64 {
    let mut acc = [0.0f64; 4];
    let chunks = g.chunks_exact(4);
    let tail = chunks.remainder();
    for c in chunks {
        for l in 0..4 {
            acc[l] += f64::from(c[l]) * f64::from(c[l]);
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for &x in tail {
        s += f64::from(x) * f64::from(x);
    }
    s
}

/// Scales `g` by `clip / norm` if `norm > clip`, as `tf.clip_by_norm`.
fn clip_to(g: &mut [f32], norm: f64, clip: f32) {
    if norm > f64::from(clip) {
        let scale = (f64::from(clip) / norm) as f32;
        for x in g.iter_mut() {
            *x *= scale;
        }
    }
}

/// Adds the gradient of another part of the batch to `acc`, if there is
/// one, then clips the sum tensor by tensor (`ranges`), as `clip_by_norm`
/// on each: the sum and the norm share one pass.
pub fn sum_and_clip_tensors(
    acc: &mut [f32],
    other: Option<&[f32]>,
    ranges: impl Iterator<Item = std::ops::Range<usize>>,
    clip: f32,
) {
    for r in ranges {
        let g = &mut acc[r.clone()];
        if let Some(o) = other {
            for (a, &b) in g.iter_mut().zip(&o[r]) {
                *a += b;
            }
        }
        let norm = sum_sq(g).sqrt();
        clip_to(g, norm, clip);
    }
}

/// `tf.clip_by_norm(g, clip)`: scales `g` to L2 norm `clip` if it is longer;
/// returns the norm before clipping.
pub fn clip_by_norm(g: &mut [f32], clip: f32) -> f32 {
    let norm = sum_sq(g).sqrt();
    clip_to(g, norm, clip);
    norm as f32
}

/// Polyak update `target = (1 - tau) * target + tau * source`.
pub fn soft_update(target: &mut [f32], source: &[f32], tau: f32) -> Result<(), LearnError> {
    if target.len() != source.len() {
        return Err(LearnError::Shape(format!(
            "soft update of {} target values from {} source values",
            target.len(),
            source.len()
        )));
    }
    soft_update_unchecked(target, source, tau);
    Ok(())
}

pub fn soft_update_unchecked(target: &mut [f32], source: &[f32], tau: f32) {
    debug_assert_eq!(target.len(), source.len());
    let keep = 1.0 - tau;
    for (t, &s) in target.iter_mut().zip(source) {
        *t = keep * *t + tau * s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adam_two_steps_match_hand_values() {
        let mut adam = Adam::new(AdamConfig::default(), 2);
        let mut p = [1.0f32, -2.0];
        adam.step(&mut p, &[0.5, -0.1]).unwrap();
        // t=1: m = 0.1 g, v = 0.001 g², lr_t = 0.01 * sqrt(0.001) / 0.1,
        // so the step is 0.01 * sign(g) up to eps.
        let lr1 = 0.01 * (1.0f64 - 0.999).sqrt() / (1.0 - 0.9);
        let exp = |p0: f64, m: f64, v: f64, lr: f64| p0 - lr * m / (v.sqrt() + 1e-8);
        let m0 = [0.05f64, -0.01];
        let v0 = [0.001 * 0.25f64, 0.001 * 0.01];
        let p1 = [exp(1.0, m0[0], v0[0], lr1), exp(-2.0, m0[1], v0[1], lr1)];
        assert!((f64::from(p[0]) - 0.99).abs() < 1e-6 && (f64::from(p[1]) + 1.99).abs() < 1e-6);
        for i in 0..2 {
            assert!((f64::from(p[i]) - p1[i]).abs() < 1e-6);
        }
        adam.step(&mut p, &[-0.2, 0.3]).unwrap();
        let lr2 = 0.01 * (1.0f64 - 0.999f64.powi(2)).sqrt() / (1.0 - 0.81);
        let m1 = [0.9 * m0[0] + 0.1 * -0.2, 0.9 * m0[1] + 0.1 * 0.3];
        let v1 = [0.999 * v0[0] + 0.001 * 0.04, 0.999 * v0[1] + 0.001 * 0.09];
        // m1[0] = 0.025, v1[0] = 0.0002897..., lr2 = 0.0023523...
        assert!((m1[0] - 0.025f64).abs() < 1e-12 && (m1[1] - 0.021).abs() < 1e-12);
        let p2 = [exp(p1[0], m1[0], v1[0], lr2), exp(p1[1], m1[1], v1[1], lr2)];
        for i in 0..2 {
            assert!(
                (f64::from(p[i]) - p2[i]).abs() < 1e-6,
                "{} vs {}",
                p[i],
                p2[i]
            );
            assert!((f64::from(adam.m()[i]) - m1[i]).abs() < 1e-7);
            // 1 - 0.999 is 0.00100005 in f32 (as in TF), hence a relative tolerance.
            assert!((f64::from(adam.v()[i]) - v1[i]).abs() < 1e-4 * v1[i]);
        }
        assert_eq!(adam.t(), 2);
        // Hand-evaluated: 0.99 - 0.0023523 * 0.025 / sqrt(0.00028975) = 0.986545...
        assert!((p[0] - 0.986545).abs() < 2e-6, "{}", p[0]);
    }

    #[test]
    fn adam_rejects_wrong_lengths() {
        let mut adam = Adam::new(AdamConfig::default(), 2);
        assert!(adam.step(&mut [0.0; 3], &[0.0; 3]).is_err());
    }

    #[test]
    fn clip_by_norm_below_and_above() {
        let mut g = [0.3f32, 0.0, -0.2];
        let n = clip_by_norm(&mut g, 0.5);
        assert!((n - 0.360_555_1).abs() < 1e-6);
        assert_eq!(g, [0.3, 0.0, -0.2]);
        let mut g = [3.0f32, -4.0];
        let n = clip_by_norm(&mut g, 0.5);
        assert_eq!(n, 5.0);
        assert!((g[0] - 0.3).abs() < 1e-7 && (g[1] + 0.4).abs() < 1e-7);
    }

    // The fused passes the update uses give exactly the separate steps' values.
    #[test]
    fn fused_passes_equal_separate_steps() {
        let g0: Vec<f32> = (0..23).map(|k| ((k * 7 % 11) as f32 - 5.0) * 0.3).collect();
        let g1: Vec<f32> = (0..23).map(|k| ((k * 5 % 13) as f32 - 6.0) * 0.2).collect();
        let ranges = [0..10, 10..11, 11..23];
        let mut want: Vec<f32> = g0.iter().zip(&g1).map(|(a, b)| a + b).collect();
        let norms: Vec<f32> = ranges
            .iter()
            .map(|r| clip_by_norm(&mut want[r.clone()], 0.5))
            .collect();
        assert!(norms[0] > 0.5 && norms[2] > 0.5, "{norms:?}");
        let mut got = g0.clone();
        sum_and_clip_tensors(&mut got, Some(&g1), ranges.iter().cloned(), 0.5);
        assert_eq!(got, want);

        let (mut a, mut b) = (
            Adam::new(AdamConfig::default(), 23),
            Adam::new(AdamConfig::default(), 23),
        );
        let mut p: Vec<f32> = (0..23).map(|k| k as f32 * 0.1).collect();
        let mut t: Vec<f32> = (0..23).map(|k| 1.0 - k as f32 * 0.05).collect();
        let (mut p2, mut t2) = (p.clone(), t.clone());
        for _ in 0..3 {
            a.step(&mut p, &want).unwrap();
            soft_update(&mut t, &p, 0.01).unwrap();
            b.step_then_soft_update_unchecked(&mut p2, &want, &mut t2, 0.01);
        }
        assert_eq!((p, t), (p2, t2));
        assert_eq!(a, b);
    }

    #[test]
    fn soft_update_hand_values() {
        let mut t = [1.0f32, -1.0, 0.0];
        soft_update(&mut t, &[2.0, 1.0, 100.0], 0.01).unwrap();
        assert!((t[0] - 1.01).abs() < 1e-6);
        assert!((t[1] + 0.98).abs() < 1e-6);
        assert!((t[2] - 1.0).abs() < 1e-6);
        assert!(soft_update(&mut t, &[0.0], 0.01).is_err());
    }
}
