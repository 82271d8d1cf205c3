//! Small scenes without a tree: every primitive tested against 16 rays at once.
//!
//! A Cornell box is 18 quads, and Embree's tree sends a bounce ray to about one of them, but
//! getting there costs it 60–100 ns a ray on Mitsuba's box; testing all 18 planes against 16
//! rays in vector registers costs about 16 (docs/performance.md, "A flat backend for small
//! scenes"). So a scene of at most `MAX_RECORDS` flat pieces may be traced here.
//!
//! Each primitive is one or two records: a parallelogram (a quad whose V11 is V10 + V01 − V00
//! to `PARALLELOGRAM_TOL`, as a box's faces are) or a triangle (a mesh triangle, or half of
//! any other convex quad). A record is its plane (unit normal n through the corner c = V00)
//! and the dual basis (a, b) of its edges e1 = V10 − V00, e2 = V01 − V00 in that plane. The
//! test goes plane first: t = n·(c − o)/(n·d), q = o + t·d − c, (u, v) = (a·q, b·q), inside
//! where u, v ∈ [−ε, 1 + ε], and u + v ≤ 1 + ε for a triangle. For a parallelogram (u, v)
//! are Lagae–Dutré's bilinear coordinates, for a triangle its barycentrics; ε is the quads'
//! `EDGE_EPS`, so that neighbours overlap by a hair at a shared edge instead of leaving a
//! rounding gap. One ray and sixteen lanes run the same operations, so they give the same
//! bits, whatever instructions the lanes compile to.

use crate::accel::Intersector;
use crate::geometry::{Hit, Quad, Ray};
use crate::scene::Scene;
use glam::DVec3;

/// The most records a scene may have for this backend to take it. Bounce rays in closed cubes
/// cost it about as much as Embree's tree at ~100 records, 1.3–1.6× less at 54
/// (docs/performance.md, "A flat backend for small scenes").
pub const MAX_RECORDS: usize = 64;

/// Rays tested together: one AVX-512 register of f32, two AVX2 ones.
const LANES: usize = 16;

/// How far V11 may be from V10 + V01 − V00, as a fraction of the longer diagonal, for a quad
/// to be a parallelogram record: far below `EDGE_EPS`, so the region tested is the quad's.
const PARALLELOGRAM_TOL: f64 = 1e-7;

/// Lagae–Dutré's edge margin (`geometry::quad`), in units of the edges.
const EDGE_EPS: f32 = 1e-5;

/// One flat piece: its unit normal, corner and dual basis (the module's comment).
#[derive(Clone, Copy, Debug)]
struct Record {
    n: [f32; 3],
    c: [f32; 3],
    a: [f32; 3],
    b: [f32; 3],
    /// The bound on u + v: 1 + ε for a triangle, none for a parallelogram.
    sum_max: f32,
}

impl Record {
    /// The record of the piece with corner `c` and edges `e1`, `e2`; `None` where it has no
    /// area (it is never hit).
    fn new(c: DVec3, e1: DVec3, e2: DVec3, triangle: bool) -> Option<Record> {
        let n = e1.cross(e2);
        if !n.is_finite() || n.length() == 0.0 {
            return None;
        }
        let n = n.normalize();
        let a = e2.cross(n) / e2.cross(n).dot(e1);
        let b = n.cross(e1) / n.cross(e1).dot(e2);
        let f = |v: DVec3| v.as_vec3().to_array();
        Some(Record {
            n: f(n),
            c: f(c),
            a: f(a),
            b: f(b),
            sum_max: if triangle { 1.0 + EDGE_EPS } else { f32::INFINITY },
        })
    }

    /// (t, u, v, inside) of the ray o + t·d against the record's plane. The same operations
    /// for one ray as for each lane of a loop over sixteen.
    #[inline(always)]
    fn test(&self, o: [f32; 3], d: [f32; 3]) -> (f32, f32, f32, bool) {
        let (n, c) = (self.n, self.c);
        // From the corner, not the plane's offset: n·(c − o) keeps the digits that n·c − n·o
        // loses to the coordinates' size (1e-3 of t on a ray along the built-in box's wall).
        let w = [c[0] - o[0], c[1] - o[1], c[2] - o[2]];
        let nd = n[0] * d[0] + n[1] * d[1] + n[2] * d[2];
        let t = (n[0] * w[0] + n[1] * w[1] + n[2] * w[2]) / nd;
        let q = [t * d[0] - w[0], t * d[1] - w[1], t * d[2] - w[2]];
        let u = self.a[0] * q[0] + self.a[1] * q[1] + self.a[2] * q[2];
        let v = self.b[0] * q[0] + self.b[1] * q[1] + self.b[2] * q[2];
        // Non-short-circuit `&`: no branches, so a loop of it over lanes vectorises; NaN
        // (a ray in the plane, or a non-finite ray) fails every compare.
        let inside = (u >= -EDGE_EPS)
            & (v >= -EDGE_EPS)
            & (u <= 1.0 + EDGE_EPS)
            & (v <= 1.0 + EDGE_EPS)
            & (u + v <= self.sum_max);
        (t, u, v, inside)
    }
}

