//! The wavefront schedule against the scalar reference: the same stages over a batch of paths
//! must give the same image.

mod common;
use common::{backends, backends_for};
use radiant::accel::{self, Backend};
use radiant::film::Film;
use radiant::integrator::{Estimator, Integrator};
use radiant::render::{render, RenderOptions};
use radiant::sampler::SamplerKind;
use radiant::scene::Scene;

fn scene(name: &str) -> Scene {
    Scene::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name)).unwrap()
}

/// The PLY box with its Phong torus made Lambertian: a plain scene (`PathTracer::fused`) with
/// vertex normals, whose shading normals and lifted shadow origins the fused turn must take.
fn lambertian_ply() -> Scene {
    lambertian("cornell_ply.toml")
}

/// The scene file with every Phong material made Lambertian (of the same kd), so that it takes
/// the fused turn.
fn lambertian(file: &str) -> Scene {
    use radiant::bsdf::{Bsdf, Lambert};
    let mut s = scene(file);
    for m in &mut s.materials {
        if let Bsdf::Phong(p) = m.bsdf {
            m.bsdf = Bsdf::Lambert(Lambert { kd: p.kd });
        }
    }
    s
}

fn render_opts(scene: &Scene, backend: Backend, opts: &RenderOptions) -> Film {
    let (accel, _) = accel::build(scene, &accel::BuildOptions::new(backend)).expect("accelerator");
    render(scene, accel.as_ref(), opts).expect("render")
}

/// With the Sobol sampler each path draws the same numbers in either schedule, so every
/// setting that changes what a path does must give the same sums bit for bit.
#[test]
fn wavefront_equals_scalar_bit_for_bit_with_sobol() {
    let base = RenderOptions { width: 40, height: 36, spp: 20, seed: 3, threads: 2, ..Default::default() };
    let variants: Vec<(&str, RenderOptions)> = vec![
        ("default", base),
        ("light estimator", RenderOptions { estimator: Estimator::Light, ..base }),
        ("bsdf estimator", RenderOptions { estimator: Estimator::Bsdf, ..base }),
        ("max depth 2, no roulette", RenderOptions { max_depth: 2, rr_depth: None, ..base }),
        ("roulette from 1", RenderOptions { rr_depth: Some(1), ..base }),
        ("crop", RenderOptions { crop: Some(radiant::film::Window { x0: 5, y0: 17, x1: 33, y1: 30 }), ..base }),
    ];
    // The built-in box (rotated blocks), Mitsuba's (one-sided BSDFs), point lights with
    // mirror sampling in glossy quads, a mesh with vertex normals (glossy, and Lambertian:
    // the fused turn's smooth vertices), and two area lights over a Phong panel (where light
    // samples and bounces both draw their choices).
    let scenes = [
        ("built-in", Scene::cornell_box()),
        ("mitsuba", scene("mitsuba_cornell_box.toml")),
        ("glossy point", scene("cornell_glossy_point.toml")),
        ("ply", scene("cornell_ply.toml")),
        ("ply, Lambertian", lambertian_ply()),
        ("two lights", scene("stability/both.toml")),
        ("two lights, Lambertian", lambertian("stability/both.toml")),
    ];
    for (name, s) in &scenes {
        for b in backends_for(s) {
            for (what, opts) in &variants {
                let scalar = render_opts(s, b, &RenderOptions { integrator: Integrator::Scalar, ..*opts });
                let wave = render_opts(s, b, &RenderOptions { integrator: Integrator::Wavefront, ..*opts });
                assert!(scalar.sums() == wave.sums(), "{name} {b:?} {what}: wavefront and scalar differ");
                assert_eq!(scalar.discarded, wave.discarded);
            }
        }
    }
}

/// Mean of each layer's luminance over the image.
fn layer_means(film: &Film) -> [f64; 3] {
    std::array::from_fn(|k| {
        let l = film.layer(k);
        l.iter().map(|c| radiant::luminance(*c) as f64).sum::<f64>() / l.len() as f64
    })
}

