//! Rays, hits, bounds, and the two primitive tests radiant has: triangles and quads.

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
    const ORIGIN: f32 = 1.0 / 32.0;
    const FLOAT_SCALE: f32 = 1.0 / 65536.0;
    const INT_SCALE: f32 = 256.0;
    let (near, step) = (ORIGIN * scale, FLOAT_SCALE * scale);
    let off = |p: f32, n: f32| -> f32 {
        if p.abs() < near {
            p + step * n
        } else {
            let of_i = (INT_SCALE * n) as i32;
            let bits = p.to_bits() as i32;
            let moved = if p < 0.0 { bits - of_i } else { bits + of_i };
            f32::from_bits(moved as u32)
        }
    };
    Vec3A::new(off(p.x, n.x), off(p.y, n.y), off(p.z, n.z))
}

#[cfg(test)]
mod tests {
    use super::*;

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
