//! The Lambertian BRDF: f = ρ/π, sampled with the cosine-weighted hemisphere.

use super::BsdfSample;
use crate::sampling::{cosine_hemisphere, Frame};
use crate::Color;
use glam::Vec3A;
use std::f32::consts::FRAC_1_PI;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lambert {
    pub kd: Color,
}

impl Lambert {
    pub fn eval(&self, n: Vec3A, wo: Vec3A, wi: Vec3A) -> Color {
        if n.dot(wi) > 0.0 && n.dot(wo) > 0.0 {
            self.kd * FRAC_1_PI
        } else {
            Color::ZERO
        }
    }

    pub fn pdf(&self, n: Vec3A, _wo: Vec3A, wi: Vec3A) -> f32 {
        n.dot(wi).max(0.0) * FRAC_1_PI
    }

    pub fn sample(&self, n: Vec3A, wo: Vec3A, u: f32, v: f32) -> BsdfSample {
        let local = cosine_hemisphere(u, v);
        let wi = Frame::new(n).to_world(local);
        let cos = n.dot(wi);
        // f·cos/pdf = (ρ/π)·cos/(cos/π) = ρ.
        let weight = if cos > 0.0 && n.dot(wo) > 0.0 { self.kd } else { Color::ZERO };
        BsdfSample { wi, weight, pdf: cos.max(0.0) * FRAC_1_PI }
    }
}

#[cfg(test)]
mod tests {
    use super::super::chi2::{p_value, sidak};
    use super::super::Bsdf;
    use super::*;

    #[test]
    fn lambert_sampling_matches_pdf_chi2() {
        let bsdf = Bsdf::Lambert(Lambert { kd: Color::splat(0.5) });
        let wos = [Vec3A::Z, Vec3A::new(0.6, 0.0, 0.8), Vec3A::new(-0.99, 0.0, 0.141).normalize()];
        let alpha = sidak(0.01, wos.len());
        for (k, wo) in wos.into_iter().enumerate() {
            let p = p_value(&bsdf, wo, 1_000_000, 100 + k as u64);
            assert!(p > alpha, "wo {wo}: p = {p} < {alpha}");
        }
    }

    #[test]
    fn lambert_weight_is_albedo() {
        let b = Lambert { kd: Color::new(0.2, 0.5, 0.9) };
        let s = b.sample(Vec3A::Z, Vec3A::Z, 0.3, 0.7);
        let direct = b.eval(Vec3A::Z, Vec3A::Z, s.wi) * s.wi.z / s.pdf;
        assert!((s.weight - b.kd).abs().max_element() < 1e-6);
        assert!((direct - b.kd).abs().max_element() < 1e-5);
    }
}
