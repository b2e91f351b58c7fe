//! The two noise primitives the heads need, defined bit-for-bit on top of
//! `Rng::next_u32` so a seed reproduces on every machine.

use rand::Rng;

/// Uniform on the open interval (0, 1): never 0 or 1, so `-ln(-ln u)` is finite.
#[inline]
pub fn open_uniform(rng: &mut impl Rng) -> f32 {
    // 24 random bits are every f32 in [0, 1) at spacing 2^-24; the half-step
    // offset keeps both ends out.
    const SCALE: f32 = 1.0 / (1u32 << 24) as f32;
    ((rng.next_u32() >> 8) as f32 + 0.5) * SCALE
}

/// Standard Gumbel sample `-ln(-ln u)`.
#[inline]
pub fn gumbel(rng: &mut impl Rng) -> f32 {
    -(-open_uniform(rng).ln()).ln()
}

/// Standard normal sample (Box-Muller, cosine branch only, so one draw is two uniforms).
#[inline]
pub fn standard_normal(rng: &mut impl Rng) -> f32 {
    let u1 = open_uniform(rng);
    let u2 = open_uniform(rng);
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn open_uniform_stays_inside() {
        struct Fixed(u32);
        impl rand::RngCore for Fixed {
            fn next_u32(&mut self) -> u32 {
                self.0
            }
            fn next_u64(&mut self) -> u64 {
                u64::from(self.0)
            }
            fn fill_bytes(&mut self, _: &mut [u8]) {}
        }
        let lo = open_uniform(&mut Fixed(0));
        let hi = open_uniform(&mut Fixed(u32::MAX));
        assert!(lo > 0.0 && hi < 1.0);
        assert!(gumbel(&mut Fixed(0)).is_finite() && gumbel(&mut Fixed(u32::MAX)).is_finite());
    }

    #[test]
    fn normal_moments() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| f64::from(standard_normal(&mut rng))).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01 && (var - 1.0).abs() < 0.02, "{mean} {var}");
        let g: Vec<f64> = (0..n).map(|_| f64::from(gumbel(&mut rng))).collect();
        // Gumbel mean is the Euler-Mascheroni constant.
        let gm = g.iter().sum::<f64>() / n as f64;
        assert!((gm - 0.5772).abs() < 0.01, "{gm}");
    }
}
