//! Shading normals: a mesh's vertex normals interpolated over its faces (barycentrically on
//! triangles, bilinearly on quads). The weights come from the hit point itself, not from the
//! backend's (u, v), so every backend and quad mode shades the same point the same way. And
//! the point shadow rays leave from, lifted onto the smooth surface the normals describe
//! (Hanika 2021, "Hacking the shadow terminator"), so the facets do not shadow themselves.

use super::Quad;
use glam::Vec3A;

/// What interpolating one face's normals needs, prepared once per render.
#[derive(Clone, Copy, Debug)]
pub struct SmoothFace {
    /// The corner the coordinates are measured from (V0, or V00 of a quad).
    origin: Vec3A,
    /// Dual basis of the edges (E1, E2) from `origin` (V0V1, V0V2; a quad's V00V10, V00V01):
    /// (x − origin)·du and ·dv are x's coordinates along them.
    du: Vec3A,
    dv: Vec3A,
    /// Unit vertex normals and the corners by corner order (a triangle's fourth is unused).
    normals: [Vec3A; 4],
    corners: [Vec3A; 4],
    quad: bool,
}

/// The dual basis of (e1, e2) in their plane; zeros for a degenerate pair.
fn dual(e1: Vec3A, e2: Vec3A) -> (Vec3A, Vec3A) {
    let (a, b, c) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
    let det = a * c - b * b;
    if det.abs() <= f32::MIN_POSITIVE || !det.is_finite() {
        return (Vec3A::ZERO, Vec3A::ZERO);
    }
    ((c * e1 - b * e2) / det, (a * e2 - b * e1) / det)
}

impl SmoothFace {
    pub fn triangle(v: [Vec3A; 3], normals: [Vec3A; 3]) -> SmoothFace {
        let (du, dv) = dual(v[1] - v[0], v[2] - v[0]);
        let normals = [normals[0], normals[1], normals[2], Vec3A::ZERO];
        SmoothFace { origin: v[0], du, dv, normals, corners: [v[0], v[1], v[2], v[0]], quad: false }
    }

    /// `normals` in the quad's corner order (V00, V10, V11, V01).
    pub fn quad(q: &Quad, normals: [Vec3A; 4]) -> SmoothFace {
        let [v00, v10, _, v01] = q.vertices();
        let (du, dv) = dual(v10 - v00, v01 - v00);
        SmoothFace { origin: v00, du, dv, normals, corners: q.vertices(), quad: true }
    }

    /// The corners' interpolation weights at `x` (clamped into the face: a hit on an edge may
    /// round just outside it).
    #[inline]
    pub fn weights(&self, x: Vec3A, quad: Option<&Quad>) -> [f32; 4] {
        let r = x - self.origin;
        let (a, b) = (r.dot(self.du), r.dot(self.dv));
        match (self.quad, quad) {
            (true, Some(q)) => {
                let (u, v) = q.bilinear(a, b);
                let (u, v) = (u.clamp(0.0, 1.0), v.clamp(0.0, 1.0));
                [(1.0 - u) * (1.0 - v), u * (1.0 - v), u * v, (1.0 - u) * v]
            }
            _ => {
                let (b1, b2) = (a.clamp(0.0, 1.0), b.clamp(0.0, 1.0));
                let s = (b1 + b2).max(1.0);
                let (b1, b2) = (b1 / s, b2 / s);
                [1.0 - b1 - b2, b1, b2, 0.0]
            }
        }
    }

    /// The interpolated normal for `weights`, not normalised (zero where the normals cancel).
    #[inline]
    pub fn normal_raw(&self, w: [f32; 4]) -> Vec3A {
        w[0] * self.normals[0] + w[1] * self.normals[1] + w[2] * self.normals[2] + w[3] * self.normals[3]
    }

