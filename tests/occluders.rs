//! Shadow rays toward area lights skip the primitives on supporting planes
//! (`accel::occluders`): on every backend and Embree representation, each such ray between
//! two surface points is blocked exactly when a full occlusion query says it is.

mod common;
use common::shipped;
use glam::Vec3A;
use radiant::accel::{self, embree, Backend, BuildOptions, Intersector};
use radiant::geometry::{offset_origin, Quad, Ray};
use radiant::integrator::Integrator;
use radiant::render::{render, RenderOptions};
use radiant::rng::Rng;
use radiant::sampling::uniform_triangle;
use radiant::scene::{Scene, Shape};

/// Mitsuba's box with a shelf under the floor, outside the room: the floor's plane then has
/// points on both sides, and a ray from the shelf up to the light crosses it.
fn box_over_a_shelf() -> Scene {
    let mut s = shipped("mitsuba_cornell_box.toml");
    let q = |x: f32, z: f32| Vec3A::new(x, -1.5, z);
    s.quads.push(Quad::new([q(-0.5, -0.5), q(0.5, -0.5), q(0.5, 0.5), q(-0.5, 0.5)]));
    s.quad_materials.push(s.quad_materials[0]);
    s
}

/// `n` shadow rays between random points of the scene's surfaces, with their lengths: each end
/// moved off its surface toward the other as the renderer does, and none in a face's plane
/// (the renderer's shadow rays leave and arrive at a positive cosine).
fn surface_segments(scene: &Scene, n: usize, seed: u64) -> Vec<(Ray, f32)> {
    let mut rng = Rng::for_stream(seed, 0, 0);
    // Primitives by area, as a light's points and (roughly) shading points fall on them.
    let cdf: Vec<f32> = (0..scene.prim_count() as u32)
        .scan(0.0, |acc, p| {
            *acc += scene.shape(p).area();
            Some(*acc)
        })
        .collect();
    let total = *cdf.last().unwrap();
    let mut end = || {
        let pick = rng.next_f32() * total;
        let p = cdf.partition_point(|&c| c <= pick).min(cdf.len() - 1) as u32;
        let (u, v) = (rng.next_f32(), rng.next_f32());
        let (x, corners) = match scene.shape(p) {
            Shape::Quad(q) => (q.point(u, v), q.vertices().to_vec()),
            Shape::Triangle(t) => {
                let (b1, b2) = uniform_triangle(u, v);
                (t.point(b1, b2), t.v.to_vec())
            }
        };
        let scale = corners.iter().fold(0.0f32, |m, c| m.max(c.abs().max_element()));
        (x, scene.shape(p).normal(), scale)
    };
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let ((a, na, sa), (b, nb, sb)) = (end(), end());
        let ab = b - a;
        let grazing = |n: Vec3A| n.dot(ab).abs() <= 1e-3 * ab.length();
        if ab.length_squared() == 0.0 || grazing(na) || grazing(nb) {
            continue;
        }
        let a = offset_origin(a, if na.dot(ab) > 0.0 { na } else { -na }, sa);
        let b = offset_origin(b, if nb.dot(ab) < 0.0 { nb } else { -nb }, sb);
        out.push((Ray { o: a, d: (b - a).normalize() }, (b - a).length()));
    }
    out
}

/// Every backend and Embree representation this build has.
fn accelerators(scene: &Scene) -> Vec<(String, Box<dyn Intersector>)> {
    let mut out = Vec::new();
    for backend in common::backends() {
        let modes: &[(Option<embree::QuadMode>, bool)] = match backend {
            _ if !backend.takes(scene) => &[],
            Backend::Bvh | Backend::Flat => &[(None, true)],
            Backend::Embree => &[
                (Some(embree::QuadMode::User), true),
                (Some(embree::QuadMode::Native), false),
                (Some(embree::QuadMode::Triangles), false),
                (None, false),
            ],
        };
        for &(quads, robust) in modes {
            let mut opts = BuildOptions::new(backend);
            opts.embree.quads = quads;
            opts.embree.robust = robust;
            let (a, _) = accel::build(scene, &opts).unwrap();
            out.push((format!("{} {quads:?} robust {robust}", a.name()), a));
        }
    }
    out
}

