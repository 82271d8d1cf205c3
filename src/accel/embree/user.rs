//! radiant's own primitives as ONE Embree user geometry each: quads (always; the Lagae–Dutré
//! test) and, with `--triangles user`, triangles (the watertight Woop test). Primitive i is
//! `PrimSet::prims[i]`, and the callbacks run radiant's test over the ray lanes Embree hands
//! them: N = 1 for rtcIntersect1, 4/8/16 for packets, in structure-of-arrays layout. Nothing
//! in a callback can panic: a panic across the FFI boundary aborts the process.

use super::imp::Device;
use super::sys::*;
use crate::geometry::{Aabb, Quad, TriRay, Triangle};
use glam::Vec3A;
use std::ffi::c_void;

/// A primitive radiant intersects itself inside Embree's traversal.
pub trait UserPrim: Sync {
    fn bounds(&self) -> Aabb;
    fn normal_raw(&self) -> Vec3A;
    /// (hit, t, a, b) for one lane; `EARLY` allows early exits (single rays), else the
    /// branch-free form that vectorises across lanes. (a, b) are meaningless without a hit.
    fn lane<const EARLY: bool>(&self, o: [f32; 3], d: [f32; 3], tmin: f32, tmax: f32) -> (bool, f32, f32, f32);
    /// The hit's (u, v) from the lane's (a, b).
    fn uv(&self, a: f32, b: f32) -> (f32, f32);
}

impl UserPrim for Quad {
    fn bounds(&self) -> Aabb {
        Quad::bounds(self)
    }
    fn normal_raw(&self) -> Vec3A {
        Quad::normal_raw(self)
    }
    #[inline(always)]
    fn lane<const EARLY: bool>(&self, o: [f32; 3], d: [f32; 3], tmin: f32, tmax: f32) -> (bool, f32, f32, f32) {
        self.intersect_lane::<EARLY>(o, d, tmin, tmax)
    }
    fn uv(&self, a: f32, b: f32) -> (f32, f32) {
        self.bilinear(a, b)
    }
}

impl UserPrim for Triangle {
    fn bounds(&self) -> Aabb {
        Triangle::bounds(self)
    }
    fn normal_raw(&self) -> Vec3A {
        Triangle::normal_raw(self)
    }
    #[inline(always)]
    fn lane<const EARLY: bool>(&self, o: [f32; 3], d: [f32; 3], tmin: f32, tmax: f32) -> (bool, f32, f32, f32) {
        // The watertight test decides edges in double precision: it stays scalar per lane.
        match self.intersect(&TriRay::new(o.into(), d.into()), tmin, tmax) {
            Some((t, b1, b2)) => (true, t, b1, b2),
            None => (false, 0.0, 0.0, 0.0),
        }
    }
    fn uv(&self, a: f32, b: f32) -> (f32, f32) {
        (a, b)
    }
}

/// The user data behind a geometry; must outlive the scene (EmbreeAccel owns it, boxed).
pub struct PrimSet<T> {
    pub prims: Vec<T>,
}

/// Fields of RTCRayHitN as 32-bit words: ray field k of lane i at k·N + i, hit field k at
/// 12·N + k·N + i (DESIGN §7).
const ORG: usize = 0;
const TNEAR: usize = 3;
const DIR: usize = 4;
const TFAR: usize = 8;
const NG: usize = 12;
const U: usize = 15;
const V: usize = 16;
const PRIM: usize = 17;
const GEOM: usize = 18;
const INST: usize = 19;
const RAYHIT_WORDS: usize = 20;
const RAY_WORDS: usize = 12;

/// Creates the user geometry for `set`, attaches it to `scene` and returns its ID.
pub fn attach<T: UserPrim>(device: &Device, scene: RTCScene, set: &PrimSet<T>) -> u32 {
    // SAFETY: a live device and scene; the user pointer is the boxed PrimSet, which
    // EmbreeAccel keeps alive (and unmoved) until after rtcReleaseScene.
    unsafe {
        let g = rtcNewGeometry(device_raw(device), RTC_GEOMETRY_TYPE_USER);
        rtcSetGeometryUserPrimitiveCount(g, set.prims.len() as u32);
        rtcSetGeometryUserData(g, set as *const PrimSet<T> as *mut c_void);
        rtcSetGeometryBoundsFunction(g, Some(bounds::<T>), std::ptr::null_mut());
        rtcSetGeometryIntersectFunction(g, Some(intersect::<T>));
        rtcSetGeometryOccludedFunction(g, Some(occluded::<T>));
        rtcCommitGeometry(g);
        let id = rtcAttachGeometry(scene, g);
        rtcReleaseGeometry(g);
        id
    }
}

