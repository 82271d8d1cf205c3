//! W-lane forms of the arithmetic the wavefront's stages run on many paths at once (`wide`'s
//! f32x4, W = 4). Each does, lane by lane, the same IEEE operations in the same order as its scalar form
//! (glam's `Vec3A` and the functions named), so a lane gets the scalar form's bits: the
//! wavefront is tested bit for bit against the scalar path tracer.

use crate::geometry::{as_lanes, from_lanes};
use glam::Vec3A;
use wide::{CmpEq, CmpGt, CmpLe};

/// The lane vectors: four f32, one SSE register on the baseline x86-64 target. Eight (`f32x8`,
/// two SSE halves there) spilled registers: the batch ran 3.5% slower (benches/integrator.rs).
pub type Vf = wide::f32x4;
/// Lanes a SIMD stage processes at once.
pub const W: usize = 4;

/// W 3-vectors, one per lane, as three `Vf`.
#[derive(Clone, Copy, Debug)]
pub struct V3 {
    pub x: Vf,
    pub y: Vf,
    pub z: Vf,
}

/// W scalars, `f` of each lane.
#[inline(always)]
pub fn gather(f: impl Fn(usize) -> f32) -> Vf {
    Vf::new(std::array::from_fn(f))
}

impl V3 {
    /// W vectors, `f` of each lane.
    #[inline(always)]
    pub fn gather(f: impl Fn(usize) -> Vec3A) -> V3 {
        // Each Vec3A is already a register of four lanes (x, y, z, unused): a 4x4 transpose.
        let [x, y, z, _] = Vf::transpose(std::array::from_fn(|j| as_lanes(f(j))));
        V3 { x, y, z }
    }

    /// Every lane as a `Vec3A` (the transpose back).
    #[inline(always)]
    pub fn lanes(&self) -> [Vec3A; W] {
        Vf::transpose([self.x, self.y, self.z, Vf::ZERO]).map(from_lanes)
    }

    #[inline(always)]
    pub fn splat(v: Vec3A) -> V3 {
        V3 { x: Vf::splat(v.x), y: Vf::splat(v.y), z: Vf::splat(v.z) }
    }