#[test]
fn shadow_rays_between_surface_points_see_every_blocker() {
    // 100,000 segments a scene: none may change its verdict (single rays, incoherent batches,
    // coherent packets) when the culled primitives are left out, where a blocker culled by
    // mistake shows as a difference; and a tenth or more are blocked, so that is tested. The
    // scenes: both boxes (walls culled), the shelf (the floor must stay), and the mesh box
    // (triangles, in pairs where Embree pairs them).
    let scenes = [
        ("built-in", Scene::cornell_box()),
        ("Mitsuba's", shipped("mitsuba_cornell_box.toml")),
        ("shelf", box_over_a_shelf()),
        ("mesh", shipped("cornell_mesh.toml")),
    ];
    for (name, scene) in scenes {
        let segments = surface_segments(&scene, 100_000, 7);
        let (rays, tmax): (Vec<Ray>, Vec<f32>) = segments.iter().copied().unzip();
        for (how, accel) in accelerators(&scene) {
            let full: Vec<bool> = segments.iter().map(|(r, t)| accel.occluded(r, 0.0, *t)).collect();
            let single: Vec<bool> = segments.iter().map(|(r, t)| accel.shadowed(r, *t)).collect();
            let (mut batch, mut coherent) = (vec![false; rays.len()], vec![false; rays.len()]);
            accel.occluded_batch(&rays, &tmax, &mut batch);
            accel.occluded_coherent(&rays, &tmax, &mut coherent);
            let differ = |v: &[bool]| v.iter().zip(&full).filter(|(a, b)| a != b).count();
            let blocked = full.iter().filter(|&&b| b).count();
            assert!(blocked > segments.len() / 10, "{name}, {how}: {blocked} blocked");
            assert_eq!(
                (differ(&single), differ(&batch), differ(&coherent)),
                (0, 0, 0),
                "{name}, {how}: single, batch and coherent differences in {} segments",
                segments.len()
            );
        }
    }
}

#[test]
fn a_point_light_outside_a_closed_room_lights_nothing_inside() {
    // Every wall of a closed room lies on a supporting plane, so shadow rays toward area
    // lights skip them all; a point light's do not (it may sit anywhere): one outside the room
    // must leave every layer of every pixel black, on each backend and integrator.
    let material = "[materials.wall]\ntype = \"lambert\"\nkd = [0.5, 0.5, 0.5]\n";
    let camera = "[camera]\nposition = [0.5, 0.5, 0.5]\nlook_at = [0.9, 0.3, 0.1]\nfov_y = 120\n";
    let light = "[[point_lights]]\nposition = [0.5, 0.5, 3.0]\nintensity = [100, 100, 100]\n";
    let toml = common::closed_box_toml(1.0, material, camera) + light;
    let scene = Scene::from_toml(&toml, "room").unwrap();
    for backend in common::backends() {
        let (accel, _) = accel::build(&scene, &BuildOptions::new(backend)).unwrap();
        for integrator in [Integrator::Wavefront, Integrator::Scalar] {
            let opts = RenderOptions { width: 8, height: 8, spp: 16, integrator, ..Default::default() };
            let film = render(&scene, accel.as_ref(), &opts).unwrap();
            let lit = (0..3).flat_map(|k| film.layer(k)).filter(|c| c.max_element() != 0.0).count();
            assert_eq!(lit, 0, "{backend:?} {integrator:?}");
        }
        // Where the walls are skipped: a ray from inside to the light is blocked, and would
        // not be as a shadow ray toward an area light.
        let ray = Ray { o: Vec3A::splat(0.5), d: Vec3A::Z };
        assert!(accel.occluded(&ray, 0.0, 2.5) && !accel.shadowed(&ray, 2.5), "{backend:?}");
    }
}
