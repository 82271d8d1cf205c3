//! Rays, hits, bounds, and the two primitive tests radiant has: triangles and quads.

pub mod pairs;
pub mod quad;
pub mod shading;
pub mod triangle;

pub use quad::Quad;
pub use triangle::{TriRay, Triangle};

use glam::Vec3A;

/// A ray `o + t·d`. `d` is unit length wherever the renderer makes one.
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    pub o: Vec3A,
    pub d: Vec3A,
}

/// The closest hit along a ray: distance, global primitive index and the primitive's own
/// surface coordinates (barycentrics for triangles, bilinear (u, v) for quads).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub t: f32,
    pub prim: u32,
    pub u: f32,
    pub v: f32,
}

/// An axis-aligned box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: Vec3A,
    pub max: Vec3A,
}

impl Aabb {
    pub const EMPTY: Aabb = Aabb { min: Vec3A::splat(f32::INFINITY), max: Vec3A::splat(f32::NEG_INFINITY) };

    pub fn from_points(points: &[Vec3A]) -> Aabb {
        points.iter().fold(Aabb::EMPTY, |b, &p| b.grow(p))
    }

    pub fn grow(self, p: Vec3A) -> Aabb {
        Aabb { min: self.min.min(p), max: self.max.max(p) }
    }

    pub fn union(self, o: Aabb) -> Aabb {
        Aabb { min: self.min.min(o.min), max: self.max.max(o.max) }
    }

    pub fn centroid(&self) -> Vec3A {
        0.5 * (self.min + self.max)
    }

    pub fn extent(&self) -> Vec3A {
        (self.max - self.min).max(Vec3A::ZERO)
    }

    pub fn surface_area(&self) -> f32 {
        let e = self.extent();
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }

    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x
    }
}

/// Moves a point on a primitive off its surface along the geometric normal `n` (pointing to
/// the side the new ray leaves from). `scale` is the primitive's largest vertex coordinate
/// magnitude: the next intersection test works with vertex − origin differences, so its
/// rounding, and the margin needed, grows with it.
///
/// After Wächter and Binder, "A Fast and Robust Method for Avoiding Self-Intersection" (Ray
/// Tracing Gems, 2019): a fixed number of ulps of the coordinate, and near zero a fixed
/// fraction of `scale` (their constant assumes unit-sized scenes; a Cornell wall at x = 0
/// with corners at 559 needs ~1e-5·559, not 1.5e-5). An absolute epsilon would fail both at
/// 1e5 (acne) and at 1e-3 (light leaks).
#[inline]
pub fn offset_origin(p: Vec3A, n: Vec3A, scale: f32) -> Vec3A {
    // The three coordinates as lanes of one vector: branch-free, where the coordinate's sign
    // and size had been two branches each (the sign one unpredictable).
    from_lanes(offset_lanes(as_lanes(p), as_lanes(n), wide::f32x4::splat(scale)))
}

/// A `Vec3A`'s register as four lanes (x, y, z, and the fourth unspecified): no copy where
/// glam keeps it in an SSE register.
#[inline(always)]
pub fn as_lanes(v: Vec3A) -> wide::f32x4 {
    #[cfg(target_arch = "x86_64")]
    return bytemuck::cast::<std::arch::x86_64::__m128, wide::f32x4>(v.into());
    #[cfg(not(target_arch = "x86_64"))]
    return wide::f32x4::new([v.x, v.y, v.z, 0.0]);
}

/// The first three lanes as a `Vec3A`.
#[inline(always)]
pub fn from_lanes(v: wide::f32x4) -> Vec3A {
    #[cfg(target_arch = "x86_64")]
    return Vec3A::from(bytemuck::cast::<wide::f32x4, std::arch::x86_64::__m128>(v));
    #[cfg(not(target_arch = "x86_64"))]
    return Vec3A::from_slice(&v.as_array_ref()[..3]);
}

/// `offset_origin` of one coordinate in each lane: a coordinate within `scale`/32 of zero
/// moves by `scale`/65536 along `n`, any other by 256·n ulps (|n| ≤ 1, so the truncation to
/// an integer is in range).
#[inline(always)]
pub fn offset_lanes(p: wide::f32x4, n: wide::f32x4, scale: wide::f32x4) -> wide::f32x4 {
    use wide::{f32x4, i32x4, CmpLt};
    const ORIGIN: f32 = 1.0 / 32.0;
    const FLOAT_SCALE: f32 = 1.0 / 65536.0;
    const INT_SCALE: f32 = 256.0;
    let (near, step) = (scale * ORIGIN, scale * FLOAT_SCALE);
    let close = p.abs().cmp_lt(near);
    let nudged = p + step * n;
    let of_i = (n * INT_SCALE).trunc_int();
    let bits: i32x4 = bytemuck::cast(p);
    let moved: i32x4 = bytemuck::cast::<f32x4, i32x4>(p.cmp_lt(0.0)).blend(bits - of_i, bits + of_i);
    close.blend(nudged, bytemuck::cast(moved))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The offset coordinate by coordinate, with the branches `offset_lanes` replaces.
    fn offset_by_coordinate(p: Vec3A, n: Vec3A, scale: f32) -> Vec3A {
        let (near, step) = ((1.0 / 32.0) * scale, (1.0 / 65536.0) * scale);
        let off = |p: f32, n: f32| -> f32 {
            if p.abs() < near {
                p + step * n
            } else {
                let of_i = (256.0 * n) as i32;
                let bits = p.to_bits() as i32;
                f32::from_bits(if p < 0.0 { bits - of_i } else { bits + of_i } as u32)
            }
        };
        Vec3A::new(off(p.x, n.x), off(p.y, n.y), off(p.z, n.z))
    }

    #[test]
    fn offset_in_lanes_is_the_offset_by_coordinate() {
        // Coordinates over 16 octaves either side of 1, of both signs, exact zeros and values
        // at the switch (scale/32), with unit normals of every sign: the same bits.
        let mut rng = crate::rng::Rng::for_stream(7, 8, 9);
        for i in 0..200_000 {
            let mut c = || {
                let s = if rng.next_f32() < 0.5 { -1.0 } else { 1.0 };
                match i % 7 {
                    0 => 0.0,
                    1 => s / 32.0,
                    _ => s * (rng.next_f32() * 32.0 - 16.0).exp2() * rng.next_f32(),
                }
            };
            let p = Vec3A::new(c(), c(), c());
            let n = Vec3A::new(c(), c(), c()).try_normalize().unwrap_or(Vec3A::Z);
            let scale = if i % 3 == 0 { 1.0 } else { 1.0 + rng.next_f32() * 1000.0 };
            let bits = |v: Vec3A| v.to_array().map(f32::to_bits);
            assert_eq!(
                bits(offset_origin(p, n, scale)),
                bits(offset_by_coordinate(p, n, scale)),
                "{p} along {n}, scale {scale}"
            );
        }
    }

    #[test]
    fn offset_moves_to_the_normal_side_at_every_scale() {
        let n = Vec3A::new(0.3, -0.5, 0.81).normalize();
        for s in [1e-3f32, 1.0, 550.0, 1e5, -1e5] {
            let p = Vec3A::new(s, -s * 0.5, s * 0.25);
            let q = offset_origin(p, n, p.abs().max_element().max(1e-3));
            assert!((q - p).dot(n) > 0.0, "scale {s}");
            assert!((q - p).length() <= 1e-3 * (1.0 + p.length()), "scale {s}");
        }
    }
}
