//! The flat backend (`accel::flat`) against radiant's BVH, and its lanes against its single
//! rays.

mod common;
use common::{bounce_rays, random_rays, shipped};
use radiant::accel::{self, flat, Backend, BuildOptions, Intersector};
use radiant::geometry::{Hit, Ray};
use radiant::scene::Scene;

/// Mitsuba's box with every quad as two triangles: the flat backend's triangle records.
fn triangulated_box() -> Scene {
    let mut s = shipped("mitsuba_cornell_box.toml");
    for (q, &m) in s.quads.iter().zip(&s.quad_materials) {
        s.triangles.extend(q.triangles());
        s.triangle_materials.extend([m, m]);
    }
    s.quads.clear();
    s.quad_materials.clear();
    s
}

/// The three small scenes: parallelograms (Mitsuba's box), quads that are not (the built-in
/// box's measured walls and blocks, two triangle records each), and triangles.
fn scenes() -> [(&'static str, Scene); 3] {
    [
        ("mitsuba", shipped("mitsuba_cornell_box.toml")),
        ("built-in", Scene::cornell_box()),
        ("triangles", triangulated_box()),
    ]
}

fn build(scene: &Scene, backend: Backend) -> Box<dyn Intersector> {
    accel::build(scene, &BuildOptions::new(backend)).expect("accelerator").0
}

#[test]
fn flat_hits_what_the_bvh_hits() {
    // 200,000 rays a scene, uniform from inside the bounds and cosine bounces off surfaces.
    // Where both hit, the distances agree to 1e-4 (relative), and the primitive is the BVH's
    // but for ties: coincident faces (Mitsuba's short block stands on the floor) and shared
    // edges (a quad's two triangles), at most 1 in 500 rays (measured: 67, 0 and 171 of
    // 200,000). Where one hits and the other does not, the ray passes within the edge margin
    // of a silhouette: at most 1 in 10,000 rays (measured: 0, 0 and 1). A wrong plane, dual
    // basis or triangle bound fails all three.
    for (name, scene) in scenes() {
        let (flat, bvh) = (build(&scene, Backend::Flat), build(&scene, Backend::Bvh));
        let mut rays = random_rays(&scene, 100_000, 3);
        rays.extend(bounce_rays(&scene, bvh.as_ref(), 100_000, 4));
        let (mut other_prim, mut one_sided) = (0, 0);
        for r in &rays {
            match (flat.intersect(r, 0.0, f32::INFINITY), bvh.intersect(r, 0.0, f32::INFINITY)) {
                (Some(a), Some(b)) => {
                    let close = (a.t - b.t).abs() <= 1e-4 * b.t.max(1.0);
                    assert!(close, "{name}: {a:?} against the BVH's {b:?} for {r:?}");
                    other_prim += (a.prim != b.prim) as usize;
                }
                (None, None) => {}
                _ => one_sided += 1,
            }
        }
        eprintln!("{name}: {other_prim} other primitives at a tie, {one_sided} hits on one side only");
        assert!(one_sided * 10_000 <= rays.len(), "{name}: {one_sided} rays hit on one side only");
        assert!(other_prim * 500 <= rays.len(), "{name}: {other_prim} rays hit another primitive");
    }
}

#[test]
fn flat_lanes_give_single_rays_bits() {
    // The batches run each ray through the same operations as `intersect` and `shadowed`, in
    // lanes of 16 (and a short last chunk): the same hits bit for bit, and the same verdicts.
    for (name, scene) in scenes() {
        let flat = build(&scene, Backend::Flat);
        let mut rays = random_rays(&scene, 20_000, 5);
        rays.extend(bounce_rays(&scene, flat.as_ref(), 20_003, 6));
        let single: Vec<Option<Hit>> = rays.iter().map(|r| flat.intersect(r, 0.0, f32::INFINITY)).collect();
        let (mut batch, mut coherent) = (vec![None; rays.len()], vec![None; rays.len()]);
        flat.intersect_batch(&rays, &mut batch);
        flat.intersect_coherent(&rays, &mut coherent);
        let bits = |h: &Option<Hit>| h.map(|h| (h.t.to_bits(), h.prim, h.u.to_bits(), h.v.to_bits()));
        let differ = |v: &[Option<Hit>]| v.iter().zip(&single).filter(|(a, b)| bits(a) != bits(b)).count();
        assert_eq!((differ(&batch), differ(&coherent)), (0, 0), "{name}: batch and coherent hits differ");
        assert!(single.iter().filter(|h| h.is_some()).count() > rays.len() / 2, "{name}: too few hits to test");
        // Shadow rays: to a point halfway to each hit, and just past it.
        let (mut shadow, mut tmax) = (Vec::new(), Vec::new());
        for (r, h) in rays.iter().zip(&single) {
            if let Some(h) = h {
                shadow.extend([*r, *r]);
                tmax.extend([0.5 * h.t, 1.01 * h.t]);
            }
        }
        let one: Vec<bool> = shadow.iter().zip(&tmax).map(|(r, &t)| flat.shadowed(r, t)).collect();
        let mut many = vec![false; shadow.len()];
        flat.occluded_batch(&shadow, &tmax, &mut many);
        assert_eq!(one, many, "{name}: shadow verdicts differ");
        assert!(one.iter().any(|&b| b) && one.iter().any(|&b| !b), "{name}: both verdicts occur");
    }
}

#[test]
fn flat_takes_only_small_scenes_and_says_why() {
    assert_eq!(flat::record_count(&shipped("mitsuba_cornell_box.toml")), 18);
    assert!(Backend::Flat.takes(&Scene::cornell_box()));
    let mesh = shipped("cornell_mesh.toml");
    assert!(!Backend::Flat.takes(&mesh) && Backend::Bvh.takes(&mesh));
    let err = accel::build(&mesh, &BuildOptions::new(Backend::Flat)).err().expect("a mesh is too large");
    let msg = err.to_string();
    assert!(msg.contains(&flat::MAX_RECORDS.to_string()) && msg.contains("--backend"), "{msg}");
}

#[test]
fn a_hit_outside_tmin_and_tmax_is_no_hit() {
    // A ray straight down from the middle of Mitsuba's box hits the floor or a block at the
    // BVH's distance t, and nothing where (tmin, tmax) leaves t out.
    let scene = shipped("mitsuba_cornell_box.toml");
    let (flat, bvh) = (build(&scene, Backend::Flat), build(&scene, Backend::Bvh));
    let down = Ray { o: glam::Vec3A::ZERO, d: glam::Vec3A::NEG_Y };
    let t = bvh.intersect(&down, 0.0, f32::INFINITY).expect("the floor").t;
    let hit = flat.intersect(&down, 0.0, f32::INFINITY).expect("the floor");
    assert!((hit.t - t).abs() < 1e-5, "t = {} against {t}", hit.t);
    assert!(flat.intersect(&down, 0.0, 0.99 * t).is_none() && flat.intersect(&down, 1.01 * t, 5.0).is_none());
    assert!(flat.occluded(&down, 0.0, 1.01 * t) && !flat.occluded(&down, 0.0, 0.99 * t));
}
