//! Planar convex quadrilaterals and the Lagae–Dutré (2005) ray–quad test, "An efficient
//! ray-quadrilateral intersection test", JGT 10(4).
//!
//! Vertices go around the quad: `V00, V10, V11, V01`. The geometric normal is
//! (V10−V00)×(V01−V00), so a counter-clockwise loop seen from the front faces the viewer.

use super::{Aabb, Triangle};
use glam::{DVec3, Vec3A};

/// Determinants below this fraction of |E01||E03| (unit ray) are rays in the quad's plane;
/// relative, so the test behaves the same for a quad of size 1e-4 as for one of size 1e5.
const PARALLEL_EPS: f32 = 1e-7;
/// How far outside its edges (as a fraction of the edge's length, in barycentric units) the
/// test still accepts a hit. Neighbouring quads then overlap by a hair instead of leaving
/// rounding gaps at shared edges: without it 0.3% of rays aimed at the edges of a closed
/// quad mesh escaped (tests/stability.rs). 1e-5 of a 1 m quad is 10 µm.
const EDGE_EPS: f32 = 1e-5;
/// Tolerance on α11, β11 = 1 (the quad is a parallelogram along that axis).
const BILINEAR_EPS: f32 = 1e-6;
/// A quad whose vertices deviate from their best plane by more than this fraction of its
/// longest diagonal is not planar. Float rounding of real data is ~1e-7; the measured Cornell
/// red wall (3.2 mm over 780 mm) is 4e-3.
pub const PLANARITY_TOL: f64 = 1e-5;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quad {
    pub v00: Vec3A,
    pub v10: Vec3A,
    pub v11: Vec3A,
    pub v01: Vec3A,
    /// Coordinates of V11 in the frame (V00; E01, E03): V11 = V00 + α11·E01 + β11·E03.
    alpha11: f32,
    beta11: f32,
    /// Precomputed for the lane test, as plain scalars so a loop over ray lanes vectorises:
    /// the corners and edges of both triangles, the parallel thresholds, and the bounds
    /// max(1, α11), max(1, β11) of a convex quad's (α, β).
    pre: LanePre,
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct LanePre {
    a00: [f32; 3],
    e01: [f32; 3],
    e03: [f32; 3],
    a11: [f32; 3],
    e23: [f32; 3],
    e21: [f32; 3],
    eps1: f32,
    eps2: f32,
    alpha_max: f32,
    beta_max: f32,
    /// The plane as unit normal and offset (n·x = plane_c), and the largest vertex
    /// |x| + |y| + |z|: the single-ray test's side-of-plane rejection.
    plane_n: [f32; 3],
    plane_c: f32,
    extent: f32,
}

/// The side-of-plane rejection's margin, in units of ε·(|o|₁ + the quad's largest |v|₁):
/// above the rounding of the plane distances (≤ 3ε of the same sum), below the offset that
/// lifts a ray's origin off its surface (≥ 128ε of its coordinates, `offset_origin`), which
/// this rejection exists to catch cheaply.
const PLANE_MARGIN: f32 = 8.0 * f32::EPSILON;

#[inline(always)]
fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline(always)]
fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// What a four-vertex polygon is, as the scene loader must know before it keeps it as a quad.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum QuadClass {
    /// Planar and strictly convex: stays a quad.
    Convex,
    /// Off its plane by `deviation` (fraction of the diagonal): split into two triangles.
    NonPlanar { deviation: f64 },
    /// Planar but with a reflex vertex at `reflex` (0..4): split through that vertex.
    Concave { reflex: usize },
    /// Zero (or numerically zero) area, or a non-finite coordinate.
    Degenerate,
}

