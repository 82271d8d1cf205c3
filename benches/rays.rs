//! Ray throughput per backend (the flat one on the Cornell box), quad path and packet width; BVH build time for a 1M-triangle
//! mesh; samples per second of a full render of the default scene.
//!
//! `cargo bench --bench rays` (about 3 minutes on 2 cores). Throughput is rays (or samples)
//! per second in criterion's "thrpt" line.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use radiant::accel::bvh::Bvh;
use radiant::camera::Camera;
use radiant::geometry::Ray;
use radiant::scene::Scene;
use std::time::Duration;

#[path = "../tests/common/mod.rs"]
mod common;

const RAYS: usize = 1 << 16;

fn camera_rays(scene: &Scene) -> Vec<Ray> {
    // 256×256 pixel centres, in 16-pixel rows as the renderer packs them.
    let cam = Camera::new(&scene.camera, 256, 256);
    (0..RAYS).map(|i| cam.ray((i % 256) as f32 + 0.5, (i / 256) as f32 + 0.5)).collect()
}

use common::trace_single;

#[cfg(has_embree)]
mod embree_benches {
    pub use radiant::accel::embree::{EmbreeAccel, EmbreeOptions, QuadMode, TriangleMode};
}

/// Shadow rays from the first hits of `camera_rays`, in the same order (neighbouring pixels
/// next to each other), toward random points on the lights: what a wavefront integrator would
/// trace together at a path's first vertex. Returns the rays and their lengths.
fn first_shadow_rays(scene: &Scene, accel: &Bvh) -> (Vec<Ray>, Vec<f32>) {
    let lights = radiant::light::Lights::new(scene);
    let mut rng = radiant::rng::Rng::for_stream(7, 0, 0);
    let (mut rays, mut tmax) = (Vec::new(), Vec::new());
    for r in camera_rays(scene) {
        let h = radiant::accel::Intersector::intersect(accel, &r, 0.0, f32::INFINITY);
        let Some(h) = h else { continue };
        let x = r.o + r.d * h.t;
        let ng = scene.normal_raw(h.prim).normalize();
        let n = if ng.dot(r.d) < 0.0 { ng } else { -ng };
        let o = radiant::geometry::offset_origin(x, n, scene.prim_scale(h.prim));
        let Some(ls) = lights.sample(x, rng.next_f32(), rng.next_f32(), rng.next_f32()) else { continue };
        let to = ls.p - o;
        let dist = to.length();
        rays.push(Ray { o, d: to / dist });
        tmax.push(dist * (1.0 - 1e-4));
    }
    (rays, tmax)
}

