//! The integrator's hot pieces, so a regression shows in `cargo bench`: BRDF sample and eval,
//! light sampling, and one full camera path in the default scene.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::Vec3A;
use radiant::accel::{build, Backend, BuildOptions};
use radiant::bsdf::{Bsdf, Lambert, Phong};
use radiant::camera::Camera;
use radiant::integrator::PathTracer;
use radiant::light::Lights;
use radiant::rng::Rng;
use radiant::scene::Scene;
use radiant::Color;
use std::hint::black_box;
use std::time::Duration;

const N: u64 = 10_000;

fn bsdfs(c: &mut Criterion) {
    let wo = Vec3A::new(0.5, 0.3, 0.81).normalize();
    let mut g = c.benchmark_group("bsdf");
    g.throughput(Throughput::Elements(N));
    for (name, b) in [
        ("lambert", Bsdf::Lambert(Lambert { kd: Color::splat(0.5) })),
        ("phong-100", Bsdf::Phong(Phong::new(Color::splat(0.3), Color::splat(0.6), 100.0))),
    ] {
        g.bench_function(format!("{name}/sample"), |bench| {
            let mut rng = Rng::for_stream(1, 0, 0);
            bench.iter(|| {
                for _ in 0..N {
                    black_box(b.sample(Vec3A::Z, wo, rng.next_f32(), rng.next_f32(), rng.next_f32()));
                }
            })
        });
        g.bench_function(format!("{name}/eval+pdf"), |bench| {
            let wi = Vec3A::new(-0.4, 0.2, 0.89).normalize();
            bench.iter(|| {
                for _ in 0..N {
                    black_box(b.eval(Vec3A::Z, black_box(wo), wi));
                    black_box(b.pdf(Vec3A::Z, black_box(wo), wi));
                }
            })
        });
    }
    g.finish();
}

fn lights_and_paths(c: &mut Criterion) {
    let scene = Scene::cornell_box();
    let lights = Lights::new(&scene);
    let mut g = c.benchmark_group("integrator");
    g.throughput(Throughput::Elements(N));
    g.bench_function("light-sample", |bench| {
        let mut rng = Rng::for_stream(2, 0, 0);
        let x = Vec3A::new(200.0, 10.0, 300.0);
        bench.iter(|| {
            for _ in 0..N {
                black_box(lights.sample(x, rng.next_f32(), rng.next_f32(), rng.next_f32()));
            }
        })
    });
    let tracer = PathTracer::new(&scene, 0);
    let cam = Camera::new(&scene.camera, 64, 64);
    let mut backends = vec![Backend::Bvh];
    if radiant::accel::embree::AVAILABLE {
        backends.push(Backend::Embree);
    }
    for backend in backends {
        let (acc, _) = build(&scene, &BuildOptions::new(backend)).unwrap();
        g.bench_function(format!("path/{backend:?}").to_lowercase(), |bench| {
            let mut rng = Rng::for_stream(3, 0, 0);
            bench.iter(|| {
                for i in 0..N {
                    let ray = cam.ray((i % 64) as f32 + 0.5, ((i / 64) % 64) as f32 + 0.5);
                    let first = acc.intersect(&ray, 0.0, f32::INFINITY);
                    black_box(tracer.li(
                        &scene,
                        &lights,
                        acc.as_ref(),
                        ray,
                        first,
                        &mut radiant::sampler::Sampler::Independent(&mut rng),
                    ));
                }
            })
        });
    }
    g.finish();
}

fn config() -> Criterion {
    Criterion::default()
        .sample_size(15)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1))
}

criterion_group! { name = benches; config = config(); targets = bsdfs, lights_and_paths }
criterion_main!(benches);
