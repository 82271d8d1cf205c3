//! The BSDF interface: eval, sample and pdf, in world space around a shading normal `n` that
//! faces `wo`. Directions point away from the surface.

pub mod lambert;
pub mod phong;

pub use lambert::Lambert;
pub use phong::Phong;

use crate::Color;
use glam::Vec3A;

/// A direction drawn from a BSDF. `weight` is f·cosθ/pdf: zero for a sample below the surface
/// (it still counts as a sample; the caller must not draw again).
#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    pub wi: Vec3A,
    pub weight: Color,
    pub pdf: f32,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bsdf {
    Lambert(Lambert),
    Phong(Phong),
}

impl Bsdf {
    /// f(ωo, ωi); zero when either direction is below the surface.
    #[inline]
    pub fn eval(&self, n: Vec3A, wo: Vec3A, wi: Vec3A) -> Color {
        match self {
            Bsdf::Lambert(b) => b.eval(n, wo, wi),
            Bsdf::Phong(b) => b.eval(n, wo, wi),
        }
    }

    /// Solid-angle density with which `sample` draws `wi`.
    #[inline]
    pub fn pdf(&self, n: Vec3A, wo: Vec3A, wi: Vec3A) -> f32 {
        match self {
            Bsdf::Lambert(b) => b.pdf(n, wo, wi),
            Bsdf::Phong(b) => b.pdf(n, wo, wi),
        }
    }

    /// The probability that `sample` draws from the diffuse (cosine) lobe.
    #[inline]
    pub fn diffuse_share(&self) -> f32 {
        match self {
            Bsdf::Lambert(_) => 1.0,
            Bsdf::Phong(b) => b.diffuse_share(),
        }
    }

    /// Draws ωi with `u_lobe` choosing the lobe and (u, v) placing the direction in it.
    #[inline]
    pub fn sample(&self, n: Vec3A, wo: Vec3A, u_lobe: f32, u: f32, v: f32) -> BsdfSample {
        match self {
            Bsdf::Lambert(b) => b.sample(n, wo, u, v),
            Bsdf::Phong(b) => b.sample(n, wo, u_lobe, u, v),
        }
    }
}

#[cfg(test)]
pub(crate) mod chi2 {
    //! Chi-square goodness-of-fit of sampled directions against the pdf, as pbrt-v4 and
    //! Mitsuba 3 test their samplers: a (cosθ, φ) grid over the whole sphere around the normal,
    //! the pdf integrated per cell by Gauss–Legendre quadrature, cells expecting fewer than 5
    //! samples pooled.

    use super::Bsdf;
    use crate::rng::Rng;
    use crate::sampling::Frame;
    use glam::Vec3A;
    use statrs::distribution::{ChiSquared, ContinuousCDF};
    use std::f64::consts::PI;

    pub const THETA_BINS: usize = 48;
    pub const PHI_BINS: usize = 96;

    /// 8-point Gauss–Legendre nodes and weights on [-1, 1].
    const GL: [(f64, f64); 8] = [
        (-0.960_289_856_497_536_3, 0.101_228_536_290_376_3),
        (-0.796_666_477_413_626_7, 0.222_381_034_453_374_5),
        (-0.525_532_409_916_329, 0.313_706_645_877_887_3),
        (-0.183_434_642_495_649_8, 0.362_683_783_378_362),
        (0.183_434_642_495_649_8, 0.362_683_783_378_362),
        (0.525_532_409_916_329, 0.313_706_645_877_887_3),
        (0.796_666_477_413_626_7, 0.222_381_034_453_374_5),
        (0.960_289_856_497_536_3, 0.101_228_536_290_376_3),
    ];

    /// p-value of `samples` directions drawn from `bsdf` at `wo` (normal +z).
    pub fn p_value(bsdf: &Bsdf, wo: Vec3A, samples: usize, seed: u64) -> f64 {
        let n = Vec3A::Z;
        p_value_of(
            |rng: &mut Rng| bsdf.sample(n, wo, rng.next_f32(), rng.next_f32(), rng.next_f32()).wi,
            |w| bsdf.pdf(n, wo, w) as f64,
            samples,
            seed,
        )
    }

    /// p-value of directions drawn by `sample` against the density `pdf` (normal +z), on a
    /// grid uniform in (cosθ, φ) around +z.
    pub fn p_value_of(
        sample: impl Fn(&mut Rng) -> Vec3A,
        pdf: impl Fn(Vec3A) -> f64,
        samples: usize,
        seed: u64,
    ) -> f64 {
        p_value_on_grid(sample, pdf, Vec3A::Z, 1.0, samples, seed)
    }