fn bench_scene(c: &mut Criterion, label: &str, scene: &Scene, quad_modes: bool) {
    let bvh = Bvh::build(scene);
    let (shadow, shadow_tmax) = first_shadow_rays(scene, &bvh);
    // Incoherent rays two ways: uniform in the scene's box in every direction, and the
    // diffuse bounces a path tracer traces from surface points.
    let sets = [
        ("coherent", camera_rays(scene)),
        ("random", common::random_rays(scene, RAYS, 5)),
        ("bounce", common::bounce_rays(scene, &bvh, RAYS, 6)),
    ];
    let mut g = c.benchmark_group(format!("rays/{label}"));
    g.throughput(Throughput::Elements(RAYS as u64));
    let mut hits = vec![None; RAYS];
    for (kind, rays) in &sets {
        g.bench_function(BenchmarkId::new(format!("{kind}/bvh"), 1), |b| {
            b.iter(|| trace_single(&bvh, rays, &mut hits))
        });
    }
    // The flat backend where it takes the scene: single rays and its 16-ray lanes (what the
    // wavefront's batches call), closest hits and the first shadow rays.
    if let Ok(flat) = radiant::accel::flat::Flat::build(scene) {
        use radiant::accel::Intersector;
        for (kind, rays) in &sets {
            g.bench_function(BenchmarkId::new(format!("{kind}/flat"), 1), |b| {
                b.iter(|| trace_single(&flat, rays, &mut hits))
            });
            g.bench_function(BenchmarkId::new(format!("{kind}/flat"), 16), |b| {
                b.iter(|| flat.intersect_batch(rays, &mut hits))
            });
        }
        let mut blocked = vec![false; shadow.len()];
        g.bench_function(BenchmarkId::new("shadow-first/flat", 16), |b| {
            b.iter(|| flat.occluded_batch(&shadow, &shadow_tmax, &mut blocked))
        });
    }
    #[cfg(has_embree)]
    {
        use embree_benches::*;
        let modes: &[QuadMode] =
            if quad_modes { &[QuadMode::User, QuadMode::Native, QuadMode::Triangles] } else { &[QuadMode::User] };
        for &mode in modes {
            let e = EmbreeAccel::build(scene, EmbreeOptions { quads: Some(mode), ..Default::default() }).unwrap();
            let name = format!("{mode:?}").to_lowercase();
            for (kind, rays) in &sets {
                let id = format!("{kind}/embree-{name}");
                g.bench_function(BenchmarkId::new(&id, 1), |b| b.iter(|| trace_single(&e, rays, &mut hits)));
                // The same single rays as one rtcIntersect1M stream per 64 (the wavefront's batches).
                g.bench_function(BenchmarkId::new(format!("{id}-stream"), 1), |b| {
                    b.iter(|| e.intersect_stream(rays, &mut hits))
                });
                for w in [4, 8, 16] {
                    let coherent = *kind == "coherent";
                    if w == 16 && *kind == "coherent" {
                        let mut occ = vec![false; shadow.len()];
                        g.bench_function(BenchmarkId::new(format!("shadow-first/embree-{name}"), 1), |b| {
                            b.iter(|| {
                                for ((r, &t), o) in shadow.iter().zip(&shadow_tmax).zip(occ.iter_mut()) {
                                    *o = radiant::accel::Intersector::occluded(&e, r, 0.0, t);
                                }
                            })
                        });
                        g.bench_function(BenchmarkId::new(format!("shadow-first/embree-{name}-stream"), 1), |b| {
                            b.iter(|| e.occluded_stream(&shadow, &shadow_tmax, &mut occ))
                        });
                        for w in [4, 8, 16] {
                            g.bench_function(BenchmarkId::new(format!("shadow-first/embree-{name}"), w), |b| {
                                b.iter(|| e.occluded_packets(w, &shadow, 0.0, &shadow_tmax, &mut occ))
                            });
                        }
                    }
                    g.bench_function(BenchmarkId::new(&id, w), |b| {
                        b.iter(|| e.intersect_packets(w, rays, 0.0, &mut hits, coherent))
                    });
                }
            }
        }
        // Triangles in pairs as Embree's quads (`--triangles pairs`) against the robust
        // default's one each (the `embree-user` rows above), single rays and packets.
        if !scene.triangles.is_empty() {
            let pairs =
                EmbreeAccel::build(scene, EmbreeOptions { triangles: Some(TriangleMode::Pairs), ..Default::default() })
                    .unwrap();
            for (kind, rays) in &sets {
                let id = format!("{kind}/embree-triangles-in-pairs");
                g.bench_function(BenchmarkId::new(&id, 1), |b| b.iter(|| trace_single(&pairs, rays, &mut hits)));
                g.bench_function(BenchmarkId::new(&id, 16), |b| {
                    b.iter(|| pairs.intersect_packets(16, rays, 0.0, &mut hits, *kind == "coherent"))
                });
            }
        }
        // Triangles through radiant's watertight test in a user geometry (`--triangles user`).
        if !scene.triangles.is_empty() {
            let user =
                EmbreeAccel::build(scene, EmbreeOptions { triangles: Some(TriangleMode::User), ..Default::default() })
                    .unwrap();
            for (kind, rays) in &sets {
                g.bench_function(BenchmarkId::new(format!("{kind}/embree-user-triangles"), 1), |b| {
                    b.iter(|| trace_single(&user, rays, &mut hits))
                });
            }
        }
        // The cost of watertight traversal (RTC_SCENE_FLAG_ROBUST) on random rays.
        let fast = EmbreeAccel::build(
            scene,
            EmbreeOptions { robust: false, quads: Some(QuadMode::User), ..Default::default() },
        )
        .unwrap();
        g.bench_function(BenchmarkId::new("random/embree-user-not-robust", 1), |b| {
            b.iter(|| trace_single(&fast, &sets[1].1, &mut hits))
        });
    }
    #[cfg(not(has_embree))]
    let _ = quad_modes; // only the Embree backend has quad modes
    g.finish();
}

fn rays(c: &mut Criterion) {
    // As on every rendering thread (both backends).
    radiant::accel::embree::enable_ftz_daz();
    bench_scene(c, "cornell", &Scene::cornell_box(), true);
    let mesh = common::height_field(708);
    bench_scene(c, "mesh1M", &mesh, false);
    let mut g = c.benchmark_group("build/mesh1M");
    g.sample_size(10);
    g.bench_function("bvh", |b| b.iter(|| Bvh::build(&mesh)));
    #[cfg(has_embree)]
    g.bench_function("embree", |b| b.iter(|| embree_benches::EmbreeAccel::build(&mesh, Default::default()).unwrap()));
    g.finish();
}

fn render(c: &mut Criterion) {
    use radiant::accel::{build, Backend, BuildOptions};
    use radiant::render::{render, RenderOptions};
    let scene = Scene::cornell_box();
    let mut g = c.benchmark_group("render/cornell-64x64-16spp");
    g.sample_size(10);
    g.throughput(Throughput::Elements(64 * 64 * 16));
    let mut backends = vec![Backend::Bvh, Backend::Flat];
    if radiant::accel::embree::AVAILABLE {
        backends.push(Backend::Embree);
    }
    for backend in backends {
        let (acc, _) = build(&scene, &BuildOptions::new(backend)).unwrap();
        for threads in [1, 2] {
            let opts = RenderOptions { width: 64, height: 64, spp: 16, threads, ..Default::default() };
            g.bench_function(BenchmarkId::new(format!("{backend:?}").to_lowercase(), threads), |b| {
                b.iter(|| render(&scene, acc.as_ref(), &opts).unwrap())
            });
        }
    }
    g.finish();
}

fn config() -> Criterion {
    Criterion::default()
        .sample_size(15)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
}

criterion_group! { name = benches; config = config(); targets = rays, render }
criterion_main!(benches);
