//! Quads as ONE Embree user geometry: primitive i is `QuadSet::quads[i]`, and the callbacks
//! run radiant's own Lagae–Dutré test (`Quad::intersect_lane`) over the ray lanes Embree
//! hands them: N = 1 for rtcIntersect1, 4/8/16 for packets, in structure-of-arrays layout.
//! Nothing in a callback can panic: a panic across the FFI boundary aborts the process.

use super::imp::Device;
use super::sys::*;
use crate::geometry::Quad;
use std::ffi::c_void;

/// The user data behind the geometry; must outlive the scene (EmbreeAccel owns it, boxed).
pub struct QuadSet {
    pub quads: Vec<Quad>,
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
pub fn attach(device: &Device, scene: RTCScene, set: &QuadSet) -> u32 {
    // SAFETY: a live device and scene; the user pointer is the boxed QuadSet, which
    // EmbreeAccel keeps alive (and unmoved) until after rtcReleaseScene.
    unsafe {
        let g = rtcNewGeometry(device_raw(device), RTC_GEOMETRY_TYPE_USER);
        rtcSetGeometryUserPrimitiveCount(g, set.quads.len() as u32);
        rtcSetGeometryUserData(g, set as *const QuadSet as *mut c_void);
        rtcSetGeometryBoundsFunction(g, Some(bounds), std::ptr::null_mut());
        rtcSetGeometryIntersectFunction(g, Some(intersect));
        rtcSetGeometryOccludedFunction(g, Some(occluded));
        rtcCommitGeometry(g);
        let id = rtcAttachGeometry(scene, g);
        rtcReleaseGeometry(g);
        id
    }
}

fn device_raw(d: &Device) -> RTCDevice {
    d.raw_handle()
}

unsafe extern "C" fn bounds(args: *const RTCBoundsFunctionArguments) {
    // SAFETY: Embree passes valid arguments whose user pointer is our QuadSet (set through
    // rtcSetGeometryUserData; the bounds function's own pointer is unused) and a primID below
    // the primitive count we gave.
    let (args, set) = unsafe { (&*args, &*((*args).geometryUserPtr as *const QuadSet)) };
    let Some(q) = set.quads.get(args.primID as usize) else { return };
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
fn lanes<const N: usize>(q: &Quad, valid: &[i32], words: &mut [u32], ids: [u32; 3], occlusion: bool) {
    let f = |w: &[u32], k: usize, i: usize| f32::from_bits(w[k * N + i]);
    let mut hit = [false; N];
    let (mut t, mut alpha, mut beta) = ([0f32; N], [0f32; N], [0f32; N]);
    for i in 0..N {
        let o = [f(words, ORG, i), f(words, ORG + 1, i), f(words, ORG + 2, i)];
        let d = [f(words, DIR, i), f(words, DIR + 1, i), f(words, DIR + 2, i)];
        // Single rays take the early exits; packets the branch-free form that vectorises.
        let (h, tt, a, b) = if N == 1 {
            q.intersect_lane::<true>(o, d, f(words, TNEAR, i), f(words, TFAR, i))
        } else {
            q.intersect_lane::<false>(o, d, f(words, TNEAR, i), f(words, TFAR, i))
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
        let (u, v) = q.bilinear(alpha[i], beta[i]);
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

/// Dispatches on the lane count Embree uses (1, 4, 8, 16); any other N runs a generic loop.
fn run(q: &Quad, valid: &[i32], words: &mut [u32], ids: [u32; 3], occlusion: bool) {
    match valid.len() {
        1 => lanes::<1>(q, valid, words, ids, occlusion),
        4 => lanes::<4>(q, valid, words, ids, occlusion),
        8 => lanes::<8>(q, valid, words, ids, occlusion),
        16 => lanes::<16>(q, valid, words, ids, occlusion),
        n => {
            // Generic width: handle one lane at a time through a 1-lane view.
            for i in 0..n {
                let mut one = [0u32; RAYHIT_WORDS];
                let fields = if occlusion { RAY_WORDS } else { RAYHIT_WORDS };
                for k in 0..fields {
                    one[k] = words[k * n + i];
                }
                lanes::<1>(q, &valid[i..i + 1], &mut one[..fields], ids, occlusion);
                for k in 0..fields {
                    words[k * n + i] = one[k];
                }
            }
        }
    }
}

unsafe extern "C" fn intersect(args: *const RTCIntersectFunctionNArguments) {
    // SAFETY: Embree passes valid arguments: `valid` has N entries, `rayhit` is an
    // RTCRayHitN of N lanes (20 words a lane), the user pointer is our QuadSet, and
    // `context` is the one we passed (instID readable).
    let (a, set) = unsafe { (&*args, &*((*args).geometryUserPtr as *const QuadSet)) };
    let n = a.N as usize;
    let Some(q) = set.quads.get(a.primID as usize) else { return };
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

unsafe extern "C" fn occluded(args: *const RTCOccludedFunctionNArguments) {
    // SAFETY: as for `intersect`, with `ray` an RTCRayN of N lanes (12 words a lane).
    let (a, set) = unsafe { (&*args, &*((*args).geometryUserPtr as *const QuadSet)) };
    let n = a.N as usize;
    let Some(q) = set.quads.get(a.primID as usize) else { return };
    // SAFETY: as above.
    let (valid, words) = unsafe {
        (std::slice::from_raw_parts(a.valid, n), std::slice::from_raw_parts_mut(a.ray as *mut u32, RAY_WORDS * n))
    };
    run(q, valid, words, [a.primID, a.geomID, 0], true);
}