/// A list of records and the global primitive index of each.
#[derive(Clone, Debug, Default)]
struct Records {
    recs: Vec<Record>,
    prims: Vec<u32>,
}

impl Records {
    /// The records of primitives `prims` (global indices, quads first) of `scene`.
    fn of(scene: &Scene, prims: impl Iterator<Item = u32>) -> Records {
        let mut out = Records::default();
        for p in prims {
            for (c, c1, c2, tri) in pieces(scene, p) {
                if let Some(rec) = Record::new(c, c1 - c, c2 - c, tri) {
                    out.recs.push(rec);
                    out.prims.push(p);
                }
            }
        }
        out
    }

    /// The closest hit with t in (tmin, tmax) of one ray.
    fn closest(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit> {
        let (o, d) = (ray.o.to_array(), ray.d.to_array());
        let mut best: Option<Hit> = None;
        let mut far = tmax;
        for (r, &prim) in self.recs.iter().zip(&self.prims) {
            let (t, u, v, inside) = r.test(o, d);
            if inside & (t > tmin) & (t < far) {
                far = t;
                best = Some(Hit { t, prim, u, v });
            }
        }
        best
    }

    /// Whether anything lies along one ray with t in (tmin, tmax).
    fn any(&self, ray: &Ray, tmin: f32, tmax: f32) -> bool {
        let (o, d) = (ray.o.to_array(), ray.d.to_array());
        self.recs.iter().any(|r| {
            let (t, _, _, inside) = r.test(o, d);
            inside & (t > tmin) & (t < tmax)
        })
    }
}

/// A quad's or triangle's flat pieces as (corner, corner + e1, corner + e2, triangle): one
/// parallelogram, or triangles. Any other quad is Lagae–Dutré's two triangles (V00 V10 V01)
/// and (V11 V01 V10), with V11 moved onto the first one's plane: their test measures t in
/// that plane (a quad may be off it by `quad::PLANARITY_TOL`), and so do these.
fn pieces(scene: &Scene, prim: u32) -> Vec<(DVec3, DVec3, DVec3, bool)> {
    let d = |v: glam::Vec3A| v.as_dvec3();
    let nq = scene.quads.len();
    match scene.quads.get(prim as usize) {
        Some(q) if is_parallelogram(q) => vec![(d(q.v00), d(q.v10), d(q.v01), false)],
        Some(q) => {
            let [v00, v10, v11, v01] = q.vertices().map(d);
            let n = (v10 - v00).cross(v01 - v00).normalize();
            let v11 = v11 - n * n.dot(v11 - v00);
            vec![(v00, v10, v01, true), (v11, v01, v10, true)]
        }
        None => {
            let t = &scene.triangles[prim as usize - nq];
            vec![(d(t.v[0]), d(t.v[1]), d(t.v[2]), true)]
        }
    }
}

/// Whether V11 = V10 + V01 − V00 to `PARALLELOGRAM_TOL` of the quad's size.
fn is_parallelogram(q: &Quad) -> bool {
    let [v00, v10, v11, v01] = q.vertices().map(|v| v.as_dvec3());
    let size = (v11 - v00).length().max((v01 - v10).length());
    (v11 - (v10 + v01 - v00)).length() <= PARALLELOGRAM_TOL * size
}

/// Whether this CPU runs the lanes in vector registers: x86-64 with AVX2, where the loops'
/// compiled clone runs. Baseline x86-64 (SSE2) has no blend for the loops' selects and runs
/// them lane by lane, slower than Embree's tree (136 against 63 ns a bounce ray); elsewhere
/// it is not measured.
pub fn vectorised() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    return false;
}

/// How many records `scene`'s quads have (`pieces` without building them): what
/// `MAX_RECORDS` bounds for `Flat::quads`.
pub fn quad_record_count(scene: &Scene) -> usize {
    scene.quads.iter().map(|q| if is_parallelogram(q) { 1 } else { 2 }).sum()
}

/// How many records `scene` has, a triangle's one: what `MAX_RECORDS` bounds.
pub fn record_count(scene: &Scene) -> usize {
    quad_record_count(scene) + scene.triangles.len()
}

/// The flat backend: every record tested against every ray, sixteen rays at a time.
pub struct Flat {
    all: Records,
    /// The records of the primitives that can block a shadow ray between surface points
    /// (`occluders::blockers`), for `shadowed` and the batches of such rays.
    shadow: Records,
}

impl Flat {
    /// The backend for `scene`, or an error where it has more than `MAX_RECORDS` records.
    pub fn build(scene: &Scene) -> anyhow::Result<Flat> {
        let n = record_count(scene);
        anyhow::ensure!(
            n <= MAX_RECORDS,
            "the flat backend takes scenes of at most {MAX_RECORDS} flat pieces (a parallelogram is one, any other \
             quad two, a triangle one); this one has {n}: use --backend embree or bvh"
        );
        let all = Records::of(scene, 0..scene.prim_count() as u32);
        let shadow = Records::of(scene, crate::accel::occluders::blockers(scene).into_iter());
        Ok(Flat { all, shadow })
    }