/// With independent numbers the shared stream is drawn in another order, so the images differ
/// pixel by pixel but not in expectation: Welch's t of the per-layer image means over 16 seeds
/// each (30 degrees of freedom) stays within 4.5 (two-sided p ≈ 1e-4 per layer and scene, 6
/// comparisons). The test has power: each difference's standard error is under 1% of its
/// mean (0.2% for the direct layer, 0.5% for the indirect), so a schedule that lost or doubled
/// 5% of any layer (1% of the direct light) would exceed the bound.
#[test]
fn wavefront_and_scalar_agree_in_mean_with_independent_numbers() {
    const SEEDS: u64 = 16;
    // Bounds on the standard error of each layer's difference, relative to its mean.
    const POWER: [f64; 3] = [0.01, 0.002, 0.005];
    for (name, s) in [("built-in", Scene::cornell_box()), ("mitsuba", scene("mitsuba_cornell_box.toml"))] {
        let b = *backends().last().unwrap();
        let means = |integrator: Integrator| -> Vec<[f64; 3]> {
            (0..SEEDS)
                .map(|seed| {
                    let opts = RenderOptions {
                        width: 64,
                        height: 64,
                        spp: 16,
                        seed,
                        threads: 2,
                        sampler: SamplerKind::Independent,
                        integrator,
                        ..Default::default()
                    };
                    layer_means(&render_opts(&s, b, &opts))
                })
                .collect()
        };
        let (a, w) = (means(Integrator::Scalar), means(Integrator::Wavefront));
        for k in 0..3 {
            let stats = |v: &[[f64; 3]]| {
                let m = v.iter().map(|x| x[k]).sum::<f64>() / v.len() as f64;
                let var = v.iter().map(|x| (x[k] - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
                (m, var / v.len() as f64)
            };
            let ((ma, va), (mw, vw)) = (stats(&a), stats(&w));
            let se = (va + vw).sqrt();
            let t = (ma - mw) / se;
            assert!(ma > 0.0 && se < POWER[k] * ma, "{name} layer {k}: standard error {se:.3e} of mean {ma:.4e}");
            assert!(t.abs() < 4.5, "{name} layer {k}: scalar {ma:.5e}, wavefront {mw:.5e}, t = {t:.2}");
        }
        // The two schedules draw the stream in another order: the images are not the same.
        assert_ne!(a, w, "{name}: independent numbers should be drawn in another order");
    }
}

/// The fused turn (`PathTracer::fuse`, what plain scenes run) against the
/// same batch stage by stage: the same operations, so the same layers bit for bit, for every
/// estimator it takes, roulette from the first vertex, and a depth bound; on the plain scenes
/// (Mitsuba's one-sided box, the built-in box with its rotated blocks, a mesh with vertex
/// normals), with both Embree settings and the BVH.
#[test]
fn fused_turns_equal_the_stages_bit_for_bit() {
    use radiant::camera::Camera;
    use radiant::integrator::PathTracer;
    use radiant::light::Lights;
    use radiant::sampler::{Lanes, PixelSeeds, Sobol};
    for (name, s) in [
        ("mitsuba", scene("mitsuba_cornell_box.toml")),
        ("built-in", Scene::cornell_box()),
        ("ply, Lambertian", lambertian_ply()),
        // Two lights: each lane's own choice, where one light is every lane's.
        ("two lights, Lambertian", lambertian("stability/both.toml")),
    ] {
        let lights = Lights::new(&s);
        let cam = Camera::new(&s.camera, 64, 64);
        // Two sample indices of every pixel of the image, in batches of a 16x16 tile.
        let seeds: Vec<PixelSeeds> = (0..64 * 64).map(|i| PixelSeeds::new(5, i % 64, i / 64, 0)).collect();
        for b in backends_for(&s) {
            for robust in [true, false] {
                let mut o = accel::BuildOptions::new(b);
                o.embree.robust = robust;
                let (acc, _) = accel::build(&s, &o).expect("accelerator");
                for (what, estimator, rr, depth) in [
                    ("mis", Estimator::Mis, Some(5), 0),
                    ("light", Estimator::Light, Some(5), 0),
                    ("roulette from 1", Estimator::Mis, Some(1), 0),
                    ("depth 3, no roulette", Estimator::Mis, None, 3),
                ] {
                    let mut fused = PathTracer::new(&s, depth);
                    (fused.estimator, fused.rr_depth) = (estimator, rr);
                    let mut staged = fused.clone();
                    staged.fuse = false;
                    for tile in 0..16u32 {
                        let pixels: Vec<u32> =
                            (0..256).map(|i| (tile / 4 * 16 + i / 16) * 64 + tile % 4 * 16 + i % 16).collect();
                        for index in 0..2 {
                            let lanes = || {
                                Lanes::Sobol(pixels.iter().map(|&p| Sobol::new(&seeds[p as usize], index)).collect())
                            };
                            let mut rng = lanes();
                            let mut jitter = Vec::new();
                            rng.pixel_all(pixels.len(), &mut jitter);
                            let rays: Vec<_> = pixels
                                .iter()
                                .zip(&jitter)
                                .map(|(&p, &(jx, jy))| cam.ray((p % 64) as f32 + jx, (p / 64) as f32 + jy))
                                .collect();
                            let mut hits = vec![None; rays.len()];
                            acc.intersect_coherent(&rays, &mut hits);
                            let mut a = vec![[radiant::Color::ZERO; 3]; rays.len()];
                            let mut z = a.clone();
                            fused.li_batch(&s, &lights, acc.as_ref(), &rays, &hits, &mut lanes(), &mut a);
                            staged.li_batch(&s, &lights, acc.as_ref(), &rays, &hits, &mut lanes(), &mut z);
                            assert!(a == z, "{name} {b:?} robust {robust} {what}: tile {tile}, index {index}");
                        }
                    }
                }
            }
        }
    }
}
