//! The integrator's hot pieces, so a regression shows in `cargo bench`: BRDF sample and eval,
//! light sampling, one full camera path in the default scene, and the wavefront's stages on a
//! fixed batch (a tile of camera rays in Mitsuba's Cornell box), and an adaptive render's
//! allocation of a megapixel's counts.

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
    let mut backends = vec![Backend::Bvh, Backend::Flat];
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

/// The wavefront's stages, each on the same batch: 256 camera rays of the tile at the centre
/// of Mitsuba's Cornell box (256×256), Sobol sample 0, advanced to the stage by the stages
/// before it; and the whole batch, wavefront against one path at a time. The bounce rays'
/// trace and the whole batch also without the robust flag, where they go in packets, and on
/// the flat backend.
fn wavefront(c: &mut Criterion) {
    use radiant::integrator::wavefront::Batch;
    use radiant::sampler::{Lanes, PixelSeeds, Sobol};
    let scene =
        Scene::load(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/mitsuba_cornell_box.toml")))
            .expect("scenes/mitsuba_cornell_box.toml");
    let lights = Lights::new(&scene);
    let tracer = PathTracer::new(&scene, 0);
    let backend = if radiant::accel::embree::AVAILABLE { Backend::Embree } else { Backend::Bvh };
    let (acc, _) = build(&scene, &BuildOptions::new(backend)).unwrap();
    let acc = acc.as_ref();
    // Without the robust flag the quads are Embree's triangles, and bounce rays go in packets.
    let mut fast = BuildOptions::new(backend);
    fast.embree.robust = false;
    let (acc_fast, _) = build(&scene, &fast).unwrap();
    let acc_fast = acc_fast.as_ref();
    // And the flat backend, the default for this scene (no tree, 16 rays a step).
    let (acc_flat, _) = build(&scene, &BuildOptions::new(Backend::Flat)).unwrap();
    let acc_flat = acc_flat.as_ref();
    let cam = Camera::new(&scene.camera, 256, 256);
    let (x0, y0) = (128, 128);
    let seeds: Vec<PixelSeeds> = (0..256).map(|i| PixelSeeds::new(0, x0 + i % 16, y0 + i / 16, 0)).collect();
    let lanes = || Lanes::Sobol(seeds.iter().map(|p| Sobol::new(p, 0)).collect());
    let mut rng = lanes();
    let rays: Vec<_> = (0..256)
        .map(|i| {
            let (jx, jy) = rng.with(i, |r| r.pixel());
            cam.ray((x0 + i as u32 % 16) as f32 + jx, (y0 + i as u32 / 16) as f32 + jy)
        })
        .collect();
    let mut hits = vec![None; 256];
    for (r, h) in rays.chunks(16).zip(hits.chunks_mut(16)) {
        acc.intersect_coherent(r, h);
    }
    // The batch before each stage of the first vertex, and the numbers as they stand there.
    let mut b = Batch::default();
    b.begin(&rays, &hits);
    let before_arrive = b.clone();
    tracer.stage_arrive(&scene, &lights, &mut b);
    let before_light = b.clone();
    let mut rng = lanes();
    tracer.stage_light(&scene, &lights, &mut rng, &mut b);
    let before_shadows = b.clone();
    tracer.stage_shadows(acc, &mut b);
    tracer.stage_points(&scene, &lights, acc, &mut rng, &mut b);
    let before_bounce = b.clone();
    tracer.stage_bounce(&scene, &lights, &mut rng, &mut b);
    let before_trace = b.clone();

    let mut g = c.benchmark_group("wavefront");
    g.throughput(Throughput::Elements(before_arrive.live() as u64));
    // Each run restores the batch into buffers that earlier runs grew, as the renderer's
    // per-thread batch is; only the stage is timed.
    let stage = |name: &str, g: &mut criterion::BenchmarkGroup<_>, from: &Batch, run: &dyn Fn(&mut Batch)| {
        let mut work = from.clone();
        g.bench_function(name, |bench| {
            bench.iter_custom(|iters| {
                let mut t = Duration::ZERO;
                for _ in 0..iters {
                    work.copy_from(from);
                    let start = std::time::Instant::now();
                    run(&mut work);
                    t += start.elapsed();
                }
                t
            })
        });
    };
    stage("arrive", &mut g, &before_arrive, &|b| tracer.stage_arrive(&scene, &lights, b));
    stage("light", &mut g, &before_light, &|b| tracer.stage_light(&scene, &lights, &mut lanes(), b));
    stage("shadows", &mut g, &before_shadows, &|b| tracer.stage_shadows(acc, b));
    stage("bounce", &mut g, &before_bounce, &|b| tracer.stage_bounce(&scene, &lights, &mut lanes(), b));
    stage("trace", &mut g, &before_trace, &|b| tracer.stage_trace(acc, b));
    stage("trace/no-robust", &mut g, &before_trace, &|b| tracer.stage_trace(acc_fast, b));
    stage("trace/flat", &mut g, &before_trace, &|b| tracer.stage_trace(acc_flat, b));
    stage("shadows/flat", &mut g, &before_shadows, &|b| tracer.stage_shadows(acc_flat, b));
    // arrive, light and bounce in one pass: what this plain scene runs in place of the three.
    stage("fused", &mut g, &before_arrive, &|b| assert!(tracer.stage_fused(&scene, &lights, &mut lanes(), b)));
    let mut staged = tracer.clone();
    staged.fuse = false;
    let mut out = vec![[Color::ZERO; 3]; 256];
    g.bench_function("batch/wavefront", |bench| {
        bench.iter(|| tracer.li_batch(&scene, &lights, acc, &rays, &hits, &mut lanes(), black_box(&mut out)))
    });
    g.bench_function("batch/wavefront-no-robust", |bench| {
        bench.iter(|| tracer.li_batch(&scene, &lights, acc_fast, &rays, &hits, &mut lanes(), black_box(&mut out)))
    });
    g.bench_function("batch/wavefront-flat", |bench| {
        bench.iter(|| tracer.li_batch(&scene, &lights, acc_flat, &rays, &hits, &mut lanes(), black_box(&mut out)))
    });
    g.bench_function("batch/staged-no-robust", |bench| {
        bench.iter(|| staged.li_batch(&scene, &lights, acc_fast, &rays, &hits, &mut lanes(), black_box(&mut out)))
    });
    g.bench_function("batch/scalar", |bench| {
        bench.iter(|| {
            let mut rng = lanes();
            for (i, (r, h)) in rays.iter().zip(&hits).enumerate() {
                out[i] = rng.with(i, |s| tracer.li(&scene, &lights, acc, *r, *h, s));
            }
            black_box(&out);
        })
    });
    g.finish();
}

/// An adaptive render's allocation of a 1024×1024 image's counts (what every `--adaptive`
/// render does at least twice: its counts, and the counts its reported error stands in for),
/// from a pilot's errors that vary smoothly across the image and from pixel to pixel.
fn adaptive(c: &mut Criterion) {
    use radiant::render::adaptive::{allocate, CAP, OWN_WEIGHT};
    let (w, h) = (1024u32, 1024u32);
    let mut rng = Rng::for_stream(3, 0, 0);
    let v: Vec<f64> = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f64 / w as f64, (i / w) as f64 / h as f64);
            (1e-3 + 1e-2 * (x * y) + 5e-3 * (6.0 * x).sin().abs()) * (0.2 + rng.next_f32() as f64)
        })
        .collect();
    let mut g = c.benchmark_group("adaptive");
    g.throughput(Throughput::Elements((w * h) as u64));
    for own in [0.0, OWN_WEIGHT] {
        g.bench_function(format!("allocate-1024x1024/own-{own}"), |bench| {
            bench.iter(|| black_box(allocate(w, h, black_box(&v), 16, 64, 64 * CAP, own)))
        });
    }
    // The pilot's errors a target's mean is chosen by: 16 groups a pixel, with the halves.
    let fixed = |x: f64| (x * 2f64.powi(40)) as i128;
    let moments: Vec<[i128; radiant::film::MOMENTS]> = v
        .iter()
        .enumerate()
        .map(|(i, &e)| {
            let m = 0.2 + 0.1 * ((i % 97) as f64 / 97.0);
            let (sum, squares, half) = (16.0 * m, 16.0 * (m * m + e), 8.0 * m * (1.0 + e.sqrt()));
            std::array::from_fn(|k| fixed([sum, squares, half][k / 3]))
        })
        .collect();
    g.bench_function("prediction-errors-1024x1024", |bench| {
        bench.iter(|| black_box(radiant::render::adaptive::PredictionErrors::new(w, h, black_box(&moments), 16, true)))
    });
    g.finish();
}

fn config() -> Criterion {
    Criterion::default()
        .sample_size(15)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1))
}

criterion_group! { name = benches; config = config(); targets = bsdfs, lights_and_paths, wavefront, adaptive }
criterion_main!(benches);