fn dv(v: Vec3A) -> DVec3 {
    DVec3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// Classifies a polygon loop `p[0..4]` (in double precision, once, at load time).
pub fn classify(p: [Vec3A; 4]) -> QuadClass {
    if p.iter().any(|v| !v.is_finite()) {
        return QuadClass::Degenerate;
    }
    let q = p.map(dv);
    let n = (q[2] - q[0]).cross(q[3] - q[1]);
    let diag = (q[2] - q[0]).length().max((q[3] - q[1]).length());
    // |n| is twice the (projected) area; compare against the diagonal squared so the test is
    // independent of the quad's scale.
    if diag == 0.0 || n.length() <= 1e-10 * diag * diag {
        return QuadClass::Degenerate;
    }
    let nn = n.normalize();
    let c = (q[0] + q[1] + q[2] + q[3]) * 0.25;
    let deviation = q.iter().map(|v| (*v - c).dot(nn).abs()).fold(0.0, f64::max) / diag;
    if deviation > PLANARITY_TOL {
        return QuadClass::NonPlanar { deviation };
    }
    let mut reflex = None;
    for i in 0..4 {
        let prev = q[(i + 3) % 4];
        let next = q[(i + 1) % 4];
        let turn = (q[i] - prev).cross(next - q[i]).dot(nn);
        // Strict convexity: three collinear vertices make a triangle, not a quad.
        let scale = (q[i] - prev).length() * (next - q[i]).length();
        if turn <= 1e-9 * scale {
            if reflex.is_some() {
                return QuadClass::Degenerate;
            }
            reflex = Some(i);
        }
    }
    match reflex {
        None => QuadClass::Convex,
        Some(r) => QuadClass::Concave { reflex: r },
    }
}

/// Two triangles covering the loop, split along the diagonal through vertex `at`.
pub fn split(p: [Vec3A; 4], at: usize) -> [Triangle; 2] {
    let v = |k: usize| p[(at + k) % 4];
    [Triangle::new(v(0), v(1), v(2)), Triangle::new(v(0), v(2), v(3))]
}

impl Quad {
    /// A quad from a loop that `classify` called `Convex`.
    pub fn new(p: [Vec3A; 4]) -> Quad {
        let [v00, v10, v11, v01] = p.map(dv);
        let e01 = v10 - v00;
        let e03 = v01 - v00;
        let n = e01.cross(e03);
        let w = v11 - v00;
        let nn = n.length_squared();
        let alpha11 = w.cross(e03).dot(n) / nn;
        let beta11 = e01.cross(w).dot(n) / nn;
        let f = |v: Vec3A| v.to_array();
        let (e01, e03, e23, e21) = (p[1] - p[0], p[3] - p[0], p[3] - p[2], p[1] - p[2]);
        let plane_n = (p[2] - p[0]).cross(p[3] - p[1]).normalize();
        let pre = LanePre {
            a00: f(p[0]),
            e01: f(e01),
            e03: f(e03),
            a11: f(p[2]),
            e23: f(e23),
            e21: f(e21),
            eps1: PARALLEL_EPS * e01.length() * e03.length(),
            eps2: PARALLEL_EPS * e23.length() * e21.length(),
            // Loose by 1e-3: only a filter for garbage, the edges themselves are tested exactly.
            alpha_max: (alpha11 as f32).max(1.0) + 1e-3,
            beta_max: (beta11 as f32).max(1.0) + 1e-3,
            plane_n: f(plane_n),
            plane_c: plane_n.dot((p[0] + p[1] + p[2] + p[3]) * 0.25),
            extent: p.iter().map(|v| v.abs().element_sum()).fold(0.0, f32::max),
        };
        Quad { v00: p[0], v10: p[1], v11: p[2], v01: p[3], alpha11: alpha11 as f32, beta11: beta11 as f32, pre }
    }

    pub fn vertices(&self) -> [Vec3A; 4] {
        [self.v00, self.v10, self.v11, self.v01]
    }

    /// Unnormalised normal from the diagonals; its length is twice the area of a planar quad,
    /// and it is well conditioned even when one corner triangle is a sliver.
    pub fn normal_raw(&self) -> Vec3A {
        (self.v11 - self.v00).cross(self.v01 - self.v10)
    }

    pub fn area(&self) -> f32 {
        0.5 * self.normal_raw().length()
    }

    /// Bounds that hold every hit the test accepts: the corners, widened by the EDGE_EPS
    /// overhang (relative to the longest edge) so no accelerator culls a hit on the hair of
    /// overlap at an edge. The overhang lies in the quad's plane, so an axis gets only its
    /// projection: none along the normal of an axis-aligned quad, whose box stays as thin as
    /// a triangle's. A thick box there held every ray leaving the quad (its origin lifted
    /// off by less than the padding), and each cost a callback to reject.
    pub fn bounds(&self) -> Aabb {
        let b = Aabb::from_points(&self.vertices());
        let v = self.vertices();
        let longest = (0..4).map(|i| (v[(i + 1) % 4] - v[i]).length()).fold(0.0, f32::max);
        let n = self.normal_raw().normalize_or_zero();
        // The largest component along axis i of an in-plane unit vector is √(1 − n_i²).
        let reach = (Vec3A::ONE - n * n).max(Vec3A::ZERO).powf(0.5);
        let pad = reach * (2.0 * EDGE_EPS * longest);
        Aabb { min: b.min - pad, max: b.max + pad }
    }

    /// The two triangles (V00 V10 V11) and (V00 V11 V01) used for uniform area sampling.
    pub fn triangles(&self) -> [Triangle; 2] {
        split(self.vertices(), 0)
    }

    /// Closest hit in (tmin, tmax) as `(t, u, v)`, with (u, v) the bilinear coordinates.
    /// Two-sided; `d` should be unit length (the parallel test is relative to it).
    #[inline]
    pub fn intersect(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> Option<(f32, f32, f32)> {
        let (hit, t, alpha, beta) = self.intersect_lane::<true>(o.to_array(), d.to_array(), tmin, tmax);
        hit.then(|| {
            let (u, v) = self.bilinear(alpha, beta);
            (t, u, v)
        })
    }

    /// The Lagae–Dutré test for one ray lane. With `EARLY = false` it has no branches on the
    /// ray: both triangles are evaluated and the answer is a mask, so a loop of it over
    /// structure-of-arrays lanes (Embree's packet callbacks) vectorises. With `EARLY = true`
    /// (single rays) it returns as soon as a test rejects or the first triangle holds the
    /// hit; the arithmetic is the same, so both give the same bits where they hit. Returns (hit, t, α, β): the
    /// barycentrics of the first triangle, which `bilinear` turns into (u, v) for the lanes
    /// that hit (most tests miss, so the square root is left out of the common path).
    /// Meaningless where hit is false.
    #[inline(always)]
    pub fn intersect_lane<const EARLY: bool>(
        &self,
        o: [f32; 3],
        d: [f32; 3],
        tmin: f32,
        tmax: f32,
    ) -> (bool, f32, f32, f32) {
        if EARLY {
            return self.intersect_early(o, d, tmin, tmax);
        }
        let q = &self.pre;
        let (det, alpha, beta, t1) = self.first_triangle(o, d);
        let second = alpha + beta > 1.0;
        // A convex quad lies inside α ≤ max(1, α11), β ≤ max(1, β11): this rejects the garbage
        // that nearly parallel rays produce in the second triangle's rounding.
        let first_ok = (det.abs() > q.eps1)
            & (alpha >= -EDGE_EPS)
            & (beta >= -EDGE_EPS)
            & (alpha <= q.alpha_max)
            & (beta <= q.beta_max);
        let (second_ok, t2) = self.past_diagonal(o, d);
        // t from the triangle that holds the hit: the published test takes it from the first,
        // which is badly conditioned when V00 V10 V01 is a sliver (DESIGN §7).
        let t = if second { t2 } else { t1 };
        let hit = first_ok & (!second | second_ok) & (t > tmin) & (t < tmax);
        (hit, t, alpha, beta)
    }

    /// Step 1: the triangle V00 V10 V01 (Möller–Trumbore): its determinant, the hit's
    /// barycentrics (α, β) and t. A zero determinant makes the quotients NaN or infinite, and
    /// every comparison on them false.
    #[inline(always)]
    fn first_triangle(&self, o: [f32; 3], d: [f32; 3]) -> (f32, f32, f32, f32) {
        let q = &self.pre;
        let p = cross(d, q.e03);
        let det = dot(q.e01, p);
        let inv = 1.0 / det;
        let tv = sub(o, q.a00);
        let qv = cross(tv, q.e01);
        (det, dot(tv, p) * inv, dot(d, qv) * inv, dot(q.e03, qv) * inv)
    }

    /// Step 2: past the diagonal the hit must lie in the triangle V11 V01 V10; whether it
    /// does, and its t.
    #[inline(always)]
    fn past_diagonal(&self, o: [f32; 3], d: [f32; 3]) -> (bool, f32) {
        let q = &self.pre;
        let p2 = cross(d, q.e21);
        let det2 = dot(q.e23, p2);
        let inv2 = 1.0 / det2;
        let t2v = sub(o, q.a11);
        let a2 = dot(t2v, p2) * inv2;
        let q2 = cross(t2v, q.e23);
        let b2 = dot(d, q2) * inv2;
        let t2 = dot(q.e21, q2) * inv2;
        ((det2.abs() > q.eps2) & (a2 >= -EDGE_EPS) & (b2 >= -EDGE_EPS), t2)
    }

    /// `intersect_lane` for single rays: the same arithmetic and comparisons, so the same
    /// bits, but each rejection returns at once (most calls are rays through the quad's box
    /// that miss it). Written with the second triangle out of line: inlined, LLVM turned the
    /// early return into a select and ran both triangles on every call (~250 instructions a
    /// call under callgrind, against ~90 now).
    #[inline(always)]
    fn intersect_early(&self, o: [f32; 3], d: [f32; 3], tmin: f32, tmax: f32) -> (bool, f32, f32, f32) {
        const MISS: (bool, f32, f32, f32) = (false, 0.0, 0.0, 0.0);
        let q = &self.pre;
        // Most single rays that reach this test start on a surface (a bounce leaving its own
        // quad) or end just short of one (a shadow ray to a point lifted off the light): the
        // whole segment lies on one side of the plane, which two dot products show.
        let s0 = dot(q.plane_n, o) - q.plane_c;
        let ds = dot(q.plane_n, d);
        let side = if s0 < 0.0 { -1.0 } else { 1.0 };
        let m = PLANE_MARGIN * (o[0].abs() + o[1].abs() + o[2].abs() + q.extent);
        let starts_off = side * (s0 + tmin * ds) > m + PLANE_MARGIN * tmin;
        let stays_off = if tmax == f32::INFINITY {
            side * ds > PLANE_MARGIN
        } else {
            side * (s0 + tmax * ds) > m + PLANE_MARGIN * tmax
        };
        if starts_off && stays_off {
            return MISS;
        }
        self.lagae_dutre_early(o, d, tmin, tmax)
    }

    /// The rest of `intersect_early`, out of line so the cheap rejection above runs first
    /// (inlined, LLVM computed this part before it).
    #[inline(never)]
    fn lagae_dutre_early(&self, o: [f32; 3], d: [f32; 3], tmin: f32, tmax: f32) -> (bool, f32, f32, f32) {
        const MISS: (bool, f32, f32, f32) = (false, 0.0, 0.0, 0.0);
        let q = &self.pre;
        let (det, alpha, beta, t1) = self.first_triangle(o, d);
        let inside = (det.abs() > q.eps1)
            & (alpha >= -EDGE_EPS)
            & (alpha <= q.alpha_max)
            & (beta >= -EDGE_EPS)
            & (beta <= q.beta_max);
        if !inside {
            return MISS;
        }
        if alpha + beta <= 1.0 {
            return ((t1 > tmin) & (t1 < tmax), t1, alpha, beta);
        }
        let (second_ok, t2) = self.past_diagonal_outlined(o, d);
        (second_ok & (t2 > tmin) & (t2 < tmax), t2, alpha, beta)
    }

    #[inline(never)]
    fn past_diagonal_outlined(&self, o: [f32; 3], d: [f32; 3]) -> (bool, f32) {
        self.past_diagonal(o, d)
    }

    /// Bilinear coordinates from the barycentrics (α, β) of the first triangle (paper, §3.3).
    #[inline]
    pub fn bilinear(&self, alpha: f32, beta: f32) -> (f32, f32) {
        let (a11, b11) = (self.alpha11 - 1.0, self.beta11 - 1.0);
        if a11.abs() < BILINEAR_EPS {
            let u = alpha;
            let v = if b11.abs() < BILINEAR_EPS { beta } else { beta / (u * b11 + 1.0) };
            (u, v)
        } else if b11.abs() < BILINEAR_EPS {
            let v = beta;
            (alpha / (v * a11 + 1.0), v)
        } else {
            let a = -b11;
            let b = alpha * b11 - beta * a11 - 1.0;
            let c = alpha;
            let disc = (b * b - 4.0 * a * c).max(0.0);
            let qq = -0.5 * (b + b.signum() * disc.sqrt());
            let u0 = qq / a;
            let u = if (0.0..=1.0).contains(&u0) { u0 } else { c / qq };
            (u, beta / (u * b11 + 1.0))
        }
    }

    /// Bilinear interpolation of the corners at (u, v).
    pub fn point(&self, u: f32, v: f32) -> Vec3A {
        (1.0 - u) * (1.0 - v) * self.v00 + u * (1.0 - v) * self.v10 + u * v * self.v11 + (1.0 - u) * v * self.v01
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// Brute-force reference in f64: intersect the plane, then test the point against each
    /// edge. Returns (t, distance from the nearest edge relative to the quad's size).
    fn reference(p: [Vec3A; 4], o: Vec3A, d: Vec3A) -> Option<(f64, f64)> {
        let q = p.map(dv);
        let (o, d) = (dv(o), dv(d));
        let n = (q[2] - q[0]).cross(q[3] - q[1]).normalize();
        let dn = d.dot(n);
        if dn == 0.0 {
            return None;
        }
        let t = (q[0] - o).dot(n) / dn;
        if t <= 0.0 {
            return None;
        }
        let x = o + t * d;
        let size = (q[2] - q[0]).length();
        let mut margin = f64::INFINITY;
        for i in 0..4 {
            let e = q[(i + 1) % 4] - q[i];
            let s = e.cross(x - q[i]).dot(n) / e.length();
            if s < 0.0 {
                // Outside: the (negative) margin is how far beyond this edge the point lies.
                return Some((t, s / size));
            }
            margin = margin.min(s / size);
        }
        Some((t, margin))
    }

    fn shapes() -> Vec<(&'static str, [Vec3A; 4])> {
        let v = Vec3A::new;
        vec![
            ("square", [v(0., 0., 0.), v(1., 0., 0.), v(1., 1., 0.), v(0., 1., 0.)]),
            ("parallelogram", [v(0., 0., 0.), v(2., 0., 0.5), v(2.7, 1., 1.5), v(0.7, 1., 1.)]),
            ("trapezium", [v(-1., 0., 2.), v(1., 0., 2.), v(0.4, 1., 2.), v(-0.4, 1., 2.)]),
            ("general convex", [v(0., 0., 0.), v(3., 0.2, 0.), v(2.5, 2.0, 0.), v(-0.3, 1.1, 0.)]),
            // V00 nearly on the diagonal V10–V01: the first triangle is a sliver.
            ("near-sliver", [v(0.495, 0.495, 0.), v(1., 0., 0.), v(1., 1., 0.), v(0., 1., 0.)]),
        ]
    }

    /// Rays from random origins toward random points of the quad's bounding region: hits,
    /// misses, and rays that pass near edges, compared with the brute-force reference.
    #[test]
    fn lagae_dutre_matches_brute_force() {
        let mut rng = Rng::for_stream(11, 0, 0);
        for (name, p) in shapes() {
            assert_eq!(classify(p), QuadClass::Convex, "{name}");
            let quad = Quad::new(p);
            let b = quad.bounds();
            let centre = b.centroid();
            let size = b.extent().length();
            let (mut hits, mut checked) = (0, 0);
            for _ in 0..100_000 {
                let dir = crate::sampling::cosine_hemisphere(rng.next_f32(), rng.next_f32());
                let side = if rng.next_f32() < 0.5 { 1.0 } else { -1.0 };
                let n = quad.normal_raw().normalize();
                let frame = crate::sampling::Frame::new(n * side);
                let o = centre + frame.to_world(dir) * size * 2.0;
                let target = b.min + (b.max - b.min) * Vec3A::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
                let target = target * 1.4 - centre * 0.4;
                let d = (target - o).normalize();
                let got = quad.intersect(o, d, 0.0, f32::INFINITY);
                match reference(p, o, d) {
                    // Within 1e-4 of an edge the answer is rounding and EDGE_EPS (hits up to 1e-5
                    // of an edge length outside count); everywhere else it must agree.
                    Some((_, m)) if m.abs() < 1e-4 => continue,
                    Some((t, m)) if m > 0.0 => {
                        let (tq, u, v) = got.unwrap_or_else(|| panic!("{name}: missed a hit (margin {m})"));
                        assert!(((tq as f64 - t) / t).abs() < 1e-5, "{name}: t {tq} vs {t}");
                        let x = o + tq * d;
                        assert!((quad.point(u, v) - x).length() < 1e-3 * size, "{name}: (u,v) = ({u},{v})");
                        hits += 1;
                    }
                    _ => assert!(got.is_none(), "{name}: hit outside the quad"),
                }
                checked += 1;
            }
            assert!(checked > 90_000 && hits > 10_000, "{name}: {checked} checked, {hits} hits");
        }
    }

    /// The single-ray form (early exits) and the packet form (branch-free) must agree on
    /// every ray, including near edges, near the diagonal and with a limited t range:
    /// Embree gives either form the same ray depending on how it is traced.
    #[test]
    fn early_exit_and_branch_free_forms_agree_bit_for_bit() {
        let mut rng = Rng::for_stream(13, 0, 0);
        for (name, p) in shapes() {
            let quad = Quad::new(p);
            let b = quad.bounds();
            let (centre, size) = (b.centroid(), b.extent().length());
            let mut hits = 0;
            for i in 0..200_000 {
                let o = centre + (Vec3A::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5) * 4.0 * size;
                let target = b.min + (b.max - b.min) * Vec3A::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
                // A quarter of the rays aim at the diagonal V10–V01, where the forms switch triangles.
                let target =
                    if i % 4 == 0 { quad.v10.lerp(quad.v01, rng.next_f32()) } else { target * 1.2 - centre * 0.2 };
                let d = (target - o).normalize();
                let tmax = if i % 3 == 0 { (target - o).length() * rng.next_f32() * 2.0 } else { f32::INFINITY };
                let (o, d) = (o.to_array(), d.to_array());
                let early = quad.intersect_lane::<true>(o, d, 0.0, tmax);
                let free = quad.intersect_lane::<false>(o, d, 0.0, tmax);
                assert_eq!(early.0, free.0, "{name}: ray {i} hit/miss differs");
                if early.0 {
                    let bits = |r: (bool, f32, f32, f32)| (r.1.to_bits(), r.2.to_bits(), r.3.to_bits());
                    assert_eq!(bits(early), bits(free), "{name}: ray {i}");
                    hits += 1;
                }
            }
            assert!(hits > 20_000, "{name}: only {hits} hits");
        }
    }

    /// Rays on the plane's doorstep, where the single-ray form's side-of-plane rejection
    /// acts: bounces leaving the quad from offset origins and shadow rays ending at points
    /// lifted off it (both must miss), and rays starting 1e-5..1e-3 of the quad's size in
    /// front of it aimed at it (which must hit): the early form agrees with the branch-free
    /// one on each, in both directions of approach and at grazing angles.
    #[test]
    fn side_of_plane_rejection_never_changes_an_answer() {
        let mut rng = Rng::for_stream(14, 0, 0);
        for (name, p) in shapes() {
            for scale in [1e-3f32, 1.0, 600.0, 1e5] {
                let quad = Quad::new(p.map(|v| v * scale));
                let n = quad.normal_raw().normalize();
                let prim_scale = quad.vertices().iter().map(|v| v.abs().max_element()).fold(0.0, f32::max);
                let (mut leaving, mut arriving, mut near_hits) = (0, 0, 0);
                for i in 0..30_000 {
                    let (a, b) = (rng.next_f32(), rng.next_f32());
                    let x = quad.point(a, b);
                    let side = if i % 2 == 0 { 1.0 } else { -1.0 };
                    let frame = crate::sampling::Frame::new(n * side);
                    // Every fourth direction within ~0.1° of the plane.
                    let (u, v) =
                        (rng.next_f32(), if i % 4 == 0 { rng.next_f32() * 1e-6 + 0.999_999 } else { rng.next_f32() });
                    let w = frame.to_world(crate::sampling::cosine_hemisphere(u, 1.0 - v));
                    let agree = |o: Vec3A, d: Vec3A, tmax: f32| {
                        let (o, d) = (o.to_array(), d.to_array());
                        let (e, f) = (
                            quad.intersect_lane::<true>(o, d, 0.0, tmax),
                            quad.intersect_lane::<false>(o, d, 0.0, tmax),
                        );
                        assert_eq!(e.0, f.0, "{name} at {scale}: ray {i} from {o:?} along {d:?} to {tmax}");
                        e.0
                    };
                    // Leaving: must miss its own quad.
                    let o = crate::geometry::offset_origin(x, n * side, prim_scale);
                    leaving += !agree(o, w, f32::INFINITY) as u32;
                    // Arriving: a shadow ray from far off to the lifted point stops short.
                    let from = x + w * scale * (0.5 + rng.next_f32());
                    let to = o - from;
                    arriving += !agree(from, to / to.length(), to.length()) as u32;
                    // On the plane itself, unlifted: rounding alone decides, and both forms
                    // must decide alike (the margin keeps the rejection out of it).
                    agree(x, w, f32::INFINITY);
                    agree(x, -w, f32::INFINITY);
                    // Just in front, aimed in: hits (away from the edges), also when the ray
                    // ends just past the plane.
                    if (0.01..0.99).contains(&a) && (0.01..0.99).contains(&b) {
                        let gap = scale * 10f32.powf(-3.0 - 2.0 * rng.next_f32());
                        let o = x + n * side * gap;
                        let hit = agree(o, -w, f32::INFINITY);
                        let short = agree(o, -w, 2.0 * gap / n.dot(w).abs());
                        assert_eq!(short, hit, "{name} at {scale}: ray {i} ending just past the plane");
                        near_hits += hit as u32;
                    }
                }
                assert!(
                    leaving > 29_900 && arriving > 29_900,
                    "{name} at {scale}: {leaving} and {arriving} of 30000 missed"
                );
                assert!(near_hits > 20_000, "{name} at {scale}: {near_hits} near hits");
            }
        }
    }

    /// The box holds every hit the test accepts, the overhang past the edges included, and
    /// is no thicker than the quad along an axis-aligned quad's normal (so the box of a wall
    /// does not hold the lifted origins of rays leaving it).
    #[test]
    fn bounds_hold_every_accepted_hit_and_stay_thin_across_the_plane() {
        let mut rng = Rng::for_stream(15, 0, 0);
        let tilted = Quad::new(shapes()[1].1).bounds();
        for (name, p) in shapes() {
            let quad = Quad::new(p);
            let b = quad.bounds();
            let n = quad.normal_raw().normalize();
            let mut hits = 0;
            for i in 0..100_000 {
                // Every other ray aims within 2e-5 outside an edge, where only the overhang
                // accepts.
                let (mut u, v) = (rng.next_f32(), rng.next_f32());
                if i % 4 < 2 {
                    u = if i % 4 == 0 { -2e-5 * rng.next_f32() } else { 1.0 + 2e-5 * rng.next_f32() };
                }
                let target = quad.point(u, v);
                let side = if i % 2 == 0 { 1.0 } else { -1.0 };
                let w = crate::sampling::Frame::new(n * side)
                    .to_world(crate::sampling::cosine_hemisphere(rng.next_f32(), rng.next_f32()));
                let o = target + w * 3.0;
                let d = (target - o).normalize();
                if quad.intersect(o, d, 0.0, f32::INFINITY).is_some() {
                    // Where the ray meets the plane, exactly (in f64): an accelerator tests the
                    // ray against the box, so that point must lie in it.
                    let q = p.map(dv);
                    let nn = (q[2] - q[0]).cross(q[3] - q[1]);
                    let (o, d) = (dv(o), dv(d));
                    let x = o + d * ((q[0] - o).dot(nn) / d.dot(nn));
                    let (lo, hi) = (dv(b.min) - 1e-12, dv(b.max) + 1e-12);
                    assert!(x.cmpge(lo).all() && x.cmple(hi).all(), "{name}: hit {x} outside {b:?}");
                    hits += 1;
                }
            }
            assert!(hits > 60_000, "{name}: {hits} hits");
            if name != "parallelogram" {
                // The others lie in z = const.
                assert_eq!(b.min.z, b.max.z, "{name}: {b:?} is thick across its plane");
            }
        }
        assert!(tilted.max.z - tilted.min.z > 1.0, "a tilted quad's box spans its extent");
    }

    #[test]
    fn lagae_dutre_is_scale_invariant() {
        // The same rays against the same quads scaled to 1e-4 and 1e5 (and 1e3 moved by 1e5):
        // hit/miss must not change away from edges, and t must scale with the quad.
        let mut rng = Rng::for_stream(12, 0, 0);
        for (name, p) in shapes() {
            let unit = Quad::new(p);
            for (scale, shift) in [(1e-4f32, 0.0f32), (1e5, 0.0), (1e3, 1e5)] {
                let q = Quad::new(p.map(|v| v * scale + Vec3A::splat(shift)));
                let mut hits = 0;
                for _ in 0..20_000 {
                    let o = Vec3A::new(rng.next_f32() - 0.5, rng.next_f32() - 0.5, 2.0) * 3.0;
                    let target = Vec3A::new(rng.next_f32() * 3.0 - 0.5, rng.next_f32() * 2.5 - 0.5, 0.0);
                    let d = (target - o).normalize();
                    let Some(want) = reference(p, o, d) else { continue };
                    if want.1.abs() < 1e-4 {
                        continue; // within 1e-4 of an edge: rounding decides
                    }
                    let got = q.intersect(o * scale + Vec3A::splat(shift), d, 0.0, f32::INFINITY);
                    assert_eq!(got.is_some(), want.1 > 0.0, "{name} at scale {scale}, shift {shift}");
                    if let (Some((t, _, _)), Some((t1, _, _))) = (got, unit.intersect(o, d, 0.0, f32::INFINITY)) {
                        assert!((t / scale - t1).abs() < 1e-3 * t1, "{name}: t {t} at scale {scale} vs {t1}");
                        hits += 1;
                    }
                }
                assert!(hits > 1000, "{name}: {hits}");
            }
        }
    }

    #[test]
    fn rays_at_vertices_and_edges_hit_or_miss_consistently() {
        // A ray aimed at a point just inside an edge or vertex hits; just outside misses.
        for (name, p) in shapes() {
            let quad = Quad::new(p);
            let n = quad.normal_raw().normalize();
            let c = (p[0] + p[1] + p[2] + p[3]) * 0.25;
            for i in 0..4 {
                let a = p[i];
                let b = p[(i + 1) % 4];
                for s in [0.0f32, 0.25, 0.5, 0.999] {
                    let on_edge = a + (b - a) * s;
                    for (shrink, expect) in [(1e-3f32, true), (-1e-3, false)] {
                        let target = on_edge + (c - on_edge) * shrink;
                        let o = target + n * 3.0 + (c - on_edge) * 0.5;
                        let d = (target - o).normalize();
                        let got = quad.intersect(o, d, 0.0, f32::INFINITY);
                        assert_eq!(got.is_some(), expect, "{name}: edge {i} at {s}, shrink {shrink}");
                    }
                }
            }
        }
    }

    #[test]
    fn grazing_rays_do_not_produce_garbage() {
        let quad = Quad::new(shapes()[3].1);
        // In-plane and nearly in-plane rays: either a miss or a finite hit on the quad.
        for k in 0..2000 {
            let eps = 10f32.powi(-(k % 8)) * if k % 2 == 0 { 1.0 } else { -1.0 };
            let o = Vec3A::new(-1.0, 0.5, eps);
            let d = Vec3A::new(1.0, 0.01 * (k as f32 / 2000.0), -eps * 0.5).normalize();
            if let Some((t, u, v)) = quad.intersect(o, d, 0.0, f32::INFINITY) {
                assert!(t.is_finite() && u.is_finite() && v.is_finite());
                assert!((o + t * d).z.abs() < 1e-3);
            }
        }
        let o = Vec3A::new(-1.0, 0.5, 0.0);
        assert!(quad.intersect(o, Vec3A::X, 0.0, f32::INFINITY).is_none(), "ray in the plane");
    }

    #[test]
    fn classify_finds_nonplanar_concave_and_degenerate() {
        let v = Vec3A::new;
        let sq = [v(0., 0., 0.), v(1., 0., 0.), v(1., 1., 0.), v(0., 1., 0.)];
        assert_eq!(classify(sq), QuadClass::Convex);
        let mut bent = sq;
        bent[2].z = 0.01;
        assert!(matches!(classify(bent), QuadClass::NonPlanar { .. }));
        let dart = [v(0., 0., 0.), v(2., 0., 0.), v(0.5, 0.5, 0.), v(0., 2., 0.)];
        assert_eq!(classify(dart), QuadClass::Concave { reflex: 2 });
        let flat = [v(0., 0., 0.), v(1., 0., 0.), v(2., 0., 0.), v(3., 0., 0.)];
        assert_eq!(classify(flat), QuadClass::Degenerate);
        let tiny = sq.map(|p| p * 1e-4);
        assert_eq!(classify(tiny), QuadClass::Convex, "classification is scale-invariant");
        let nan = [v(f32::NAN, 0., 0.), v(1., 0., 0.), v(1., 1., 0.), v(0., 1., 0.)];
        assert_eq!(classify(nan), QuadClass::Degenerate);
    }

    #[test]
    fn concave_split_covers_the_polygon() {
        let v = Vec3A::new;
        let dart = [v(0., 0., 0.), v(2., 0., 0.), v(0.5, 0.5, 0.), v(0., 2., 0.)];
        let tris = split(dart, 2);
        let area: f32 = tris.iter().map(|t| t.area()).sum();
        // Shoelace area of the dart.
        let shoelace =
            0.5 * (0..4).map(|i| dart[i].x * dart[(i + 1) % 4].y - dart[(i + 1) % 4].x * dart[i].y).sum::<f32>();
        assert!((area - shoelace.abs()).abs() < 1e-5);
    }
}
