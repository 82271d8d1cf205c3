//! The modified, energy-conserving Phong BRDF (Lafortune and Willems 1994):
//! f = kd/π + ks·(n+2)/(2π)·cos^n α, α the angle between ωi and the mirror direction of ωo.
//! Sampled as a mixture of the cosine lobe and the Phong lobe around the mirror direction,
//! chosen by luminance; the pdf is the mixture's.

use super::BsdfSample;
use crate::sampling::{cosine_hemisphere, phong_lobe, phong_lobe_pdf, reflect, Frame};
use crate::{luminance, Color};
use glam::Vec3A;
use std::f32::consts::{FRAC_1_PI, PI};

/// The largest exponent a scene may give. The lobe's width in 1 − cos α is about 1/n, and
/// near cos α = 1 an f32 resolves steps of 6e-8: at 1e6 a sampled direction still lands on
/// ~16 distinct cosines across the lobe, while at 1e20 every one rounds to the mirror
/// direction itself, where f = (n+2)/2π is 1.6e19 and a point light seen there gives a
/// 32×32 render a mean of 5e6 (measured). radiant has no perfect mirror to stand in for it.
pub const MOST_EXPONENT: f32 = 1e6;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Phong {
    pub kd: Color,
    pub ks: Color,
    pub exponent: f32,
    /// Probability of sampling the specular lobe: lum(ks)/(lum(kd)+lum(ks)).
    ps: f32,
}

impl Phong {
    /// The caller guarantees kd + ks ≤ 1 per channel (the scene loader rejects the rest).
    pub fn new(kd: Color, ks: Color, exponent: f32) -> Phong {
        let (ld, ls) = (luminance(kd), luminance(ks));
        let ps = if ld + ls > 0.0 { ls / (ld + ls) } else { 0.0 };
        Phong { kd, ks, exponent, ps }
    }

    /// The probability of sampling the cosine lobe.
    pub fn diffuse_share(&self) -> f32 {
        1.0 - self.ps
    }

    pub fn eval(&self, n: Vec3A, wo: Vec3A, wi: Vec3A) -> Color {
        if n.dot(wi) <= 0.0 || n.dot(wo) <= 0.0 {
            return Color::ZERO;
        }
        let cos_a = reflect(wo, n).dot(wi).max(0.0);
        let spec = (self.exponent + 2.0) / (2.0 * PI) * cos_a.powf(self.exponent);
        self.kd * FRAC_1_PI + self.ks * spec
    }

    pub fn pdf(&self, n: Vec3A, wo: Vec3A, wi: Vec3A) -> f32 {
        let diffuse = n.dot(wi).max(0.0) * FRAC_1_PI;
        let lobe = phong_lobe_pdf(reflect(wo, n).dot(wi), self.exponent);
        (1.0 - self.ps) * diffuse + self.ps * lobe
    }

    pub fn sample(&self, n: Vec3A, wo: Vec3A, u_lobe: f32, u: f32, v: f32) -> BsdfSample {
        let wi = if u_lobe < self.ps {
            Frame::new(reflect(wo, n)).to_world(phong_lobe(u, v, self.exponent))
        } else {
            Frame::new(n).to_world(cosine_hemisphere(u, v))
        };
        let pdf = self.pdf(n, wo, wi);
        let cos = n.dot(wi);
        // A lobe sample below the surface contributes nothing; it is not drawn again.
        let weight = if cos > 0.0 && pdf > 0.0 { self.eval(n, wo, wi) * (cos / pdf) } else { Color::ZERO };
        BsdfSample { wi, weight, pdf }
    }
}

#[cfg(test)]
mod tests {
    use super::super::chi2::{p_value, sidak};
    use super::super::Bsdf;
    use super::*;

    #[test]
    fn phong_sampling_matches_pdf_chi2() {
        let mixes = [(0.5, 0.5), (0.1, 0.8), (0.8, 0.15), (0.0, 0.9)];
        let exponents = [1.0, 10.0, 100.0, 1000.0];
        let wos = [
            Vec3A::new(0.0, 0.0, 1.0),
            Vec3A::new(0.5, 0.3, 0.81).normalize(),
            Vec3A::new(0.95, 0.0, 0.31).normalize(),
        ];
        let tests = mixes.len() * exponents.len() * wos.len();
        let alpha = sidak(0.01, tests);
        let mut k = 0;
        for (kd, ks) in mixes {
            for n in exponents {
                for wo in wos {
                    let bsdf = Bsdf::Phong(Phong::new(Color::splat(kd), Color::splat(ks), n));
                    let p = p_value(&bsdf, wo, 1_000_000, 1000 + k);
                    assert!(p > alpha, "kd {kd} ks {ks} n {n} wo {wo}: p = {p:e} < {alpha:e}");
                    k += 1;
                }
            }
        }
    }

