//! Where methods fail: estimators, roulette, watertightness, large and small coordinates.
//! docs/stability.md records the measurements these tests guard.

mod common;
use common::{backends, rel_mse, render_with};
use glam::Vec3A;
use radiant::accel::embree::QuadMode;
use radiant::accel::{self, Backend, BuildOptions, Intersector};
use radiant::film::Film;
use radiant::geometry::{Quad, Ray, Triangle};
use radiant::integrator::Estimator;
use radiant::render::{render, RenderOptions};
use radiant::rng::Rng;
use radiant::scene::Scene;

fn scene(name: &str) -> Scene {
    Scene::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name)).unwrap()
}

/// Mean of layer `k` (or the beauty for k = 3) over all pixels and channels.
fn image_mean(film: &Film, k: usize) -> f64 {
    let px = if k == 3 { film.beauty() } else { film.layer(k) };
    px.iter().map(|c| (c.x + c.y + c.z) as f64).sum::<f64>() / (3 * px.len()) as f64
}

/// Image means of `runs` independent renders: (mean, standard error of the mean).
fn mean_and_se(scene: &Scene, opts: &RenderOptions, k: usize, runs: u64) -> (f64, f64) {
    let (acc, _) = accel::build(scene, &BuildOptions::new(Backend::default_available())).unwrap();
    let m: Vec<f64> = (0..runs)
        .map(|seed| image_mean(&render(scene, acc.as_ref(), &RenderOptions { seed, ..*opts }).unwrap(), k))
        .collect();
    let mean = m.iter().sum::<f64>() / runs as f64;
    let var = m.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (runs - 1) as f64;
    (mean, (var / runs as f64).sqrt())
}

/// Welch's t between two (mean, se) estimates from 8 runs each (≈ 14 degrees of freedom):
/// |t| > 6 has probability below 5e-5 when the means are equal.
fn assert_same_mean(what: &str, a: (f64, f64), b: (f64, f64)) {
    let t = (a.0 - b.0) / (a.1 * a.1 + b.1 * b.1).sqrt().max(1e-12);
    assert!(t.abs() < 6.0, "{what}: {:.6} ± {:.6} vs {:.6} ± {:.6} (t = {t:.2})", a.0, a.1, b.0, b.1);
}

#[test]
fn light_bsdf_and_mis_estimators_agree_in_expectation() {
    // Each technique where its variance is finite enough for a t-test over 8 seeds: BRDF
    // sampling of the 1 cm light of both.toml is so heavy-tailed (most runs never hit it) that
    // the spread of 8 runs says nothing about its mean, so there only light sampling is
    // compared.
    let cases = [
        ("stability/both.toml", vec![Estimator::Light]),
        ("stability/glossy_big_light.toml", vec![Estimator::Light, Estimator::Bsdf]),
        ("cornell_glossy.toml", vec![Estimator::Light, Estimator::Bsdf]),
    ];
    for (name, estimators) in cases {
        let s = scene(name);
        let base = RenderOptions { width: 24, height: 18, spp: 32, ..Default::default() };
        let mis = mean_and_se(&s, &base, 1, 8);
        for est in estimators {
            let other = mean_and_se(&s, &RenderOptions { estimator: est, ..base }, 1, 8);
            assert_same_mean(&format!("{name} direct layer, {est:?} vs MIS"), other, mis);
        }
    }
}