fn device_raw(d: &Device) -> RTCDevice {
    d.raw_handle()
}

unsafe extern "C" fn bounds<T: UserPrim>(args: *const RTCBoundsFunctionArguments) {
    // SAFETY: Embree passes valid arguments whose user pointer is our PrimSet<T> (set through
    // rtcSetGeometryUserData; the bounds function's own pointer is unused) and a primID below
    // the primitive count we gave.
    let (args, set) = unsafe { (&*args, &*((*args).geometryUserPtr as *const PrimSet<T>)) };
    let Some(q) = set.prims.get(args.primID as usize) else { return };
    let b = q.bounds();
    // Widen by a few ulps of the coordinates: Embree's box test is not conservative for the
    // zero-thickness boxes of axis-aligned quads (a ceiling hit at t = 0.0355 was culled
    // with tfar = 0.0356).
    let pad = glam::Vec3A::splat(b.min.abs().max(b.max.abs()).max_element() * 8.0 * f32::EPSILON);
    let (lo, hi) = (b.min - pad, b.max + pad);
    // SAFETY: bounds_o points to writable RTCBounds for this call.
    let out = unsafe { &mut *args.bounds_o };
    (out.lower_x, out.lower_y, out.lower_z) = (lo.x, lo.y, lo.z);
    (out.upper_x, out.upper_y, out.upper_z) = (hi.x, hi.y, hi.z);
}

/// The lane loop: loads each lane's ray from the SoA words, runs the branch-free test, and
/// writes hits where the lane is valid. Fixed `N` lets LLVM vectorise the first loop.
#[inline(always)]
fn lanes<T: UserPrim, const N: usize>(q: &T, valid: &[i32], words: &mut [u32], ids: [u32; 3], occlusion: bool) {
    let f = |w: &[u32], k: usize, i: usize| f32::from_bits(w[k * N + i]);
    let mut hit = [false; N];
    let (mut t, mut alpha, mut beta) = ([0f32; N], [0f32; N], [0f32; N]);
    for i in 0..N {
        let o = [f(words, ORG, i), f(words, ORG + 1, i), f(words, ORG + 2, i)];
        let d = [f(words, DIR, i), f(words, DIR + 1, i), f(words, DIR + 2, i)];
        // Single rays take the early exits; packets the branch-free form that vectorises.
        let (h, tt, a, b) = if N == 1 {
            q.lane::<true>(o, d, f(words, TNEAR, i), f(words, TFAR, i))
        } else {
            q.lane::<false>(o, d, f(words, TNEAR, i), f(words, TFAR, i))
        };
        hit[i] = h & (valid[i] == -1);
        (t[i], alpha[i], beta[i]) = (tt, a, b);
    }
    let ng = q.normal_raw();
    for i in 0..N {
        if !hit[i] {
            continue;
        }
        if occlusion {
            words[TFAR * N + i] = f32::NEG_INFINITY.to_bits();
            continue;
        }
        let (u, v) = q.uv(alpha[i], beta[i]);
        words[TFAR * N + i] = t[i].to_bits();
        words[NG * N + i] = ng.x.to_bits();
        words[(NG + 1) * N + i] = ng.y.to_bits();
        words[(NG + 2) * N + i] = ng.z.to_bits();
        words[U * N + i] = u.to_bits();
        words[V * N + i] = v.to_bits();
        words[PRIM * N + i] = ids[0];
        words[GEOM * N + i] = ids[1];
        words[INST * N + i] = ids[2];
    }
}

