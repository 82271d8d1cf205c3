//! The watertight ray–triangle test (Woop, Benthin and Wald, JCGT 2013): no ray passes between
//! two triangles that share an edge, whatever the floating-point rounding.

use super::Aabb;
use glam::Vec3A;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triangle {
    pub v: [Vec3A; 3],
}

/// A ray prepared once for many watertight triangle tests: the axis permutation and shear
/// that make the ray direction +z.
#[derive(Clone, Copy, Debug)]
pub struct TriRay {
    o: Vec3A,
    k: [usize; 3],
    s: [f32; 3],
}

impl TriRay {
    pub fn new(o: Vec3A, d: Vec3A) -> TriRay {
        let a = d.abs();
        let kz = if a.x > a.y {
            if a.x > a.z {
                0
            } else {
                2
            }
        } else if a.y > a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        TriRay { o, k: [kx, ky, kz], s: [d[kx] / d[kz], d[ky] / d[kz], 1.0 / d[kz]] }
    }
}

impl Triangle {
    pub fn new(a: Vec3A, b: Vec3A, c: Vec3A) -> Triangle {
        Triangle { v: [a, b, c] }
    }

    /// Unnormalised geometric normal (v1−v0)×(v2−v0); its length is twice the area.
    pub fn normal_raw(&self) -> Vec3A {
        (self.v[1] - self.v[0]).cross(self.v[2] - self.v[0])
    }

    pub fn area(&self) -> f32 {
        0.5 * self.normal_raw().length()
    }

    pub fn bounds(&self) -> Aabb {
        Aabb::from_points(&self.v)
    }

    /// Point at barycentrics (b1, b2) of the second and third vertex.
    pub fn point(&self, b1: f32, b2: f32) -> Vec3A {
        self.v[0] * (1.0 - b1 - b2) + self.v[1] * b1 + self.v[2] * b2
    }

    /// Closest hit in (tmin, tmax): `(t, b1, b2)`.
    #[inline]
    pub fn intersect(&self, r: &TriRay, tmin: f32, tmax: f32) -> Option<(f32, f32, f32)> {
        let [kx, ky, kz] = r.k;
        let [sx, sy, sz] = r.s;
        let a = self.v[0] - r.o;
        let b = self.v[1] - r.o;
        let c = self.v[2] - r.o;
        let ax = a[kx] - sx * a[kz];
        let ay = a[ky] - sy * a[kz];
        let bx = b[kx] - sx * b[kz];
        let by = b[ky] - sy * b[kz];
        let cx = c[kx] - sx * c[kz];
        let cy = c[ky] - sy * c[kz];
        let mut u = cx * by - cy * bx;
        let mut v = ax * cy - ay * cx;
        let mut w = bx * ay - by * ax;
        if u == 0.0 || v == 0.0 || w == 0.0 {
            // On an edge in single precision: decide in double, as the paper prescribes.
            u = (cx as f64 * by as f64 - cy as f64 * bx as f64) as f32;
            v = (ax as f64 * cy as f64 - ay as f64 * cx as f64) as f32;
            w = (bx as f64 * ay as f64 - by as f64 * ax as f64) as f32;
        }
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 {
            return None;
        }
        let az = sz * a[kz];
        let bz = sz * b[kz];
        let cz = sz * c[kz];
        let t_scaled = u * az + v * bz + w * cz;
        let inv = 1.0 / det;
        let t = t_scaled * inv;
        if !(t > tmin && t < tmax) {
            return None;
        }
        Some((t, v * inv, w * inv))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn shared_edge_is_watertight() {
        // Two triangles sharing the diagonal of a square; rays aimed exactly at the diagonal.
        let p = [Vec3A::new(0., 0., 0.), Vec3A::new(1., 0., 0.), Vec3A::new(1., 1., 0.), Vec3A::new(0., 1., 0.)];
        let t0 = Triangle::new(p[0], p[1], p[2]);
        let t1 = Triangle::new(p[0], p[2], p[3]);
        let mut rng = Rng::for_stream(1, 0, 0);
        let mut misses = 0;
        for _ in 0..100_000 {
            let s = rng.next_f32();
            let target = Vec3A::new(s, s, 0.0);
            let o = Vec3A::new(rng.next_f32() * 4.0 - 2.0, rng.next_f32() * 4.0 - 2.0, 1.0 + rng.next_f32());
            let d = (target - o).normalize();
            let r = TriRay::new(o, d);
            if t0.intersect(&r, 0.0, f32::INFINITY).is_none() && t1.intersect(&r, 0.0, f32::INFINITY).is_none() {
                misses += 1;
            }
        }
        assert_eq!(misses, 0);
    }

    #[test]
    fn barycentrics_reconstruct_the_hit_point() {
        let tri = Triangle::new(Vec3A::new(-1., 0., 3.), Vec3A::new(2., 0.5, 3.5), Vec3A::new(0., 2., 2.5));
        let mut rng = Rng::for_stream(2, 0, 0);
        for _ in 0..1000 {
            let (b1, b2) = crate::sampling::uniform_triangle(rng.next_f32(), rng.next_f32());
            let target = tri.point(b1, b2);
            let o = Vec3A::new(0.1, 0.2, -1.0);
            let d = (target - o).normalize();
            let (t, u, v) = tri.intersect(&TriRay::new(o, d), 0.0, f32::INFINITY).expect("hit");
            assert!((o + t * d - target).length() < 1e-4);
            assert!((u - b1).abs() < 1e-4 && (v - b2).abs() < 1e-4);
        }
    }
}