#[test]
fn sobol_and_independent_samplers_agree_in_expectation() {
    // Stratification must not move the mean of any layer: the Cornell box, and the glossy
    // box (Phong lobes, with the lobe choice among the independent numbers). 8 seeds each
    // way; 8 comparisons at |t| < 6 (p < 5e-5 each) keep the family's false alarms < 4e-4.
    use radiant::sampler::SamplerKind;
    for (name, s) in [("cornell box", Scene::cornell_box()), ("glossy box", scene("cornell_glossy.toml"))] {
        let (acc, _) = accel::build(&s, &BuildOptions::new(Backend::default_available())).unwrap();
        let stats = |sampler| {
            let m: Vec<[f64; 4]> = (0..8u64)
                .map(|seed| {
                    let opts = RenderOptions { width: 24, height: 18, spp: 32, seed, sampler, ..Default::default() };
                    let film = render(&s, acc.as_ref(), &opts).unwrap();
                    std::array::from_fn(|k| image_mean(&film, k))
                })
                .collect();
            std::array::from_fn::<_, 4, _>(|k| {
                let mean = m.iter().map(|x| x[k]).sum::<f64>() / 8.0;
                let var = m.iter().map(|x| (x[k] - mean).powi(2)).sum::<f64>() / 7.0;
                (mean, (var / 8.0).sqrt())
            })
        };
        let (sobol, independent) = (stats(SamplerKind::Sobol), stats(SamplerKind::Independent));
        for (k, layer) in ["emitted", "direct", "indirect", "beauty"].iter().enumerate() {
            assert_same_mean(&format!("{name}, {layer}: sobol vs independent"), sobol[k], independent[k]);
        }
    }
}

#[test]
fn russian_roulette_leaves_the_mean_unchanged() {
    // Against paths cut only at depth 40, where the Cornell box's albedo leaves < 1e-6 of the
    // light: the truncation bias is far below the test's resolution.
    let s = Scene::cornell_box();
    let fixed = RenderOptions { width: 16, height: 16, spp: 32, max_depth: 40, rr_depth: None, ..Default::default() };
    // The indirect layer: roulette from depth ≤ 3 acts on it alone, and it is free of the
    // emitted layer's noise.
    let reference = mean_and_se(&s, &fixed, 2, 8);
    for rr in [1, 3] {
        let with = mean_and_se(&s, &RenderOptions { rr_depth: Some(rr), ..fixed }, 2, 8);
        assert_same_mean(&format!("indirect layer, roulette from depth {rr}"), with, reference);
    }
}

/// A closed cube [-1, 1]³ with each face cut into n×n quads (or 2n² triangles).
fn closed_cube(n: usize, triangles: bool) -> Scene {
    let mut s = Scene::from_toml(
        "[camera]\nposition = [0, 0, 0]\nlook_at = [0, 0, 1]\nfov_y = 40\n[materials.m]\ntype = \"lambert\"\nemission = [1, 1, 1]\n[[triangles]]\nmaterial = \"m\"\nvertices = [[9, 9, 9], [10, 9, 9], [9, 10, 9]]\n",
        "cube",
    )
    .unwrap();
    s.triangles.clear();
    s.triangle_materials.clear();
    for axis in 0..3 {
        for side in [-1.0f32, 1.0] {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let p = |a: usize, b: usize| {
                let mut c = [0.0f32; 3];
                c[axis] = side;
                c[u] = -1.0 + 2.0 * a as f32 / n as f32;
                c[v] = -1.0 + 2.0 * b as f32 / n as f32;
                Vec3A::from(c)
            };
            for a in 0..n {
                for b in 0..n {
                    let q = [p(a, b), p(a + 1, b), p(a + 1, b + 1), p(a, b + 1)];
                    if triangles {
                        s.triangles.push(Triangle::new(q[0], q[1], q[2]));
                        s.triangles.push(Triangle::new(q[0], q[2], q[3]));
                        s.triangle_materials.extend([0, 0]);
                    } else {
                        s.quads.push(Quad::new(q));
                        s.quad_materials.push(0);
                    }
                }
            }
        }
    }
    s
}