    #[test]
    fn phong_sampling_matches_pdf_chi2_up_to_n_1e4() {
        // Exponents where the uniform grid cannot resolve the lobe: a grid crowded around the
        // mirror direction (cosθ band edges 1 − 2(k/K)^3; steeper crowding makes bands
        // narrower than f32 resolves near the axis), 1e6 samples per case.
        use super::super::chi2::p_value_on_grid;
        let wos = [Vec3A::Z, Vec3A::new(0.5, 0.3, 0.81).normalize(), Vec3A::new(0.95, 0.0, 0.31).normalize()];
        let cases: Vec<(f32, f32, f32, Vec3A)> = [(0.1, 0.8), (0.0, 0.9)]
            .iter()
            .flat_map(|&(kd, ks)| [1000.0, 1e4].into_iter().flat_map(move |n| wos.map(|wo| (kd, ks, n, wo))))
            .collect();
        let alpha = sidak(0.01, cases.len());
        for (k, &(kd, ks, n, wo)) in cases.iter().enumerate() {
            let b = Phong::new(Color::splat(kd), Color::splat(ks), n);
            let p = p_value_on_grid(
                |r| b.sample(Vec3A::Z, wo, r.next_f32(), r.next_f32(), r.next_f32()).wi,
                |w| b.pdf(Vec3A::Z, wo, w) as f64,
                reflect(wo, Vec3A::Z),
                3.0,
                1_000_000,
                2000 + k as u64,
            );
            assert!(p > alpha, "kd {kd} ks {ks} n {n} wo {wo}: p = {p:e} < {alpha:e}");
        }
        // And the crowded grid still rejects a wrong exponent (1.2e4 drawn, 1e4 claimed).
        let (claimed, drawn) =
            (Phong::new(Color::ZERO, Color::splat(0.9), 1e4), Phong::new(Color::ZERO, Color::splat(0.9), 1.2e4));
        let wo = wos[1];
        let p = p_value_on_grid(
            |r| drawn.sample(Vec3A::Z, wo, r.next_f32(), r.next_f32(), r.next_f32()).wi,
            |w| claimed.pdf(Vec3A::Z, wo, w) as f64,
            reflect(wo, Vec3A::Z),
            5.0,
            1_000_000,
            7,
        );
        assert!(p < 1e-6, "1.2e4 vs 1e4: p = {p:e}");
    }

    #[test]
    fn phong_chi2_rejects_a_wrong_pdf() {
        // The test has power: directions drawn with n = 120 fail against the pdf of n = 100,
        // and a sampler that forgets the diffuse lobe fails against the mixture pdf.
        use super::super::chi2::p_value_of;
        let wo = Vec3A::new(0.5, 0.3, 0.81).normalize();
        let claimed = Phong::new(Color::splat(0.1), Color::splat(0.8), 100.0);
        let drawn = Phong::new(Color::splat(0.1), Color::splat(0.8), 120.0);
        let pdf = |w| claimed.pdf(Vec3A::Z, wo, w) as f64;
        let p =
            p_value_of(|r| drawn.sample(Vec3A::Z, wo, r.next_f32(), r.next_f32(), r.next_f32()).wi, pdf, 1_000_000, 5);
        assert!(p < 1e-6, "exponent 120 vs 100: p = {p:e}");
        let p = p_value_of(|r| claimed.sample(Vec3A::Z, wo, 0.0, r.next_f32(), r.next_f32()).wi, pdf, 1_000_000, 6);
        assert!(p < 1e-6, "specular lobe only: p = {p:e}");
    }