    /// `scene`'s quads alone (at most `MAX_RECORDS` records: the caller checks
    /// `quad_record_count`), for a tree that holds its triangles (the Embree backend's
    /// `QuadMode::Flat`). The shadow records are those of the quads among `blockers`, the
    /// whole scene's (`occluders::blockers`, which the caller has for its own tree too).
    pub fn quads(scene: &Scene, blockers: &[u32]) -> Flat {
        let nq = scene.quads.len() as u32;
        let all = Records::of(scene, 0..nq);
        let shadow = Records::of(scene, blockers.iter().copied().filter(|&p| p < nq));
        Flat { all, shadow }
    }
}

/// Sixteen rays' origins and directions as lanes, one array a coordinate (a short chunk
/// repeats its last ray): six arrays, where three pairs of [[f32; 16]; 3] ran 1.1–1.2× slower.
#[inline(always)]
fn lanes(rays: &[Ray]) -> [[f32; LANES]; 6] {
    let r = |j: usize| &rays[j.min(rays.len() - 1)];
    [
        std::array::from_fn(|j| r(j).o.x),
        std::array::from_fn(|j| r(j).o.y),
        std::array::from_fn(|j| r(j).o.z),
        std::array::from_fn(|j| r(j).d.x),
        std::array::from_fn(|j| r(j).d.y),
        std::array::from_fn(|j| r(j).d.z),
    ]
}

/// `Records::closest` for each of `rays` with t in (0, ∞): compiled again for AVX-512 and for
/// AVX2, chosen at run time, since the lane loops are what vector registers are for (the
/// AVX-512 clone rendered Mitsuba's box 1.155× as fast as the AVX2 one; the same bits, as no
/// clone fuses a multiply and an add).
#[multiversion::multiversion(targets("x86_64+avx512f+avx512vl+avx512bw+avx512dq+avx2", "x86_64+avx2"))]
fn closest_batch(recs: &Records, rays: &[Ray], hits: &mut [Option<Hit>]) {
    for (rs, hs) in rays.chunks(LANES).zip(hits.chunks_mut(LANES)) {
        let [ox, oy, oz, dx, dy, dz] = lanes(rs);
        let mut far = [f32::INFINITY; LANES];
        let mut which = [u32::MAX; LANES];
        let (mut bu, mut bv) = ([0f32; LANES], [0f32; LANES]);
        for (r, &prim) in recs.recs.iter().zip(&recs.prims) {
            for j in 0..LANES {
                let (t, u, v, inside) = r.test([ox[j], oy[j], oz[j]], [dx[j], dy[j], dz[j]]);
                let m = inside & (t > 0.0) & (t < far[j]);
                far[j] = if m { t } else { far[j] };
                which[j] = if m { prim } else { which[j] };
                bu[j] = if m { u } else { bu[j] };
                bv[j] = if m { v } else { bv[j] };
            }
        }
        for (j, h) in hs.iter_mut().enumerate() {
            *h = (which[j] != u32::MAX).then(|| Hit { t: far[j], prim: which[j], u: bu[j], v: bv[j] });
        }
    }
}

/// `Records::any` for each of `rays` with t in (0, `tmax[i]`), as `closest_batch` is compiled.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512vl+avx512bw+avx512dq+avx2", "x86_64+avx2"))]
fn any_batch(recs: &Records, rays: &[Ray], tmax: &[f32], blocked: &mut [bool]) {
    for ((rs, ts), bs) in rays.chunks(LANES).zip(tmax.chunks(LANES)).zip(blocked.chunks_mut(LANES)) {
        let [ox, oy, oz, dx, dy, dz] = lanes(rs);
        let far: [f32; LANES] = std::array::from_fn(|j| ts[j.min(ts.len() - 1)]);
        let mut hit = [false; LANES];
        for r in &recs.recs {
            for j in 0..LANES {
                let (t, _, _, inside) = r.test([ox[j], oy[j], oz[j]], [dx[j], dy[j], dz[j]]);
                hit[j] |= inside & (t > 0.0) & (t < far[j]);
            }
        }
        bs.copy_from_slice(&hit[..bs.len()]);
    }
}

impl Intersector for Flat {
    fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit> {
        self.all.closest(ray, tmin, tmax)
    }

    fn occluded(&self, ray: &Ray, tmin: f32, tmax: f32) -> bool {
        self.all.any(ray, tmin, tmax)
    }

    fn shadowed(&self, ray: &Ray, tmax: f32) -> bool {
        self.shadow.any(ray, 0.0, tmax)
    }

    fn intersect_coherent(&self, rays: &[Ray], hits: &mut [Option<Hit>]) {
        closest_batch(&self.all, rays, hits);
    }

    fn intersect_batch(&self, rays: &[Ray], hits: &mut [Option<Hit>]) {
        closest_batch(&self.all, rays, hits);
    }

    fn occluded_batch(&self, rays: &[Ray], tmax: &[f32], blocked: &mut [bool]) {
        any_batch(&self.shadow, rays, tmax, blocked);
    }

    fn name(&self) -> &'static str {
        "flat"
    }
}