/// Rays from random points inside the cube, aimed at the shared edges and vertices of the
/// faces' grid (where rounding could open a gap) half of the time; returns the escapes.
fn escapes(acc: &dyn Intersector, n: usize, rays: usize, seed: u64) -> usize {
    use rayon::prelude::*;
    (0..rays / 10_000)
        .into_par_iter()
        .map(|chunk| {
            let mut rng = Rng::for_stream(seed, chunk as u32, 0);
            let mut lost = 0;
            for _ in 0..10_000 {
                let o = Vec3A::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 1.8 - Vec3A::splat(0.9);
                // A target on a face, snapped to a grid line in one or both coordinates.
                let mut t = [rng.next_f32() * 2.0 - 1.0, rng.next_f32() * 2.0 - 1.0, rng.next_f32() * 2.0 - 1.0];
                let axis = (rng.next_f32() * 3.0) as usize % 3;
                t[axis] = if rng.next_f32() < 0.5 { -1.0 } else { 1.0 };
                let snap = |x: f32| -1.0 + 2.0 * ((x + 1.0) * 0.5 * n as f32).round() / n as f32;
                let k = rng.next_f32();
                if k < 0.5 {
                    t[(axis + 1) % 3] = snap(t[(axis + 1) % 3]);
                }
                if k < 0.25 {
                    t[(axis + 2) % 3] = snap(t[(axis + 2) % 3]);
                }
                let d = (Vec3A::from(t) - o).normalize();
                if acc.intersect(&Ray { o, d }, 0.0, f32::INFINITY).is_none() {
                    lost += 1;
                }
            }
            lost
        })
        .sum()
}

#[test]
fn closed_meshes_are_watertight_on_every_backend() {
    // 1e7 rays per mesh and backend from inside a closed cube, half of them aimed exactly at
    // the shared edges and vertices of its faces' 8×8 grid.
    let n = 8;
    for triangles in [false, true] {
        let kind = if triangles { "triangles" } else { "quads" };
        let s = closed_cube(n, triangles);
        let bvh = accel::bvh::Bvh::build(&s);
        let lost = escapes(&bvh, n, 10_000_000, 1);
        eprintln!("bvh {kind}: {lost} of 1e7 rays escaped");
        assert_eq!(lost, 0, "bvh {kind}");
        if !accel::embree::AVAILABLE {
            continue;
        }
        let mut counts = [0usize; 2];
        for (i, robust) in [true, false].into_iter().enumerate() {
            let mut opts = BuildOptions::new(Backend::Embree);
            opts.embree.robust = robust;
            // Quads in radiant's user geometry at both settings (without the flag they
            // default to Embree's quads or triangles, measured below).
            opts.embree.quads = Some(QuadMode::User);
            let (acc, _) = accel::build(&s, &opts).unwrap();
            counts[i] = escapes(acc.as_ref(), n, 10_000_000, 1);
            eprintln!("embree {kind}, robust {robust}: {} of 1e7 rays escaped", counts[i]);
        }
        if triangles {
            // Embree's own triangle test, even with RTC_SCENE_FLAG_ROBUST, lets a few rays
            // aimed exactly at vertices through (measured: 31 of 1e7, all at vertices; see
            // docs/stability.md). Bound it so a regression shows.
            assert!(counts[0] <= 100, "embree triangles, robust: {} escapes", counts[0]);
            // Those were the CPU's default; both of Embree's own forms by name too, for the
            // table, bounded alike: two triangles a quad (`--triangles pairs`, whose
            // diagonals lie inside one primitive) and one each (`--triangles native`).
            for mode in [radiant::accel::embree::TriangleMode::Pairs, radiant::accel::embree::TriangleMode::Native] {
                for robust in [true, false] {
                    let mut opts = BuildOptions::new(Backend::Embree);
                    (opts.embree.robust, opts.embree.quads) = (robust, Some(QuadMode::User));
                    opts.embree.triangles = Some(mode);
                    let (acc, _) = accel::build(&s, &opts).unwrap();
                    let lost = escapes(acc.as_ref(), n, 10_000_000, 1);
                    eprintln!("embree triangles {mode:?}, robust {robust}: {lost} of 1e7 rays escaped");
                    assert!(!robust || lost <= 100, "embree triangles {mode:?}, robust: {lost} escapes");
                }
            }
            // `--triangles user`: radiant's watertight test inside Embree's traversal.
            let mut opts = BuildOptions::new(Backend::Embree);
            opts.embree.triangles = Some(radiant::accel::embree::TriangleMode::User);
            let (acc, _) = accel::build(&s, &opts).unwrap();
            let lost = escapes(acc.as_ref(), n, 10_000_000, 1);
            eprintln!("embree user triangles: {lost} of 1e7 rays escaped");
            assert_eq!(lost, 0, "embree user triangles");
        } else {
            // Quads run radiant's own test in Embree's callbacks: none may escape.
            assert_eq!(counts, [0, 0], "embree quads");
            // `--no-robust`'s defaults for quads, Embree's own quads with its AVX-512 kernels
            // and two Embree triangles each elsewhere: their rays slip through shared edges
            // as Embree's triangles' do (docs/stability.md). Printed for the table; what it
            // asserts is that the defaults are what the flag documents.
            let mut opts = BuildOptions::new(Backend::Embree);
            assert_eq!(opts.embree.quad_mode(16), QuadMode::User);
            opts.embree.robust = false;
            assert_eq!(opts.embree.quad_mode(16), QuadMode::Native);
            assert_eq!(opts.embree.quad_mode(8), QuadMode::Triangles);
            assert_eq!(opts.embree.quad_mode(4), QuadMode::Triangles);
            // With the flag too, for the table (`--quads native|triangles` keep it).
            for (mode, robust) in
                [QuadMode::Triangles, QuadMode::Native].into_iter().flat_map(|m| [(m, false), (m, true)])
            {
                opts.embree.quads = Some(mode);
                opts.embree.robust = robust;
                let (acc, _) = accel::build(&s, &opts).unwrap();
                let lost = escapes(acc.as_ref(), n, 10_000_000, 1);
                eprintln!("embree quads {mode:?}, robust {robust}: {lost} of 1e7 rays escaped");
            }
        }
    }
}

