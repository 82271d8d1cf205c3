//! The Embree backend against radiant's own BVH: the same hits on random rays, packets that
//! agree with single rays, and images that agree.
#![cfg(has_embree)]

mod common;
use common::{random_rays, rel_mse, shipped};
use glam::Vec3A;
use radiant::accel::bvh::Bvh;
use radiant::accel::embree::{EmbreeAccel, EmbreeOptions, QuadMode, TriangleMode};
use radiant::accel::Intersector;
use radiant::geometry::{Hit, Ray};
use radiant::scene::{Scene, Shape};

fn embree(scene: &Scene, quads: QuadMode, triangles: TriangleMode) -> EmbreeAccel {
    EmbreeAccel::build(
        scene,
        EmbreeOptions { quads: Some(quads), triangles: Some(triangles), ..EmbreeOptions::default() },
    )
    .unwrap()
}

/// Distance from `p` to the nearest edge of a primitive.
fn edge_distance(shape: &Shape, p: Vec3A) -> f32 {
    let seg = |a: Vec3A, b: Vec3A| {
        let t = ((p - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
        (a + (b - a) * t - p).length()
    };
    match shape {
        Shape::Quad(q) => {
            let v = q.vertices();
            (0..4).map(|i| seg(v[i], v[(i + 1) % 4])).fold(f32::INFINITY, f32::min)
        }
        Shape::Triangle(t) => (0..3).map(|i| seg(t.v[i], t.v[(i + 1) % 3])).fold(f32::INFINITY, f32::min),
    }
}

/// The t tolerance: 1e-4 relative, plus the rounding floor every float test has, a few ulps
/// of the origin's magnitude (a hit 0.02 from an origin at 300 is known to ~1e-5).
fn t_tol(r: &Ray, t: f32) -> f32 {
    1e-4 * t + 64.0 * f32::EPSILON * r.o.abs().max_element()
}

fn same_hit(r: &Ray, x: &Option<Hit>, y: &Option<Hit>) -> bool {
    match (x, y) {
        (None, None) => true,
        (Some(x), Some(y)) => x.prim == y.prim && (x.t - y.t).abs() <= t_tol(r, y.t),
        _ => false,
    }
}

/// Compares two backends' closest hits; a disagreement counts only where neither hit lies
/// within `edge_tol` of its primitive's edge (there the answer is rounding).
fn disagreements(scene: &Scene, rays: &[Ray], a: &[Option<Hit>], b: &[Option<Hit>], edge_tol: f32) -> (usize, usize) {
    let near_edge =
        |r: &Ray, h: &Option<Hit>| h.is_some_and(|h| edge_distance(&scene.shape(h.prim), r.o + r.d * h.t) < edge_tol);
    let (mut bad, mut edge) = (0, 0);
    for ((r, x), y) in rays.iter().zip(a).zip(b) {
        if !same_hit(r, x, y) {
            if near_edge(r, x) || near_edge(r, y) {
                edge += 1;
            } else {
                bad += 1;
                if bad < 5 {
                    eprintln!("ray {r:?}: {x:?} vs {y:?}");
                }
            }
        }
    }
    (bad, edge)
}

/// The built-in box with a bumpy height field of 2×24×24 triangles over its floor, each cell
/// split on a diagonal: a mesh whose triangles pair (`geometry::pairs`) as its cells, and two
/// triangles that pair with nothing.
fn box_with_height_field() -> Scene {
    let mut s = Scene::cornell_box();
    let n = 24;
    let p = |i: usize, j: usize| {
        let (x, z) = (80.0 + 400.0 * i as f32 / n as f32, 80.0 + 400.0 * j as f32 / n as f32);
        Vec3A::new(x, 30.0 + 20.0 * (x / 40.0).sin() * (z / 55.0).cos(), z)
    };
    for j in 0..n {
        for i in 0..n {
            let (a, b, c, d) = (p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1));
            s.triangles.extend([radiant::geometry::Triangle::new(a, b, c), radiant::geometry::Triangle::new(a, c, d)]);
            s.triangle_materials.extend([0, 0]);
        }
    }
    // And two that pair with nothing, after the grid: they stay Embree triangles, whose
    // primitive numbers are not their indices in the scene.
    let lone = |x: f32| {
        radiant::geometry::Triangle::new(
            Vec3A::new(x, 250.0, 150.0),
            Vec3A::new(x + 120.0, 260.0, 170.0),
            Vec3A::new(x + 30.0, 300.0, 330.0),
        )
    };
    s.triangles.extend([lone(100.0), lone(300.0)]);
    s.triangle_materials.extend([0, 0]);
    s
}

#[test]
fn embree_user_native_and_bvh_agree_on_random_rays() {
    let names = ["cornell_box.toml", "cornell_glossy.toml", "cornell_mesh.toml", "cornell_ply.toml", "height field"];
    for name in names {
        let scene = if name == "height field" { box_with_height_field() } else { shipped(name) };
        let rays = random_rays(&scene, 1_000_000, 1);
        let trace = |acc: &dyn Intersector| -> Vec<Option<Hit>> {
            rays.iter().map(|r| acc.intersect(r, 0.0, f32::INFINITY)).collect()
        };
        let bvh = Bvh::build(&scene);
        let reference = trace(&bvh);
        let tol = 1e-4 * scene.bounds().extent().length();
        // (quads, triangles): the default (user, pairs), then native/pairs, user/native,
        // user/user, and the quads flat (outside Embree, traced first) with both kinds of
        // Embree triangles. Paired triangles must hit as the mesh's own: each hit names the
        // triangle of its quad that it lies in.
        for (mode, tris) in [
            (QuadMode::User, TriangleMode::Pairs),
            (QuadMode::Native, TriangleMode::Pairs),
            (QuadMode::User, TriangleMode::Native),
            (QuadMode::User, TriangleMode::User),
            (QuadMode::Flat, TriangleMode::Pairs),
            (QuadMode::Flat, TriangleMode::Native),
        ] {
            let flat_fits = radiant::accel::flat::quad_record_count(&scene) <= radiant::accel::flat::MAX_RECORDS;
            if mode == QuadMode::Flat && !flat_fits {
                continue;
            }
            if tris != TriangleMode::Pairs && scene.triangles.is_empty() {
                continue;
            }
            let e = embree(&scene, mode, tris);
            let mode = format!("{mode:?} quads, {tris:?} triangles");
            let hits = trace(&e);
            let (bad, edge) = disagreements(&scene, &rays, &hits, &reference, tol);
            assert_eq!(bad, 0, "{name} {mode:?}: {bad} disagreements away from edges ({edge} at edges)");
            assert!(edge < 20, "{name} {mode:?}: {edge} edge disagreements");
            // Occlusion up to the reference hit (shortened) and beyond it.
            for (r, h) in rays.iter().zip(&reference) {
                let t = h.map_or(f32::INFINITY, |h| h.t);
                assert!(!e.occluded(r, 0.0, t - t_tol(r, t)), "{name} {mode:?}: occluded before the closest hit");
                if h.is_some() && edge_distance(&scene.shape(h.unwrap().prim), r.o + r.d * t) > tol {
                    assert!(
                        e.occluded(r, 0.0, t + t_tol(r, t)),
                        "{name} {mode:?}: not occluded past the hit {r:?} {h:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn packets_of_4_8_16_agree_with_single_rays() {
    let scene = shipped("cornell_mesh.toml");
    let cam = radiant::camera::Camera::new(&scene.camera, 64, 64);
    let camera_rays: Vec<Ray> = (0..64 * 64).map(|i| cam.ray((i % 64) as f32 + 0.5, (i / 64) as f32 + 0.5)).collect();
    let random = random_rays(&scene, 20_000, 2);
    for (mode, tris) in [
        (QuadMode::User, TriangleMode::Pairs),
        (QuadMode::Native, TriangleMode::Pairs),
        (QuadMode::Triangles, TriangleMode::Native),
        (QuadMode::User, TriangleMode::User),
        (QuadMode::Flat, TriangleMode::Pairs),
    ] {
        let e = embree(&scene, mode, tris);
        for (kind, rays) in [("camera", &camera_rays), ("random", &random)] {
            let single: Vec<Option<Hit>> = rays.iter().map(|r| e.intersect(r, 0.0, f32::INFINITY)).collect();
            let tmax: Vec<f32> =
                rays.iter().zip(&single).map(|(r, h)| h.map_or(f32::INFINITY, |h| h.t - t_tol(r, h.t))).collect();
            for width in [4, 8, 16] {
                for coherent in [true, false] {
                    let mut hits = vec![None; rays.len()];
                    e.intersect_packets(width, rays, 0.0, &mut hits, coherent);
                    // Our quad callback computes every lane as a single ray does: bit-identical
                    // where the ray hits a quad of the scene. Embree's own packet kernels
                    // (its quads, and the mesh's triangles in pairs) round differently from
                    // its single-ray ones.
                    let quad_hit = |h: &Option<Hit>| h.is_none_or(|h| (h.prim as usize) < scene.quads.len());
                    let bad = if mode == QuadMode::User && kind == "camera" {
                        rays.iter()
                            .zip(hits.iter().zip(&single))
                            .filter(|(r, (a, b))| if quad_hit(b) { a != b } else { !same_hit(r, a, b) })
                            .count()
                    } else {
                        rays.iter().zip(hits.iter().zip(&single)).filter(|(r, (a, b))| !same_hit(r, a, b)).count()
                    };
                    assert!(bad <= rays.len() / 20_000, "{mode:?} {kind} rays, width {width}: {bad} differ");
                }
                let mut occ = vec![true; rays.len()];
                e.occluded_packets(width, rays, 0.0, &tmax, &mut occ);
                // Rays shortened before their closest hit see nothing, in packets as alone.
                let blocked = occ.iter().filter(|&&o| o).count();
                assert!(blocked <= rays.len() / 20_000, "{mode:?} {kind}: {blocked} occluded before the closest hit");
                let far: Vec<f32> =
                    rays.iter().zip(&single).map(|(r, h)| h.map_or(1.0, |h| h.t + t_tol(r, h.t))).collect();
                e.occluded_packets(width, rays, 0.0, &far, &mut occ);
                let agree = occ.iter().zip(&single).filter(|(o, h)| **o == h.is_some()).count();
                assert!(
                    rays.len() - agree <= rays.len() / 20_000,
                    "{mode:?} {kind}: occlusion past the hit, width {width}"
                );
            }
        }
    }
}

/// Each ray's limit just before its closest hit in `single` (or past it, `far`), 1 for misses.
fn occlusion_limits(rays: &[Ray], single: &[Option<Hit>], far: bool) -> Vec<f32> {
    rays.iter()
        .zip(single)
        .map(|(r, h)| h.map_or(1.0, |h| if far { h.t + t_tol(r, h.t) } else { h.t - t_tol(r, h.t) }))
        .collect()
}

/// 20,000 random rays, of which ray 5 has a NaN direction and ray 700 an infinite origin:
/// rays Embree would assert on, which every form of tracing must keep away from it (no hit).
fn rays_with_two_invalid(scene: &Scene, seed: u64) -> Vec<Ray> {
    let mut rays = random_rays(scene, 20_000, seed);
    rays[5].d = Vec3A::new(f32::NAN, 0.0, 1.0);
    rays[700].o = Vec3A::splat(f32::INFINITY);
    rays
}

#[test]
fn packets_of_every_length_fill_their_lanes_as_single_rays() {
    // A batch is cut into packets with a shorter last one, whose lanes are filled four at a
    // time: every length from 1 to 37 (each remainder of 4, 8 and 16, and more than one
    // packet), with an invalid ray (NaN direction, infinite origin) at the start, the middle
    // or the end of the batch: it gets no hit, and every other lane the single ray's.
    let scene = shipped("cornell_mesh.toml");
    let pool = random_rays(&scene, 64, 9);
    let e = embree(&scene, QuadMode::User, TriangleMode::Pairs);
    for len in 1..=37 {
        for bad_at in [0, len / 2, len - 1] {
            let mut rays = pool[..len].to_vec();
            rays[bad_at] = if len % 2 == 0 {
                Ray { d: Vec3A::new(f32::NAN, 0.0, 1.0), ..rays[bad_at] }
            } else {
                Ray { o: Vec3A::splat(f32::INFINITY), ..rays[bad_at] }
            };
            let single: Vec<Option<Hit>> = rays.iter().map(|r| e.intersect(r, 0.0, f32::INFINITY)).collect();
            assert!(single[bad_at].is_none());
            for width in [4, 8, 16] {
                let mut hits = vec![Some(Hit { t: 1.0, prim: 0, u: 0.0, v: 0.0 }); len];
                e.intersect_packets(width, &rays, 0.0, &mut hits, false);
                // User quads compute every lane as a single ray does: bit for bit.
                assert_eq!(hits, single, "{len} rays, invalid at {bad_at}, width {width}");
                for far in [false, true] {
                    let tmax = occlusion_limits(&rays, &single, far);
                    let alone: Vec<bool> = rays.iter().zip(&tmax).map(|(r, &t)| e.occluded(r, 0.0, t)).collect();
                    let mut occ = vec![!far; len];
                    e.occluded_packets(width, &rays, 0.0, &tmax, &mut occ);
                    assert_eq!(occ, alone, "{len} rays, invalid at {bad_at}, width {width}, past the hit {far}");
                }
            }
        }
    }
}

#[test]
fn incoherent_batches_are_packets_only_where_no_geometry_calls_back() {
    // A wavefront's bounce and shadow rays go through `intersect_batch`/`occluded_batch`:
    // packets of `--packet`'s width where Embree's own kernels test every primitive (they
    // agree with single rays up to rounding), single rays through the user geometry's
    // callbacks (bit for bit), and single rays with `--packet 1`.
    let scene = shipped("cornell_mesh.toml");
    let rays = rays_with_two_invalid(&scene, 4);
    for (quads, triangles, packet, batch) in [
        (QuadMode::Triangles, TriangleMode::Pairs, 16, 16),
        (QuadMode::Native, TriangleMode::Native, 8, 8),
        (QuadMode::Triangles, TriangleMode::Pairs, 1, 1),
        (QuadMode::User, TriangleMode::Pairs, 16, 1),
        (QuadMode::Triangles, TriangleMode::User, 16, 1),
        (QuadMode::Flat, TriangleMode::Pairs, 16, 16),
    ] {
        let opts = EmbreeOptions { quads: Some(quads), triangles: Some(triangles), robust: false, packet };
        let e = EmbreeAccel::build(&scene, opts).unwrap();
        assert_eq!(e.batch_packet(), batch, "{quads:?} {triangles:?} --packet {packet}");
        let single: Vec<Option<Hit>> = rays.iter().map(|r| e.intersect(r, 0.0, f32::INFINITY)).collect();
        let mut hits = vec![None; rays.len()];
        e.intersect_batch(&rays, &mut hits);
        // Single rays are the same calls: bit for bit. Packets round otherwise, now and then.
        let (bad, allowed) = match batch {
            1 => (hits.iter().zip(&single).filter(|(a, b)| a != b).count(), 0),
            _ => {
                let bad = rays.iter().zip(hits.iter().zip(&single)).filter(|(r, (a, b))| !same_hit(r, a, b)).count();
                (bad, rays.len() / 20_000)
            }
        };
        assert!(bad <= allowed, "{quads:?} {triangles:?}: {bad} batch hits differ");
        assert!(single[5].is_none() && single[700].is_none() && hits[5].is_none() && hits[700].is_none());
        // Batches are shadow rays, which skip the walls (`accel::occluders`): they agree with
        // single shadow rays, and nothing blocks short of the first hit.
        for far in [false, true] {
            let tmax = occlusion_limits(&rays, &single, far);
            let mut occ = vec![!far; rays.len()];
            e.occluded_batch(&rays, &tmax, &mut occ);
            let one: Vec<bool> = rays.iter().zip(&tmax).map(|(r, &t)| e.shadowed(r, t)).collect();
            let wrong = occ.iter().zip(&one).filter(|(o, s)| o != s).count();
            assert!(wrong <= rays.len() / 20_000, "{quads:?} {triangles:?}: {wrong} occlusions wrong, past {far}");
            let blocked = one.iter().filter(|&&b| b).count();
            assert!(if far { blocked > rays.len() / 20 } else { blocked == 0 }, "{blocked} blocked, past {far}");
        }
    }
}

#[test]
fn ray_streams_equal_single_rays() {
    // rtcIntersect1M / rtcOccluded1M (a stream of single rays, 64 a call) against one
    // rtcIntersect1 / rtcOccluded1 a ray: the same hits bit for bit, invalid rays included
    // (refused alone, kept out of the stream), and a last chunk shorter than 64.
    let scene = shipped("cornell_mesh.toml");
    let rays = rays_with_two_invalid(&scene, 3);
    for (mode, tris) in [
        (QuadMode::User, TriangleMode::Pairs),
        (QuadMode::Native, TriangleMode::Native),
        (QuadMode::User, TriangleMode::User),
        (QuadMode::Flat, TriangleMode::Native),
    ] {
        let e = embree(&scene, mode, tris);
        let user_tris = tris == TriangleMode::User;
        let single: Vec<Option<Hit>> = rays.iter().map(|r| e.intersect(r, 0.0, f32::INFINITY)).collect();
        let mut hits = vec![Some(Hit { t: 1.0, prim: 0, u: 0.0, v: 0.0 }); rays.len()];
        e.intersect_stream(&rays, &mut hits);
        let bad = hits.iter().zip(&single).filter(|(a, b)| a != b).count();
        assert_eq!(bad, 0, "{mode:?} (user triangles {user_tris}): {bad} stream hits differ");
        assert!(single[5].is_none() && single[700].is_none());
        for far in [false, true] {
            let tmax = occlusion_limits(&rays, &single, far);
            let alone: Vec<bool> = rays.iter().zip(&tmax).map(|(r, &t)| e.occluded(r, 0.0, t)).collect();
            let mut occ = vec![true; rays.len()];
            e.occluded_stream(&rays, &tmax, &mut occ);
            assert_eq!(occ, alone, "{mode:?} (user triangles {user_tris}): occlusion, past the hit {far}");
        }
    }
}

#[test]
fn embree_and_bvh_render_the_same_image() {
    use common::render_with;
    use radiant::accel::{Backend, BuildOptions};
    use radiant::render::{render, RenderOptions};
    let scene = Scene::cornell_box();
    let (w, h, spp) = (64, 64, 64);
    // User-geometry quads run the same Lagae–Dutré code as the BVH: the same hits, the same
    // paths, the same bits.
    let bvh = render_with(&scene, Backend::Bvh, w, h, spp, 11, 0, 0);
    let user = render_with(&scene, Backend::Embree, w, h, spp, 11, 0, 0);
    let differ = bvh.sums().iter().zip(user.sums()).filter(|(a, b)| a != b).count();
    assert_eq!(differ, 0, "embree (user quads) and bvh differ in {differ} pixels");
    // Native quads round differently, so some paths diverge. Statistic: relMSE(native, bvh)
    // at the same seed against relMSE of two bvh renders with different seeds; it must not
    // exceed the independent pair's (a missing wall or a light leak raises it far above).
    // The same for `--no-robust`'s defaults, without the flag Embree's quads (with its
    // AVX-512 kernels) or two Embree triangles a quad (elsewhere), both on every CPU.
    let other = render_with(&scene, Backend::Bvh, w, h, spp, 13, 0, 0);
    let independent = rel_mse(&other.beauty(), &bvh.beauty());
    assert!(independent > 0.0);
    for (what, quads, robust) in [
        ("native", QuadMode::Native, true),
        ("native, not robust", QuadMode::Native, false),
        ("triangles, not robust", QuadMode::Triangles, false),
    ] {
        let mut opts = BuildOptions::new(Backend::Embree);
        opts.embree.quads = Some(quads);
        opts.embree.robust = robust;
        let (accel, _) = radiant::accel::build(&scene, &opts).unwrap();
        let ro = RenderOptions { width: w, height: h, spp, seed: 11, ..Default::default() };
        let img = render(&scene, accel.as_ref(), &ro).unwrap();
        let got = rel_mse(&img.beauty(), &bvh.beauty());
        eprintln!("relMSE {what} vs bvh {got:e}, independent renders {independent:e}");
        assert!(got < independent, "relMSE {what} vs bvh {got:e}, independent renders {independent:e}");
    }
}

#[test]
fn quads_go_flat_by_default_only_beside_triangles_and_when_few() {
    // The mesh box (12 quads, 1,280 triangles): its quads outside Embree where the lanes are
    // vectorised; Mitsuba's box has no triangles (the flat backend takes it whole), and a
    // mode asked for is kept.
    use radiant::accel::flat;
    let mesh = shipped("cornell_mesh.toml");
    let d = EmbreeOptions::default();
    let want = if flat::vectorised() { QuadMode::Flat } else { d.quad_mode(16) };
    assert_eq!(d.quad_mode_for(&mesh, 16), want);
    assert_eq!(d.quad_mode_for(&shipped("mitsuba_cornell_box.toml"), 16), d.quad_mode(16));
    let native = EmbreeOptions { quads: Some(QuadMode::Native), ..d };
    assert_eq!(native.quad_mode_for(&mesh, 16), QuadMode::Native);
    // The header names it.
    let e = EmbreeAccel::build(&mesh, EmbreeOptions { quads: Some(QuadMode::Flat), ..d }).unwrap();
    assert!(e.settings().contains("quads flat"), "{}", e.settings());
    // Asked for where the quads are too many: an error that says why.
    let mut big = mesh.clone();
    while flat::quad_record_count(&big) <= flat::MAX_RECORDS {
        big.quads.extend_from_slice(&mesh.quads);
        big.quad_materials.extend_from_slice(&mesh.quad_materials);
    }
    assert_eq!(EmbreeOptions::default().quad_mode_for(&big, 16), d.quad_mode(16));
    let err = EmbreeAccel::build(&big, EmbreeOptions { quads: Some(QuadMode::Flat), ..d }).err().expect("too many");
    assert!(err.to_string().contains("--quads flat takes"), "{err}");
}