    #[test]
    fn phong_mixture_pdf_integrates_to_one() {
        // ∫ pdf dω over the whole sphere = 1 for every exponent and outgoing direction, by the
        // midpoint rule in (θ, φ) around the mirror direction, fine enough for a lobe of
        // n = 1e4 (about 0.014 rad wide: ~90 steps across it).
        for n in [1.0, 100.0, 1e4] {
            for wo in [Vec3A::Z, Vec3A::new(0.95, 0.0, 0.31).normalize()] {
                let b = Phong::new(Color::splat(0.3), Color::splat(0.6), n);
                let frame = crate::sampling::Frame::new(reflect(wo, Vec3A::Z));
                let (nt, np) = (20_000, 400);
                let (dt, dp) = (std::f64::consts::PI / nt as f64, 2.0 * std::f64::consts::PI / np as f64);
                let mut sum = 0.0f64;
                for i in 0..nt {
                    let theta = (i as f64 + 0.5) * dt;
                    let (st, ct) = theta.sin_cos();
                    for j in 0..np {
                        let (sp, cp) = ((j as f64 + 0.5) * dp).sin_cos();
                        let w = frame.to_world(Vec3A::new((st * cp) as f32, (st * sp) as f32, ct as f32));
                        sum += b.pdf(Vec3A::Z, wo, w) as f64 * st;
                    }
                }
                let integral = sum * dt * dp;
                assert!((integral - 1.0).abs() < 1e-3, "n {n} wo {wo}: {integral}");
            }
        }
    }

    #[test]
    fn phong_albedo_never_exceeds_one() {
        // Directional albedo ∫ f cosθ dω by quadrature in (θ, φ) around the mirror direction,
        // for kd + ks = 1, exponents up to 1e4 and outgoing angles up to 89.9°.
        for (kd, ks) in [(0.0, 1.0), (0.5, 0.5), (0.9, 0.1)] {
            for n in [1.0, 10.0, 100.0, 1000.0, 1e4] {
                let b = Phong::new(Color::splat(kd), Color::splat(ks), n);
                for deg in [0.0f32, 30.0, 60.0, 80.0, 89.0, 89.9] {
                    let (st, ct) = deg.to_radians().sin_cos();
                    let wo = Vec3A::new(st, 0.0, ct);
                    let frame = crate::sampling::Frame::new(reflect(wo, Vec3A::Z));
                    let (nt, np) = (8000, 200);
                    let (dt, dp) = (std::f64::consts::PI / nt as f64, 2.0 * std::f64::consts::PI / np as f64);
                    let mut sum = 0.0f64;
                    for i in 0..nt {
                        let th = (i as f64 + 0.5) * dt;
                        let (s1, c1) = th.sin_cos();
                        for j in 0..np {
                            let (sp, cp) = ((j as f64 + 0.5) * dp).sin_cos();
                            let wi = frame.to_world(Vec3A::new((s1 * cp) as f32, (s1 * sp) as f32, c1 as f32));
                            let f = b.eval(Vec3A::Z, wo, wi).x as f64;
                            sum += f * (wi.z.max(0.0) as f64) * s1;
                        }
                    }
                    let albedo = sum * dt * dp;
                    assert!(albedo <= 1.0 + 2e-3, "kd {kd} ks {ks} n {n} at {deg}°: albedo {albedo}");
                    assert!(albedo.is_finite() && albedo >= 0.0);
                }
            }
        }
    }

    #[test]
    fn sampled_directions_never_have_zero_pdf_up_to_n_1e4() {
        let mut rng = crate::rng::Rng::for_stream(8, 0, 0);
        for n in [1000.0, 1e4] {
            let b = Phong::new(Color::splat(0.05), Color::splat(0.9), n);
            for wo in [Vec3A::Z, Vec3A::new(0.9999, 0.0, 0.0141).normalize()] {
                for _ in 0..100_000 {
                    let s = b.sample(Vec3A::Z, wo, rng.next_f32(), rng.next_f32(), rng.next_f32());
                    assert!(s.pdf > 0.0 && s.pdf.is_finite(), "n {n}: pdf {} for a sampled direction", s.pdf);
                    assert!(s.weight.is_finite() && s.weight.min_element() >= 0.0);
                }
            }
        }
    }

    #[test]
    fn below_surface_lobe_sample_has_zero_weight() {
        // Grazing wo: the mirror lobe straddles the horizon, so some lobe samples land below.
        let b = Phong::new(Color::ZERO, Color::splat(1.0), 10.0);
        let wo = Vec3A::new(0.999, 0.0, 0.0447).normalize();
        let mut rng = crate::rng::Rng::for_stream(3, 0, 0);
        let mut below = 0;
        for _ in 0..10_000 {
            let s = b.sample(Vec3A::Z, wo, 0.0, rng.next_f32(), rng.next_f32());
            assert!(s.weight.is_finite() && s.pdf.is_finite());
            if s.wi.z <= 0.0 {
                below += 1;
                assert_eq!(s.weight, Color::ZERO);
            }
        }
        assert!(below > 1000, "{below}");
    }
}