    /// `x` lifted onto the smooth surface: each corner's tangent plane, where `x` lies below
    /// it, pushes `x` up along that corner's normal, weighted as the normals are (Hanika's
    /// formula). `side` is ±1: the side of the face the normals are turned to.
    #[inline]
    pub fn lifted(&self, x: Vec3A, w: [f32; 4], side: f32) -> Vec3A {
        let mut p = x;
        for ((n, c), w) in self.normals.iter().zip(&self.corners).zip(w) {
            let n = side * *n;
            p -= w * (x - *c).dot(n).min(0.0) * n;
        }
        p
    }

    /// The unit interpolated normal at `x` on the face (`quad`: the face's Quad, for its
    /// bilinear coordinates); `None` where the normals cancel.
    #[inline]
    pub fn normal(&self, x: Vec3A, quad: Option<&Quad>) -> Option<Vec3A> {
        self.normal_raw(self.weights(x, quad)).try_normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_returns_each_corners_normal_at_the_corner() {
        let v = [Vec3A::ZERO, Vec3A::X, Vec3A::Y];
        let ns = [Vec3A::Z, Vec3A::new(1.0, 0.0, 1.0).normalize(), Vec3A::new(0.0, 1.0, 1.0).normalize()];
        let t = SmoothFace::triangle(v, ns);
        for i in 0..3 {
            assert!((t.normal(v[i], None).unwrap() - ns[i]).length() < 1e-6);
        }
        // The centroid gets the normalised mean.
        let c = t.normal((v[0] + v[1] + v[2]) / 3.0, None).unwrap();
        assert!((c - (ns[0] + ns[1] + ns[2]).normalize()).length() < 1e-6);

        let q =
            Quad::new([Vec3A::ZERO, Vec3A::new(2.0, 0.0, 0.0), Vec3A::new(1.5, 1.0, 0.0), Vec3A::new(0.5, 1.0, 0.0)]);
        let qn = [Vec3A::Z, Vec3A::X, Vec3A::Y, -Vec3A::X].map(|n| (n + Vec3A::Z).normalize());
        let s = SmoothFace::quad(&q, qn);
        for (p, n) in q.vertices().into_iter().zip(qn) {
            assert!((s.normal(p, Some(&q)).unwrap() - n).length() < 1e-5, "{p}");
        }
    }

    #[test]
    fn lifting_moves_points_off_a_curved_face_and_leaves_a_flat_one() {
        // Normals spread outward as on a sphere: the middle of the face lifts above it.
        let v = [Vec3A::ZERO, Vec3A::X, Vec3A::Y];
        let ns = [Vec3A::new(-1.0, -1.0, 2.0), Vec3A::new(1.0, -0.2, 2.0), Vec3A::new(-0.2, 1.0, 2.0)]
            .map(|n| n.normalize());
        let t = SmoothFace::triangle(v, ns);
        let x = Vec3A::new(0.3, 0.3, 0.0);
        let lifted = t.lifted(x, t.weights(x, None), 1.0);
        assert!(lifted.z > 0.0 && (lifted - x).length() < 0.5, "{lifted}");
        // At a corner the point stays where it is; with equal normals it never moves.
        assert_eq!(t.lifted(v[1], t.weights(v[1], None), 1.0), v[1]);
        let flat = SmoothFace::triangle(v, [Vec3A::Z; 3]);
        assert_eq!(flat.lifted(x, flat.weights(x, None), 1.0), x);
    }

    #[test]
    fn equal_vertex_normals_give_that_normal_everywhere() {
        let v = [Vec3A::ZERO, Vec3A::new(3.0, 0.0, 0.0), Vec3A::new(0.0, 2.0, 0.0)];
        let t = SmoothFace::triangle(v, [Vec3A::Z; 3]);
        for (a, b) in [(0.1, 0.1), (0.5, 0.3), (0.0, 1.0), (0.9, 0.05)] {
            let x = v[0] + a * (v[1] - v[0]) + b * (v[2] - v[0]);
            assert!((t.normal(x, None).unwrap() - Vec3A::Z).length() < 1e-6);
        }
    }
}
