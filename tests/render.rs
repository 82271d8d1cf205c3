//! Properties of whole renders: determinism across thread counts, the layer split, depth.

mod common;
use common::{backends, backends_for, render_sampled, render_with, SAMPLERS};
use radiant::image_io::{read_exr, write_exr};
use radiant::scene::Scene;

#[test]
fn image_is_bit_identical_for_one_and_two_threads() {
    let scene = Scene::cornell_box();
    for b in backends() {
        for s in SAMPLERS {
            // 20 spp: one full block of 16 and a partial one, over 9 tiles cut by the image
            // edge. One thread traces a block a pass; two and four threads (fewer than 8
            // tiles each) trace both blocks in one pass: the same bits either way.
            let one = render_sampled(&scene, b, s, 40, 36, 20, 7, 1, 0);
            let two = render_sampled(&scene, b, s, 40, 36, 20, 7, 2, 0);
            assert!(one.sums() == two.sums(), "{b:?} {s:?}: 1 and 2 threads differ");
            let four = render_sampled(&scene, b, s, 40, 36, 20, 7, 4, 0);
            assert!(one.sums() == four.sums(), "{b:?} {s:?}: 1 and 4 threads differ");
            assert_eq!((one.spp, two.spp, four.spp), (20, 20, 20));
            let other_seed = render_sampled(&scene, b, s, 40, 36, 20, 8, 2, 0);
            assert_ne!(one.sums(), other_seed.sums(), "{b:?} {s:?}: the seed must change the image");
        }
    }
}

#[test]
fn layers_sum_to_beauty_in_the_exr() {
    let scene = Scene::cornell_box();
    let film = render_with(&scene, *backends().last().unwrap(), 32, 32, 8, 1, 0, 0);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("split.exr");
    write_exr(&path, &film, &[("spp".to_string(), film.spp.to_string())].into(), false).unwrap();
    let img = read_exr(&path).unwrap();
    assert_eq!(img.attributes.get("radiant:spp").map(String::as_str), Some("8"));
    let mut nonzero = [0usize; 3];
    for c in ["R", "G", "B"] {
        let beauty = &img.channels[c];
        let parts: Vec<&Vec<f32>> =
            ["emitted", "direct", "indirect"].iter().map(|l| &img.channels[&format!("{l}.{c}")]).collect();
        for i in 0..beauty.len() {
            let sum = parts[0][i] + parts[1][i] + parts[2][i];
            // Each layer is rounded to f32 once: the sum agrees to a few ulps of the beauty.
            assert!((sum - beauty[i]).abs() <= 4.0 * f32::EPSILON * beauty[i].abs().max(1e-30), "pixel {i} {c}");
            for (k, p) in parts.iter().enumerate() {
                nonzero[k] += (p[i] > 0.0) as usize;
            }
        }
    }
    // The camera sees the light (emitted), and every layer carries light somewhere.
    assert!(nonzero.iter().all(|&n| n > 0), "{nonzero:?}");
}

#[test]
fn max_depth_one_leaves_no_indirect_light() {
    let scene = Scene::cornell_box();
    for b in backends() {
        let film = render_with(&scene, b, 24, 24, 4, 1, 0, 1);
        assert!(film.layer(2).iter().all(|c| c.max_element() == 0.0), "{b:?}");
        assert!(film.layer(1).iter().any(|c| c.max_element() > 0.0), "{b:?}");
        // And depth 2 adds indirect light.
        let deeper = render_with(&scene, b, 24, 24, 4, 1, 0, 2);
        assert!(deeper.layer(2).iter().any(|c| c.max_element() > 0.0), "{b:?}");
    }
}

#[test]
fn shipped_scenes_render_without_nan() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    for name in [
        "cornell_box.toml",
        "cornell_glossy.toml",
        "cornell_mesh.toml",
        "cornell_ply.toml",
        "cornell_point.toml",
        "cornell_glossy_point.toml",
    ] {
        let scene = Scene::load(&dir.join(name)).unwrap();
        for b in backends_for(&scene) {
            let film = render_with(&scene, b, 32, 32, 16, 1, 0, 0);
            assert_eq!(film.discarded, 0, "{name} {b:?}");
            let mean: f32 = film.beauty().iter().map(|c| c.x + c.y + c.z).sum();
            assert!(mean.is_finite() && mean > 0.0, "{name} {b:?}");
        }
    }
}

#[test]
fn mesh_scene_keeps_cube_faces_as_quads() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell_mesh.toml");
    let scene = Scene::load(&path).unwrap();
    // 6 walls and light + 6 cube faces; the icosphere is 1280 triangles.
    assert_eq!(scene.quads.len(), 12);
    assert_eq!(scene.triangles.len(), 1280);
    assert!(scene
        .materials
        .iter()
        .any(|m| m.name == "meshes.mtl:glossy_blue" || m.name == "icosphere.obj:glossy_blue"));
}

