//! Sampling warps, orthonormal frames and MIS heuristics.

use glam::Vec3A;
use std::f32::consts::PI;

/// An orthonormal frame around a unit normal `n` (local z).
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    pub s: Vec3A,
    pub t: Vec3A,
    pub n: Vec3A,
}

impl Frame {
    /// Duff et al. 2017, "Building an orthonormal basis, revisited": branchless and continuous
    /// except at n.z = -1 exactly.
    pub fn new(n: Vec3A) -> Frame {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        let s = Vec3A::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
        let t = Vec3A::new(b, sign + n.y * n.y * a, -n.y);
        Frame { s, t, n }
    }

    pub fn to_world(&self, v: Vec3A) -> Vec3A {
        self.s * v.x + self.t * v.y + self.n * v.z
    }

    pub fn to_local(&self, v: Vec3A) -> Vec3A {
        Vec3A::new(v.dot(self.s), v.dot(self.t), v.dot(self.n))
    }
}

/// Shirley and Chiu's concentric map from [0,1)² to the unit disk: uniform by area, and it
/// keeps strata compact (the polar map r = √u, φ = 2πv stretches them into thin wedges), so
/// stratified points stay stratified on the disk.
pub fn concentric_disk(u: f32, v: f32) -> (f32, f32) {
    let (r, s, c) = concentric_polar(u, v);
    (r * c, r * s)
}

/// `concentric_disk` as (signed radius r, sin φ, cos φ). The random numbers are multiples of
/// 2^-24 (or coarser) in [0, 1): the half-step offset centres them on the square, so |r| < 1
/// and no sample lands on the rim (a horizon direction, below every cosine). φ is π/4·(b/a),
/// or π/2 − π/4·(a/b) whose sine and cosine are the cosine and sine of π/4·(a/b): both from
/// `sin_cos_quarter`, which the wavefront's SIMD form shares bit for bit.
#[inline]
fn concentric_polar(u: f32, v: f32) -> (f32, f32, f32) {
    const HALF_STEP: f32 = 1.0 / 16_777_216.0;
    let (a, b) = (2.0 * u - 1.0 + HALF_STEP, 2.0 * v - 1.0 + HALF_STEP);
    if a == 0.0 && b == 0.0 {
        (0.0, 0.0, 1.0)
    } else if a.abs() > b.abs() {
        let (s, c) = sin_cos_quarter(PI / 4.0 * (b / a));
        (a, s, c)
    } else {
        let (s, c) = sin_cos_quarter(PI / 4.0 * (a / b));
        (b, c, s)
    }
}

/// Minimax coefficients of sin and cos on [−π/4, π/4] (Cephes' sinf and cosf).
pub const SIN: [f32; 3] = [-1.951_529_6e-4, 8.332_161e-3, -1.666_665_5e-1];
pub const COS: [f32; 3] = [2.443_315_7e-5, -1.388_731_6e-3, 4.166_664_6e-2];

/// sin t and cos t for |t| ≤ π/4, within 2 ulps: plain polynomials, so the SIMD form
/// (`integrator::simd`) does the same operations and gets the same bits, which libm's
/// `sin_cos` would not give it.
#[inline]
pub fn sin_cos_quarter(t: f32) -> (f32, f32) {
    let z = t * t;
    let s = ((SIN[0] * z + SIN[1]) * z + SIN[2]) * z * t + t;
    let c = ((COS[0] * z + COS[1]) * z + COS[2]) * z * z - 0.5 * z + 1.0;
    (s, c)
}

/// Cosine-weighted hemisphere around +z (Malley: the concentric disk lifted to the
/// hemisphere); pdf = cosθ/π.
pub fn cosine_hemisphere(u: f32, v: f32) -> Vec3A {
    let (r, s, c) = concentric_polar(u, v);
    // z from r itself: x² + y² can round past 1 where r² does not.
    Vec3A::new(r * c, r * s, (1.0 - r * r).max(0.0).sqrt())
}

/// Phong lobe around +z: cosα = u^(1/(n+1)), φ = 2πv; pdf = (n+1)/(2π)·cos^n α.
pub fn phong_lobe(u: f32, v: f32, exponent: f32) -> Vec3A {
    // exp(ln u / (n+1)) stays accurate for exponents up to 1e4 and beyond.
    let cos_a = if u > 0.0 { (u.ln() / (exponent + 1.0)).exp() } else { 0.0 };
    let sin_a = (1.0 - cos_a * cos_a).max(0.0).sqrt();
    let phi = 2.0 * PI * v;
    Vec3A::new(sin_a * phi.cos(), sin_a * phi.sin(), cos_a)
}

/// Density of `phong_lobe` for a direction at cosine `cos_a` from the lobe axis.
pub fn phong_lobe_pdf(cos_a: f32, exponent: f32) -> f32 {
    if cos_a <= 0.0 {
        0.0
    } else {
        (exponent + 1.0) / (2.0 * PI) * cos_a.powf(exponent)
    }
}

/// Uniform point on a triangle, as barycentrics (b1, b2) of the second and third vertex.
pub fn uniform_triangle(u: f32, v: f32) -> (f32, f32) {
    // Heitz 2019's low-distortion square-to-triangle map would also do; this is the classic
    // square-root warp, exact in area.
    let su = u.sqrt();
    (su * (1.0 - v), su * v)
}