#[test]
fn small_closed_meshes_are_watertight_on_the_flat_backend() {
    // The flat backend takes scenes of at most 64 pieces: a cube of 3×3 quads a face (54
    // parallelograms) and of 2×2×2 triangles a face (48), 1e7 rays each, half of them aimed
    // exactly at the shared edges and vertices of the faces' grid. Its edge margin makes
    // neighbours overlap, so none may escape.
    for (n, triangles) in [(3, false), (2, true)] {
        let s = closed_cube(n, triangles);
        let (acc, _) = accel::build(&s, &BuildOptions::new(Backend::Flat)).unwrap();
        let lost = escapes(acc.as_ref(), n, 10_000_000, 1);
        assert_eq!(lost, 0, "flat, {n}x{n} {}", if triangles { "triangles" } else { "quads" });
    }
}

/// `s` moved far from the origin and shrunk, where fixed ray offsets would fail.
fn moved_and_scaled(s: &Scene) -> [(&'static str, Scene); 2] {
    [("translated by 1e5", s.transformed(|p| p + Vec3A::splat(1e5))), ("scaled by 1e-3", s.transformed(|p| p * 1e-3))]
}

#[test]
fn translated_and_scaled_scenes_render_the_same_image() {
    // The Cornell box moved by 1e5 and shrunk by 1e-3: no acne (darker) and no leaks
    // (brighter). Statistic: relMSE against the original, which must stay within 1.5× the
    // relMSE of two independent renders of the original (≈ 1 when only noise differs).
    let s = Scene::cornell_box();
    let (w, h, spp) = (48, 48, 64);
    for b in backends() {
        let original = render_with(&s, b, w, h, spp, 1, 0, 0);
        let again = render_with(&s, b, w, h, spp, 2, 0, 0);
        let noise = rel_mse(&again.beauty(), &original.beauty());
        for (what, moved) in moved_and_scaled(&s) {
            let img = render_with(&moved, b, w, h, spp, 3, 0, 0);
            let e = rel_mse(&img.beauty(), &original.beauty());
            eprintln!("{b:?} {what}: relMSE {e:.3e}, two renders of the original {noise:.3e}");
            assert!(e < 1.5 * noise, "{b:?} {what}: relMSE {e:e} against noise {noise:e}");
        }
    }
    // The same without RTC_SCENE_FLAG_ROBUST (`--no-robust`: quads as Embree's quads or as
    // its triangles, by the CPU, whose own tests decide the hits: both are rendered here),
    // against the robust user geometry's original.
    if accel::embree::AVAILABLE {
        let original = render_with(&s, Backend::Embree, w, h, spp, 1, 0, 0);
        let again = render_with(&s, Backend::Embree, w, h, spp, 2, 0, 0);
        let noise = rel_mse(&again.beauty(), &original.beauty());
        let mut opts = BuildOptions::new(Backend::Embree);
        opts.embree.robust = false;
        for ((what, moved), quads) in
            moved_and_scaled(&s).iter().flat_map(|m| [QuadMode::Native, QuadMode::Triangles].map(|q| (m, q)))
        {
            opts.embree.quads = Some(quads);
            let (acc, _) = accel::build(moved, &opts).unwrap();
            let ro = RenderOptions { width: w, height: h, spp, seed: 3, ..Default::default() };
            let img = render(moved, acc.as_ref(), &ro).unwrap();
            let e = rel_mse(&img.beauty(), &original.beauty());
            eprintln!(
                "embree, not robust, quads {quads:?}, {what}: relMSE {e:.3e}, two renders of the original {noise:.3e}"
            );
            assert!(
                e < 1.5 * noise,
                "embree, not robust, quads {quads:?}, {what}: relMSE {e:e} against noise {noise:e}"
            );
        }
    }
    // And the image means, per layer, by a t-test over 8 seeds (a leak or acne of a few
    // percent of the light moves them by many standard errors).
    let opts = RenderOptions { width: 32, height: 32, spp: 16, ..Default::default() };
    for k in 0..4 {
        let reference = mean_and_se(&s, &opts, k, 8);
        for (what, moved) in moved_and_scaled(&s) {
            assert_same_mean(&format!("{what}, layer {k}"), mean_and_se(&moved, &opts, k, 8), reference);
        }
    }
}

#[test]
fn mis_is_never_much_worse_than_the_better_single_estimator() {
    // Per sample (no timing in tests): relMSE of the direct layer against a 4096-spp MIS
    // reference, where light sampling fails (glossy floor, large light), where BRDF sampling
    // fails (tiny light), and both. MIS must stay within 1.2× of the better technique; each
    // failing technique is far worse there (measured in docs/stability.md).
    for name in ["glossy_big_light", "tiny_light", "both"] {
        let s = scene(&format!("stability/{name}.toml"));
        let base = RenderOptions { width: 32, height: 24, spp: 64, max_depth: 1, ..Default::default() };
        let (acc, _) = accel::build(&s, &BuildOptions::new(Backend::default_available())).unwrap();
        let run = |o: RenderOptions| render(&s, acc.as_ref(), &o).unwrap().layer(1);
        let reference = run(RenderOptions { spp: 4096, seed: 99, ..base });
        let err = |est| rel_mse(&run(RenderOptions { estimator: est, seed: 1, ..base }), &reference);
        let (light, bsdf, mis) = (err(Estimator::Light), err(Estimator::Bsdf), err(Estimator::Mis));
        eprintln!("{name}: relMSE light {light:.3e}, bsdf {bsdf:.3e}, mis {mis:.3e}");
        assert!(mis <= 1.2 * light.min(bsdf), "{name}: mis {mis:e}, light {light:e}, bsdf {bsdf:e}");
    }
}
