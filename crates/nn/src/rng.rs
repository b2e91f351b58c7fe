//! The two noise primitives the heads need, on top of `Rng::next_u32`. What a seed
//! reproduces: the Gumbel noise of the default head (uniforms and this module's own
//! [`ln`]) is bit-for-bit the same on every machine; the Gaussian noise of the tanh head
//! ([`standard_normal`]) calls the platform's `ln` and `cos` (libm), so it is the same
//! wherever the same libm runs (glibc on x86-64 here) and may differ in the last bit
//! elsewhere.

use rand::Rng;

/// Uniform on the open interval (0, 1): never 0 or 1, so `-ln(-ln u)` is finite.
#[inline]
pub fn open_uniform(rng: &mut impl Rng) -> f32 {
    // 23 bits plus a half step: the largest value, 1 - 2^-24, is still an
    // exact f32 below 1 (with 24 bits it would round up to 1.0).
    const SCALE: f32 = 1.0 / (1u32 << 23) as f32;
    ((rng.next_u32() >> 9) as f32 + 0.5) * SCALE
}

/// Natural log of a positive, finite, normal `x` (Cephes `logf`, about 1 ulp).
///
/// Plain f32 arithmetic and a select instead of a branch: a loop of these
/// vectorises, and the result does not depend on the platform's libm.
#[inline(always)]
pub fn ln(x: f32) -> f32 {
    const SQRT_HALF: f32 = std::f32::consts::FRAC_1_SQRT_2;
    let bits = x.to_bits();
    // x = m * 2^e with m in [0.5, 1).
    let e = ((bits >> 23) & 0xff) as i32 - 126;
    let m = f32::from_bits((bits & 0x007f_ffff) | 0x3f00_0000);
    // Move m to [sqrt(1/2), sqrt(2)) so the polynomial is used near 1.
    let small = m < SQRT_HALF;
    let e = (e - i32::from(small)) as f32;
    let m = if small { m + m - 1.0 } else { m - 1.0 };
    let z = m * m;
    let mut p = 7.037_683_6e-2;
    p = p * m - 1.151_461e-1;
    p = p * m + 1.167_699_9e-1;
    p = p * m - 1.242_014_1e-1;
    p = p * m + 1.424_932_3e-1;
    p = p * m - 1.666_805_8e-1;
    p = p * m + 2.000_071_5e-1;
    p = p * m - 2.499_999_4e-1;
    p = p * m + 3.333_333e-1;
    let y = p * m * z - 2.121_944_4e-4 * e - 0.5 * z;
    m + y + 0.693_359_4 * e
}

/// Standard Gumbel sample `-ln(-ln u)`.
#[inline]
pub fn gumbel(rng: &mut impl Rng) -> f32 {
    -ln(-ln(open_uniform(rng)))
}

/// Fills `out` with standard Gumbel samples: the same values, in the same
/// order, as calling `gumbel` for each, but with the logs in vectorisable passes.
pub fn fill_gumbel(out: &mut [f32], rng: &mut impl Rng) {
    for v in out.iter_mut() {
        *v = open_uniform(rng);
    }
    uniform_to_gumbel(out);
}

/// `v = -ln(-ln v)` in place. Plain multiplies and adds (never contracted
/// to FMA), so 8 lanes under AVX2 give the same bits as 4 under SSE2.
fn uniform_to_gumbel(out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the only requirement is AVX2, just detected.
            return unsafe { uniform_to_gumbel_avx2(out) };
        }
    }
    uniform_to_gumbel_body(out);
}

#[inline(always)]
fn uniform_to_gumbel_body(out: &mut [f32]) {
    for v in out.iter_mut() {
        *v = -ln(-ln(*v));
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn uniform_to_gumbel_avx2(out: &mut [f32]) {
    uniform_to_gumbel_body(out);
}

/// Standard normal sample (Box-Muller, cosine branch only, so one draw is two uniforms),
/// with the platform's `ln` and `cos`: reproducible where the libm is the same (see the
/// module's note).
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
    fn ln_matches_std_within_an_ulp_or_two() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut worst = 0.0f64;
        let mut check = |x: f32| {
            let want = f64::from(x).ln();
            let err = (f64::from(ln(x)) - want).abs() / want.abs().max(1e-30);
            // Relative to the result, except where ln(x) itself is tiny (x near 1).
            let tol = if want.abs() < 1e-3 {
                3e-7 * (f64::from(x) - 1.0).abs() / want.abs()
            } else {
                3e-7
            };
            assert!(err <= tol.max(3e-7), "ln({x}) = {} vs {want}", ln(x));
            worst = worst.max(err);
        };
        for _ in 0..200_000 {
            check(open_uniform(&mut rng));
            check(-open_uniform(&mut rng).ln());
        }
        let r2 = std::f32::consts::FRAC_1_SQRT_2;
        for x in [
            1e-30f32,
            5.96e-8,
            0.5,
            r2,
            f32::from_bits(r2.to_bits() + 1),
            1.0,
            1.0000001,
            2.0,
            16.6,
            1e30,
        ] {
            check(x);
        }
        assert_eq!(ln(1.0), 0.0);
        // Long enough for the vector loop and its tail, whichever lane width runs.
        let mut a = [0.0f32; 37];
        fill_gumbel(&mut a, &mut ChaCha8Rng::seed_from_u64(1));
        let mut r = ChaCha8Rng::seed_from_u64(1);
        assert_eq!(a, std::array::from_fn(|_| gumbel(&mut r)));
        let mut u: Vec<f32> = (1..200).map(|k| k as f32 / 200.0).collect();
        let want: Vec<f32> = u.iter().map(|&x| -ln(-ln(x))).collect();
        uniform_to_gumbel_body(&mut u);
        assert_eq!(u, want);
    }

    #[test]
    fn normal_moments() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 200_000;
        let xs: Vec<f64> = (0..n)
            .map(|_| f64::from(standard_normal(&mut rng)))
            .collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(
            mean.abs() < 0.01 && (var - 1.0).abs() < 0.02,
            "{mean} {var}"
        );
        let g: Vec<f64> = (0..n).map(|_| f64::from(gumbel(&mut rng))).collect();
        // Gumbel mean is the Euler-Mascheroni constant.
        let gm = g.iter().sum::<f64>() / n as f64;
        assert!((gm - 0.5772).abs() < 0.01, "{gm}");
    }
}