    /// The same on a grid around `axis` whose cosθ bands have edges 1 − 2(k/K)^`power`: with
    /// power > 1 the bands crowd toward the axis, so a lobe around it of exponent 1e4 (0.014
    /// rad wide) spans several bands and each cell's quadrature stays accurate.
    pub fn p_value_on_grid(
        sample: impl Fn(&mut Rng) -> Vec3A,
        pdf: impl Fn(Vec3A) -> f64,
        axis: Vec3A,
        power: f64,
        samples: usize,
        seed: u64,
    ) -> f64 {
        let frame = Frame::new(axis);
        let k = THETA_BINS as f64;
        let edge = |i: f64| 1.0 - 2.0 * (i / k).powf(power);
        let axis64 = glam::DVec3::new(axis.x as f64, axis.y as f64, axis.z as f64);
        let cell = |world: Vec3A, w: Vec3A| -> usize {
            // cosθ in f64 from the world direction: near the axis the bands are ~1e-5 wide.
            let x = glam::DVec3::new(world.x as f64, world.y as f64, world.z as f64)
                .normalize()
                .dot(axis64)
                .clamp(-1.0, 1.0);
            let band = (((1.0 - x) * 0.5).powf(1.0 / power) * k) as usize;
            let mut phi = (w.y as f64).atan2(w.x as f64);
            if phi < 0.0 {
                phi += 2.0 * PI;
            }
            let pb = (phi / (2.0 * PI) * PHI_BINS as f64) as usize;
            band.min(THETA_BINS - 1) * PHI_BINS + pb.min(PHI_BINS - 1)
        };
        let mut observed = vec![0.0f64; THETA_BINS * PHI_BINS];
        let mut rng = Rng::for_stream(seed, 0, 0);
        for _ in 0..samples {
            let w = sample(&mut rng);
            observed[cell(w, frame.to_local(w))] += 1.0;
        }
        // Expected counts: pdf integrated over each cell in (cosθ, φ), where dω = dcosθ dφ,
        // each cell subdivided 4×4 with 8-point Gauss–Legendre.
        let mut expected = vec![0.0f64; THETA_BINS * PHI_BINS];
        let dp = 2.0 * PI / PHI_BINS as f64;
        const SUB: usize = 4;
        for (i, e) in expected.iter_mut().enumerate() {
            let (ti, pi) = (i / PHI_BINS, i % PHI_BINS);
            let (top, bottom) = (edge(ti as f64), edge(ti as f64 + 1.0));
            let dc = (top - bottom) / SUB as f64;
            let mut sum = 0.0;
            for sc in 0..SUB {
                for sp in 0..SUB {
                    let c0 = bottom + dc * sc as f64;
                    let p0 = dp * (pi as f64 + sp as f64 / SUB as f64);
                    let (hc, hp) = (dc * 0.5, dp / SUB as f64 * 0.5);
                    for (xc, wc) in GL {
                        for (xp, wp) in GL {
                            let c = c0 + hc * (1.0 + xc);
                            let p = p0 + hp * (1.0 + xp);
                            let s = (1.0 - c * c).max(0.0).sqrt();
                            let local = Vec3A::new((s * p.cos()) as f32, (s * p.sin()) as f32, c as f32);
                            sum += wc * wp * hc * hp * pdf(frame.to_world(local));
                        }
                    }
                }
            }
            *e = sum * samples as f64;
        }
        chi2_test(&observed, &expected)
    }

    /// Pearson's statistic with cells expecting < 5 pooled into one; returns the p-value.
    pub fn chi2_test(observed: &[f64], expected: &[f64]) -> f64 {
        let mut order: Vec<usize> = (0..expected.len()).collect();
        order.sort_by(|&a, &b| expected[a].total_cmp(&expected[b]));
        let (mut pooled_o, mut pooled_e) = (0.0, 0.0);
        let (mut stat, mut dof) = (0.0, 0usize);
        for &i in &order {
            if expected[i] < 5.0 || pooled_e > 0.0 && pooled_e < 5.0 {
                pooled_o += observed[i];
                pooled_e += expected[i];
                continue;
            }
            stat += (observed[i] - expected[i]).powi(2) / expected[i];
            dof += 1;
        }
        if pooled_e > 0.0 {
            stat += (pooled_o - pooled_e).powi(2) / pooled_e;
            dof += 1;
        }
        // An observed sample where the pdf is zero is a certain failure.
        if observed.iter().zip(expected).any(|(o, e)| *o > 0.0 && *e == 0.0) {
            return 0.0;
        }
        let dist = ChiSquared::new((dof - 1) as f64).expect("dof ≥ 2");
        1.0 - dist.cdf(stat)
    }

    /// Šidák-corrected significance for `tests` tests at overall level `alpha`.
    pub fn sidak(alpha: f64, tests: usize) -> f64 {
        1.0 - (1.0 - alpha).powf(1.0 / tests as f64)
    }
}