#[test]
fn ply_scene_keeps_the_torus_quads_as_quads() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell_ply.toml");
    let scene = Scene::load(&path).unwrap();
    // 5 walls and the light + 48 × 24 torus quads (isosceles trapezoids: planar), no triangles.
    assert_eq!((scene.quads.len(), scene.triangles.len()), (6 + 48 * 24, 0));
    // Its vertex normals shade it smoothly.
    assert_eq!(scene.vertex_normals.len(), 48 * 24);
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings.summary());
}

/// Mitsuba's Cornell box read from Mitsuba XML renders as the TOML export of the loaded
/// Mitsuba scene does: the two differ less than two seeds of one, and their means agree to 0.1%.
#[test]
fn mitsuba_xml_cornell_box_renders_as_its_toml_export() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let xml = Scene::load(&dir.join("mitsuba_cornell_box.xml")).unwrap();
    let toml = Scene::load(&dir.join("mitsuba_cornell_box.toml")).unwrap();
    let rel = |x: &[radiant::Color], y: &[radiant::Color]| {
        x.iter()
            .zip(y)
            .map(|(p, q)| ((p - q) * (p - q)).element_sum() as f64 / (q.element_sum() as f64 / 3.0 + 1e-2).powi(2))
            .sum::<f64>()
            / y.len() as f64
    };
    let mean = |x: &[radiant::Color]| x.iter().map(|c| c.element_sum() as f64).sum::<f64>();
    for backend in backends() {
        let render = |s: &Scene, seed| {
            render_sampled(s, backend, radiant::sampler::SamplerKind::Sobol, 32, 32, 256, seed, 0, 0).beauty()
        };
        let (a, b, b2) = (render(&xml, 1), render(&toml, 1), render(&toml, 2));
        let (between, seeds) = (rel(&a, &b), rel(&b2, &b));
        println!(
            "{backend:?}: relMSE xml/toml {between:.3e}, between seeds {seeds:.3e}; means {} {}",
            mean(&a),
            mean(&b)
        );
        assert!(between <= seeds, "{backend:?}: xml against toml {between}, two seeds {seeds}");
        assert!((mean(&a) / mean(&b) - 1.0).abs() < 1e-3, "{backend:?}");
    }
}

#[test]
fn time_limited_render_equals_the_same_sample_count() {
    // Whatever count the budget reaches, the image is the one `--spp` gives at that count.
    use radiant::accel::{build, BuildOptions};
    use radiant::render::{render, RenderOptions};
    let scene = Scene::cornell_box();
    for (b, sampler) in backends().into_iter().flat_map(|b| SAMPLERS.map(|s| (b, s))) {
        let (acc, _) = build(&scene, &BuildOptions::new(b)).unwrap();
        let base = RenderOptions { width: 16, height: 16, sampler, ..Default::default() };
        let timed =
            render(&scene, acc.as_ref(), &RenderOptions { spp: 100_000, time_limit: Some(0.05), ..base }).unwrap();
        assert!(timed.spp >= 16 && timed.spp.is_multiple_of(16) && timed.spp < 100_000, "{b:?}: {} spp", timed.spp);
        let fixed = render(&scene, acc.as_ref(), &RenderOptions { spp: timed.spp, ..base }).unwrap();
        assert!(timed.sums() == fixed.sums(), "{b:?} {sampler:?}: time-limited and --spp {} differ", timed.spp);
    }
}

#[test]
fn mitsuba_cornell_box_export_keeps_mitsubas_geometry() {
    // scenes/mitsuba_cornell_box.toml, written by benches/peers/export_cornell.py from
    // Mitsuba's own `cornell_box()`: every triangle pair is one planar quad (5 walls, 2 × 6
    // cube faces, the light), the light faces down 0.01 below the ceiling with Mitsuba's
    // 0.46 × 0.38 rectangle, and the camera is Mitsuba's (3.9 in front, fov 39.3077).
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/mitsuba_cornell_box.toml");
    let scene = Scene::load(&path).unwrap();
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings.summary());
    assert_eq!((scene.quads.len(), scene.triangles.len()), (18, 0));
    let lights = radiant::light::Lights::new(&scene);
    let [e] = lights.emitters() else { panic!("one emitter") };
    assert!((e.normal - glam::Vec3A::NEG_Y).length() < 1e-6, "light normal {}", e.normal);
    assert!((e.area - 0.46 * 0.38).abs() < 1e-6, "light area {}", e.area);
    let radiant::scene::Shape::Quad(q) = scene.shape(e.prim) else { panic!("the light is a quad") };
    let lb = q.bounds();
    assert!((lb.min.y - 0.99).abs() < 1e-4 && (lb.max.y - 0.99).abs() < 1e-4, "light at {lb:?}");
    let b = scene.bounds();
    assert!(b.min.x == -1.0 && b.max.x == 1.0 && b.max.y == 1.0 && b.max.z == 1.0, "{b:?}");
    // Mitsuba's `diffuse` is black from behind; so is every material of the export.
    assert!(scene.materials.iter().all(|m| !m.two_sided), "{:?}", scene.materials);
    assert_eq!(scene.camera.position, glam::Vec3A::new(0.0, 0.0, 3.9));
    assert_eq!(scene.camera.fov_y, 39.3077);
    assert_eq!((scene.settings.width, scene.settings.height), (256, 256));
}