    /// `Vec3A::dot`: (x·x' + y·y') + z·z', as glam's SSE form adds them.
    #[inline(always)]
    pub fn dot(self, o: V3) -> Vf {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    #[inline(always)]
    pub fn add(self, o: V3) -> V3 {
        V3 { x: self.x + o.x, y: self.y + o.y, z: self.z + o.z }
    }

    #[inline(always)]
    pub fn sub(self, o: V3) -> V3 {
        V3 { x: self.x - o.x, y: self.y - o.y, z: self.z - o.z }
    }

    /// Component by component (`Vec3A * Vec3A`).
    #[inline(always)]
    pub fn mul(self, o: V3) -> V3 {
        V3 { x: self.x * o.x, y: self.y * o.y, z: self.z * o.z }
    }

    /// `Vec3A * f32`.
    #[inline(always)]
    pub fn scale(self, s: Vf) -> V3 {
        V3 { x: self.x * s, y: self.y * s, z: self.z * s }
    }

    /// `Vec3A / f32`.
    #[inline(always)]
    pub fn div(self, s: Vf) -> V3 {
        V3 { x: self.x / s, y: self.y / s, z: self.z / s }
    }

    /// `-Vec3A`: the sign bits flipped, as glam does (`wide`'s negation is 0 − x, which
    /// turns −0 into +0, and a zero's sign decides the frame `to_world` builds).
    #[inline(always)]
    pub fn neg(self) -> V3 {
        let s = Vf::splat(-0.0);
        V3 { x: self.x ^ s, y: self.y ^ s, z: self.z ^ s }
    }

    /// `mask ? self : o`, lane by lane.
    #[inline(always)]
    pub fn select(mask: Vf, t: V3, f: V3) -> V3 {
        V3 { x: mask.blend(t.x, f.x), y: mask.blend(t.y, f.y), z: mask.blend(t.z, f.z) }
    }

    /// `Vec3A::max_element`.
    #[inline(always)]
    pub fn max_element(self) -> Vf {
        self.x.max(self.z).max(self.y.max(self.z))
    }
}

/// `geometry::offset_origin` of W points.
#[inline(always)]
pub fn offset_origin(p: V3, n: V3, scale: Vf) -> V3 {
    use crate::geometry::offset_lanes;
    V3 { x: offset_lanes(p.x, n.x, scale), y: offset_lanes(p.y, n.y, scale), z: offset_lanes(p.z, n.z, scale) }
}

/// `sampling::power_heuristic` of W pairs of densities.
#[inline(always)]
pub fn power_heuristic(a: Vf, b: Vf) -> Vf {
    let r = b / a;
    let w = r.is_nan().blend(Vf::splat(0.5), Vf::ONE / (Vf::ONE + r * r));
    a.cmp_le(0.0).blend(Vf::ZERO, w)
}

/// `sampling::sin_cos_quarter` of W angles.
#[inline(always)]
pub fn sin_cos_quarter(t: Vf) -> (Vf, Vf) {
    use crate::sampling::{COS, SIN};
    let z = t * t;
    let s = ((z * SIN[0] + SIN[1]) * z + SIN[2]) * z * t + t;
    let c = ((z * COS[0] + COS[1]) * z + COS[2]) * z * z - z * 0.5 + 1.0;
    (s, c)
}

/// `sampling::cosine_hemisphere` of W pairs of numbers.
#[inline(always)]
pub fn cosine_hemisphere(u: Vf, v: Vf) -> V3 {
    const HALF_STEP: f32 = 1.0 / 16_777_216.0;
    let (a, b) = (u * 2.0 - 1.0 + HALF_STEP, v * 2.0 - 1.0 + HALF_STEP);
    let first = a.abs().cmp_gt(b.abs());
    let (r, num, den) = (first.blend(a, b), first.blend(b, a), first.blend(a, b));
    let (s, c) = sin_cos_quarter((num / den) * std::f32::consts::FRAC_PI_4);
    let (sin, cos) = (first.blend(s, c), first.blend(c, s));
    let centre = a.cmp_eq(0.0) & b.cmp_eq(0.0);
    let (r, sin, cos) = (centre.blend(Vf::ZERO, r), centre.blend(Vf::ZERO, sin), centre.blend(Vf::ONE, cos));
    V3 { x: r * cos, y: r * sin, z: (Vf::ONE - r * r).max(Vf::ZERO).sqrt() }
}

/// `sampling::Frame::new(n).to_world(v)` for W normals and local vectors.
#[inline(always)]
pub fn to_world(n: V3, v: V3) -> V3 {
    let sign = Vf::ONE.copysign(n.z);
    let a = -Vf::ONE / (sign + n.z);
    let b = n.x * n.y * a;
    let s = V3 { x: Vf::ONE + sign * n.x * n.x * a, y: sign * b, z: -sign * n.x };
    let t = V3 { x: b, y: sign + n.y * n.y * a, z: -n.y };
    s.scale(v.x).add(t.scale(v.y)).add(n.scale(v.z))
}

/// `Lambert::sample` around the shading normals `n` with the numbers (u, v), where `wo_up`
/// masks the lanes whose viewer is above `n`: the directions, the lanes that keep their
/// weight (the direction above `n` too), and the densities.
#[inline(always)]
pub fn lambert_sample(n: V3, wo_up: Vf, u: Vf, v: Vf) -> (V3, Vf, Vf) {
    let wi = to_world(n, cosine_hemisphere(u, v));
    let cos = n.dot(wi);
    (wi, positive(cos) & wo_up, cos.max(Vf::ZERO) * std::f32::consts::FRAC_1_PI)
}

/// `x > 0` as a lane mask (false for NaN, as the scalar comparison is).
#[inline(always)]
pub fn positive(x: Vf) -> Vf {
    x.cmp_gt(0.0)
}

/// `!(x <= 0)` as a lane mask (true for NaN, as the scalar `if x <= 0.0 { reject }` lets it
/// through).
#[inline(always)]
pub fn not_le_zero(x: Vf) -> Vf {
    !x.cmp_le(0.0)
}

/// `x != 0` as a lane mask.
#[inline(always)]
pub fn nonzero(x: Vf) -> Vf {
    !x.cmp_eq(0.0)
}

/// Whether lane `j` of a mask is set.
#[inline(always)]
pub fn lane_set(mask: Vf, j: usize) -> bool {
    mask.move_mask() & (1 << j) != 0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// Random vectors over many scales, with exact zeros and values at the offset's switch.
    fn samples(rng: &mut Rng, n: usize) -> Vec<(Vec3A, Vec3A, f32)> {
        (0..n)
            .map(|i| {
                let mut c = || {
                    let e = (rng.next_f32() * 16.0 - 8.0).exp2();
                    let s = if rng.next_f32() < 0.5 { -1.0 } else { 1.0 };
                    match i % 7 {
                        0 => 0.0,
                        1 => s / 32.0,
                        _ => s * e * rng.next_f32(),
                    }
                };
                let p = Vec3A::new(c(), c(), c());
                let n = Vec3A::new(c(), c(), c()).try_normalize().unwrap_or(Vec3A::Z);
                (p, n, 1.0 + rng.next_f32() * 4.0)
            })
            .collect()
    }

    #[test]
    fn lane_sampling_gives_the_scalar_bits() {
        // Numbers on the 2^-24 grid the samplers draw, with the extremes and the centre.
        let mut rng = Rng::for_stream(4, 5, 6);
        let mut us: Vec<(f32, f32)> = (0..8 * 20_000).map(|_| (rng.next_f32(), rng.next_f32())).collect();
        let c = 0.5 - f32::EPSILON / 4.0;
        us[..8].copy_from_slice(&[
            (0.0, 0.0),
            (0.0, 0.5),
            (c, c),
            (0.5, 0.0),
            (c, 0.9),
            (0.9, c),
            (0.25, 0.25),
            (0.75, 0.25),
        ]);
        for (k, ch) in us.chunks(W).enumerate() {
            let (u, v) = (gather(|j| ch[j].0), gather(|j| ch[j].1));
            let local = cosine_hemisphere(u, v);
            // Normals of every sign, including the poles.
            let n = V3::gather(|j| match (k + j) % 5 {
                0 => Vec3A::Z,
                1 => -Vec3A::Z,
                _ => Vec3A::new(ch[j].0 - 0.5, ch[j].1 - 0.5, (j as f32 - 3.5) * 0.1).normalize(),
            });
            let world = to_world(n, local);
            for (j, &(uj, vj)) in ch.iter().enumerate() {
                let want = crate::sampling::cosine_hemisphere(uj, vj);
                let bits = |v: Vec3A| v.to_array().map(f32::to_bits);
                assert_eq!(bits(local.lanes()[j]), bits(want), "cosine_hemisphere({uj}, {vj})");
                let w = crate::sampling::Frame::new(n.lanes()[j]).to_world(want);
                assert_eq!(bits(world.lanes()[j]), bits(w), "to_world around {}", n.lanes()[j]);
            }
        }
    }

    #[test]
    fn lane_forms_give_the_scalar_bits() {
        let mut rng = Rng::for_stream(1, 2, 3);
        let s = samples(&mut rng, 8 * 4000);
        for c in s.chunks(W) {
            let p = V3::gather(|j| c[j].0);
            let n = V3::gather(|j| c[j].1);
            let scale = gather(|j| c[j].2);
            let off = offset_origin(p, n, scale);
            let dot = p.dot(n);
            let len = p.dot(p).sqrt();
            let unit = p.div(len);
            let (a, b) = (gather(|j| c[j].0.x), gather(|j| c[j].1.y));
            let ph = power_heuristic(a, b);
            for (j, &(pj, nj, sj)) in c.iter().enumerate() {
                assert_eq!(off.lanes()[j], crate::geometry::offset_origin(pj, nj, sj), "offset of {pj} along {nj}");
                assert_eq!(dot.as_array_ref()[j].to_bits(), pj.dot(nj).to_bits());
                assert_eq!(len.as_array_ref()[j].to_bits(), pj.length().to_bits());
                let u = pj / pj.length();
                assert!(unit.lanes()[j].to_array().iter().zip(u.to_array()).all(|(a, b)| a.to_bits() == b.to_bits()));
                let want = crate::sampling::power_heuristic(pj.x, nj.y);
                assert_eq!(ph.as_array_ref()[j].to_bits(), want.to_bits(), "power heuristic of {} {}", pj.x, nj.y);
            }
        }
    }
}