/// One ray (rtcIntersect1, rtcOccluded1: nearly every call of a path tracer), apart from the
/// packet widths: inlined into the dispatch it shared a 1 KB stack frame with the 16-lane
/// loop, and its fields are read through fixed-size arrays, one bounds check a call.
#[inline(never)]
fn single<T: UserPrim>(q: &T, valid: i32, words: &mut [u32], ids: [u32; 3], occlusion: bool) {
    let Some(ray) = words.get(..RAY_WORDS).and_then(|w| <&[u32; RAY_WORDS]>::try_from(w).ok()) else { return };
    let f = |k: usize| f32::from_bits(ray[k]);
    let (o, d) = ([f(ORG), f(ORG + 1), f(ORG + 2)], [f(DIR), f(DIR + 1), f(DIR + 2)]);
    let (hit, t, alpha, beta) = q.lane::<true>(o, d, f(TNEAR), f(TFAR));
    if !hit || valid != -1 {
        return;
    }
    if occlusion {
        words[TFAR] = f32::NEG_INFINITY.to_bits();
        return;
    }
    let Some(w) = words.get_mut(..RAYHIT_WORDS).and_then(|w| <&mut [u32; RAYHIT_WORDS]>::try_from(w).ok()) else {
        return;
    };
    let (u, v) = q.uv(alpha, beta);
    let ng = q.normal_raw();
    w[TFAR] = t.to_bits();
    (w[NG], w[NG + 1], w[NG + 2]) = (ng.x.to_bits(), ng.y.to_bits(), ng.z.to_bits());
    (w[U], w[V]) = (u.to_bits(), v.to_bits());
    (w[PRIM], w[GEOM], w[INST]) = (ids[0], ids[1], ids[2]);
}

/// Dispatches on the lane count Embree uses (1, 4, 8, 16); any other N runs a generic loop.
fn run<T: UserPrim>(q: &T, valid: &[i32], words: &mut [u32], ids: [u32; 3], occlusion: bool) {
    match valid.len() {
        1 => single::<T>(q, valid[0], words, ids, occlusion),
        4 => lanes::<T, 4>(q, valid, words, ids, occlusion),
        8 => lanes::<T, 8>(q, valid, words, ids, occlusion),
        16 => lanes::<T, 16>(q, valid, words, ids, occlusion),
        n => {
            // Generic width: handle one lane at a time through a 1-lane view.
            for i in 0..n {
                let mut one = [0u32; RAYHIT_WORDS];
                let fields = if occlusion { RAY_WORDS } else { RAYHIT_WORDS };
                for k in 0..fields {
                    one[k] = words[k * n + i];
                }
                lanes::<T, 1>(q, &valid[i..i + 1], &mut one[..fields], ids, occlusion);
                for k in 0..fields {
                    words[k * n + i] = one[k];
                }
            }
        }
    }
}

unsafe extern "C" fn intersect<T: UserPrim>(args: *const RTCIntersectFunctionNArguments) {
    // SAFETY: Embree passes valid arguments: `valid` has N entries, `rayhit` is an
    // RTCRayHitN of N lanes (20 words a lane), the user pointer is our PrimSet<T>, and
    // `context` is the one we passed (instID readable).
    let (a, set) = unsafe { (&*args, &*((*args).geometryUserPtr as *const PrimSet<T>)) };
    let n = a.N as usize;
    let Some(q) = set.prims.get(a.primID as usize) else { return };
    // SAFETY: as above: the slices cover exactly the memory Embree handed us for this call.
    let (valid, words, inst) = unsafe {
        (
            std::slice::from_raw_parts(a.valid, n),
            std::slice::from_raw_parts_mut(a.rayhit as *mut u32, RAYHIT_WORDS * n),
            (*a.context).instID[0],
        )
    };
    run(q, valid, words, [a.primID, a.geomID, inst], false);
}

unsafe extern "C" fn occluded<T: UserPrim>(args: *const RTCOccludedFunctionNArguments) {
    // SAFETY: as for `intersect`, with `ray` an RTCRayN of N lanes (12 words a lane).
    let (a, set) = unsafe { (&*args, &*((*args).geometryUserPtr as *const PrimSet<T>)) };
    let n = a.N as usize;
    let Some(q) = set.prims.get(a.primID as usize) else { return };
    // SAFETY: as above.
    let (valid, words) = unsafe {
        (std::slice::from_raw_parts(a.valid, n), std::slice::from_raw_parts_mut(a.ray as *mut u32, RAY_WORDS * n))
    };
    run(q, valid, words, [a.primID, a.geomID, 0], true);
}