/// Veach's power heuristic (β = 2) for the technique with density `a` against `b`.
pub fn power_heuristic(a: f32, b: f32) -> f32 {
    // As 1/(1 + (b/a)²): squaring tiny densities (1e-30) would underflow to 0/0.
    if a <= 0.0 {
        return 0.0;
    }
    let r = b / a;
    if r.is_nan() {
        0.5
    } else {
        1.0 / (1.0 + r * r)
    }
}

/// Reflect `wo` about `n`: r = 2(n·ωo)n − ωo.
pub fn reflect(wo: Vec3A, n: Vec3A) -> Vec3A {
    2.0 * n.dot(wo) * n - wo
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_is_orthonormal_for_every_axis_sign() {
        for n in [
            Vec3A::Z,
            -Vec3A::Z,
            Vec3A::X,
            -Vec3A::Y,
            Vec3A::new(0.3, -0.4, 0.866).normalize(),
            Vec3A::new(1e-4, 0.0, -1.0).normalize(),
        ] {
            let f = Frame::new(n);
            assert!((f.s.length() - 1.0).abs() < 1e-5);
            assert!((f.t.length() - 1.0).abs() < 1e-5);
            assert!(f.s.dot(f.t).abs() < 1e-5 && f.s.dot(n).abs() < 1e-5 && f.t.dot(n).abs() < 1e-5);
            let v = Vec3A::new(0.2, -0.7, 0.3);
            assert!((f.to_local(f.to_world(v)) - v).length() < 1e-5);
        }
    }

    #[test]
    fn sin_cos_quarter_is_within_two_ulps_of_the_true_values() {
        // Every 64th float of [-π/4, π/4] against f64's sin and cos, in units of 2^-24 (an
        // ulp at 1; sin's own ulp below that), and the identity sin² + cos² = 1.
        let mut worst = (0.0f64, 0.0f64);
        let mut t = 0.0f32;
        while t <= std::f32::consts::FRAC_PI_4 {
            for t in [t, -t] {
                let (s, c) = sin_cos_quarter(t);
                let ulp_s = (t.abs() as f64).sin().max(1e-30).log2().floor().exp2() * 2f64.powi(-23);
                worst.0 = worst.0.max((s as f64 - (t as f64).sin()).abs() / ulp_s.max(f64::MIN_POSITIVE));
                worst.1 = worst.1.max((c as f64 - (t as f64).cos()).abs() / 2f64.powi(-24));
            }
            t = f32::from_bits(t.to_bits() + 64);
        }
        assert!(worst.0 <= 2.0 && worst.1 <= 2.0, "worst errors (ulps): sin {}, cos {}", worst.0, worst.1);
    }

    #[test]
    fn concentric_disk_is_uniform_by_area() {
        // Fractions of 4e5 points inside r < 0.5 (1/4) and in the first quadrant (1/4):
        // σ ≈ 6.8e-4 each; 5σ bounds. Every point lies in the disk.
        let mut rng = crate::rng::Rng::for_stream(6, 0, 0);
        let n = 400_000;
        let pts: Vec<(f32, f32)> = (0..n).map(|_| concentric_disk(rng.next_f32(), rng.next_f32())).collect();
        assert!(pts.iter().all(|&(x, y)| x * x + y * y <= 1.0 + 1e-6));
        let inner = pts.iter().filter(|&&(x, y)| x * x + y * y < 0.25).count() as f64 / n as f64;
        let quadrant = pts.iter().filter(|&&(x, y)| x > 0.0 && y > 0.0).count() as f64 / n as f64;
        assert!((inner - 0.25).abs() < 5.0 * 6.8e-4, "{inner}");
        assert!((quadrant - 0.25).abs() < 5.0 * 6.8e-4, "{quadrant}");
        // The smallest and largest numbers stay inside the rim: no horizon directions.
        for (u, v) in [(0.0, 0.0), (0.0, 0.5), (1.0 - f32::EPSILON / 2.0, 0.3)] {
            assert!(cosine_hemisphere(u, v).z > 0.0, "({u}, {v})");
        }
        // The one input that lands on the centre gives the pole, not 0/0.
        let c = 0.5 - f32::EPSILON / 4.0;
        assert_eq!(cosine_hemisphere(c, c), Vec3A::Z);
    }

    #[test]
    fn phong_lobe_pdf_integrates_to_one() {
        // Midpoint quadrature over cos α in [0, 1]: ∫ pdf dω = 2π ∫ pdf dcosα.
        for n in [1.0f32, 10.0, 100.0, 1000.0, 1e4] {
            let steps = 200_000;
            let mut sum = 0.0f64;
            for i in 0..steps {
                let c = (i as f64 + 0.5) / steps as f64;
                sum += phong_lobe_pdf(c as f32, n) as f64;
            }
            let integral = 2.0 * std::f64::consts::PI * sum / steps as f64;
            assert!((integral - 1.0).abs() < 2e-3, "n={n}: {integral}");
        }
    }

    #[test]
    fn power_heuristic_weights_sum_to_one() {
        for (a, b) in [(1.0, 2.0), (0.0, 3.0), (1e-30, 1e-30), (5.0, 0.0)] {
            let s = power_heuristic(a, b) + power_heuristic(b, a);
            assert!((s - 1.0).abs() < 1e-6, "{a} {b}: {s}");
        }
    }
}
