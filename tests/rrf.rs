//! Radiance regression functions: point lights in the path tracer, models that reload to the
//! same outputs, refuse other scenes, give zero where there is no indirect light, and stay
//! under a stated error on held-out lights.

mod common;
use glam::Vec3A;
use radiant::accel::{build, Backend, BuildOptions};
use radiant::image_io::{compare, ExrImage};
use radiant::render::{render, RenderOptions};
use radiant::rrf::{self, TrainConfig};
use radiant::scene::Scene;
use std::process::Command;

const POINT_SCENE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cornell_point.toml");

/// A diffuse floor (kd 0.5) under a point light of intensity 1 at height 1, seen from above.
fn floor_scene() -> Scene {
    Scene::from_toml(
        r#"
[camera]
position = [0, 3, 0]
look_at = [0, 0, 0]
up = [0, 0, 1]
fov_y = 30
[materials.floor]
type = "lambert"
kd = [0.5, 0.5, 0.5]
[[quads]]
material = "floor"
vertices = [[-10, 0, -10], [-10, 0, 10], [10, 0, 10], [10, 0, -10]]
[[point_lights]]
position = [0, 1, 0]
intensity = [1, 1, 1]
[rrf]
light_min = [-1, 0.5, -1]
light_max = [1, 2, 1]
"#,
        "floor",
    )
    .unwrap()
}

#[test]
fn point_light_gives_the_analytic_radiance() {
    // Below the light at distance 1: L = kd/π · I/d² · cos = 0.5/π exactly, one shadow ray.
    let scene = floor_scene();
    let lights = radiant::light::Lights::new(&scene);
    for b in common::backends() {
        let (acc, _) = build(&scene, &BuildOptions::new(b)).unwrap();
        let tracer = radiant::integrator::PathTracer::new(&scene, 0);
        let ray = radiant::geometry::Ray { o: Vec3A::new(0.0, 3.0, 0.0), d: -Vec3A::Y };
        let hit = acc.intersect(&ray, 0.0, f32::INFINITY);
        let mut rng = radiant::rng::Rng::for_stream(1, 0, 0);
        let l =
            tracer.li(&scene, &lights, acc.as_ref(), ray, hit, &mut radiant::sampler::Sampler::Independent(&mut rng));
        let want = 0.5 / std::f32::consts::PI;
        assert!((l[1].x - want).abs() < 1e-6 * want, "{b:?}: direct {} vs {want}", l[1].x);
        // One plane cannot light itself.
        assert_eq!(l[2], Vec3A::ZERO, "{b:?}");
        // Off-axis at 45°: cos θ = 1/√2 and d² = 2, so L = kd/π · cos/d².
        let (o, p) = (Vec3A::new(1.0, 3.0, 0.0), Vec3A::new(1.0, 0.0, 0.0));
        let ray = radiant::geometry::Ray { o, d: (p - o).normalize() };
        let l = tracer.li(
            &scene,
            &lights,
            acc.as_ref(),
            ray,
            acc.intersect(&ray, 0.0, 1e9),
            &mut radiant::sampler::Sampler::Independent(&mut rng),
        );
        let want = 0.5 / std::f32::consts::PI * std::f32::consts::FRAC_1_SQRT_2 / 2.0;
        assert!((l[1].x - want).abs() < 1e-5 * want, "{b:?}: off-axis {} vs {want}", l[1].x);
    }
}

/// relMSE of one layer of `a` against `reference`.
fn layer_rel_mse(a: &radiant::film::Film, reference: &radiant::film::Film, layer: &str) -> f64 {
    let diffs = compare(&ExrImage::from_film(a), &ExrImage::from_film(reference)).unwrap();
    diffs.iter().find(|d| d.layer == layer).unwrap().rel_mse
}

fn small_config() -> TrainConfig {
    TrainConfig { lights: 12, points: 400, paths: 128, max_iter: 30, max_depth: 2, ..TrainConfig::default() }
}

#[test]
fn no_indirect_light_gives_a_zero_indirect_layer() {
    let scene = floor_scene();
    let (acc, _) = build(&scene, &BuildOptions::new(Backend::default_available())).unwrap();
    let model = rrf::fit(&scene, acc.as_ref(), &small_config(), &|| {}, &|_| {}).unwrap();
    assert_eq!(model.networks(), 0, "zero indirect light needs no network");
    let opts = RenderOptions { width: 16, height: 16, spp: 2, ..Default::default() };
    let film = rrf::render(&scene, acc.as_ref(), &model, &opts).unwrap();
    assert!(film.layer(2).iter().all(|c| *c == Vec3A::ZERO), "indirect layer not zero");
    assert!(film.layer(1).iter().all(|c| c.x > 0.0), "direct light is missing");
}

/// Trains a small model of the point-lit Cornell box through its one camera (about 4k samples,
/// a few seconds): the moving light alone. The scene's camera region is dropped here; models
/// trained through it are tested below.
fn cornell_model() -> (Scene, Box<dyn radiant::accel::Intersector>, rrf::Model) {
    let mut scene = Scene::load(std::path::Path::new(POINT_SCENE)).unwrap();
    scene.camera_region = None;
    let (acc, _) = build(&scene, &BuildOptions::new(Backend::default_available())).unwrap();
    let model = rrf::fit(&scene, acc.as_ref(), &small_config(), &|| {}, &|_| {}).unwrap();
    (scene, acc, model)
}

#[test]
fn saved_model_reloads_to_the_same_outputs_and_held_out_error_is_bounded() {
    let (scene, acc, model) = cornell_model();
    assert!(model.networks() > 0);
    let json = serde_json::to_string(&model).unwrap();
    let back: rrf::Model = serde_json::from_str(&json).unwrap();
    assert!(back == model, "the model changed on a round trip through its file");
    // A damaged file is refused before it is used (never an out-of-bounds panic or a loop).
    let mut broken = model.clone();
    let nodes = &mut broken.trees[0].nodes;
    nodes[0] = rrf::Node::Split { axis: 0, at: 1.0, lo: 0, hi: 0 };
    assert!(broken.check(&scene).unwrap_err().contains("not valid"));
    let mut broken = model.clone();
    if let Some(rrf::Node::Leaf(l)) = broken
        .trees
        .iter_mut()
        .flat_map(|t| t.nodes.iter_mut())
        .find(|n| matches!(n, rrf::Node::Leaf(l) if l.net.is_some()))
    {
        l.net.as_mut().unwrap().weights.pop();
    }
    assert!(broken.check(&scene).unwrap_err().contains("does not fit"));

    // Held out: a light position off the training hypercube's samples.
    let lit = rrf::with_light(&scene, Vec3A::new(330.0, 430.0, 210.0));
    let opts = RenderOptions { width: 32, height: 32, spp: 32, ..Default::default() };
    let a = rrf::render(&lit, acc.as_ref(), &model, &opts).unwrap();
    let b = rrf::render(&lit, acc.as_ref(), &back, &opts).unwrap();
    assert!(a.sums() == b.sums(), "the reloaded model renders other bits");

    // The reference: the path tracer at 1024 spp. Bounds: relMSE 0.02 on the indirect layer
    // and 0.01 on the image (this model scores about 7.5e-3 and 4.9e-3); the same model
    // with its outputs 1.5× too large must fail the bound, so the test can see a wrong model.
    let reference = render(&lit, acc.as_ref(), &RenderOptions { spp: 1024, seed: 9, ..opts }).unwrap();
    let rel = |film: &radiant::film::Film, layer: &str| layer_rel_mse(film, &reference, layer);
    // Direct light is exact per camera ray: only pixel sampling at edges differs.
    assert!(rel(&a, "direct") < 3e-3, "direct relMSE {:.3e}: the shadow rays are wrong", rel(&a, "direct"));
    assert!(rel(&a, "indirect") < 0.02, "indirect relMSE {:.3e}", rel(&a, "indirect"));
    assert!(rel(&a, "beauty") < 0.01, "image relMSE {:.3e}", rel(&a, "beauty"));
    let mut wrong = model.clone();
    for t in &mut wrong.trees {
        for n in &mut t.nodes {
            if let rrf::Node::Leaf(leaf) = n {
                leaf.out_scale = leaf.out_scale.map(|s| s * 1.5);
            }
        }
    }
    let w = rrf::render(&lit, acc.as_ref(), &wrong, &opts).unwrap();
    assert!(rel(&w, "indirect") > 0.02, "a 1.5× wrong model passes: relMSE {:.3e}", rel(&w, "indirect"));
}

fn radiant(args: &[&str]) -> (Option<i32>, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_radiant")).args(args).output().unwrap();
    (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// `radiant rrf train` of the point-lit box with a small budget (about a second) into `model`.
fn train_small(model: &str) -> (Option<i32>, String) {
    radiant(&[
        "rrf",
        "train",
        POINT_SCENE,
        "--lights",
        "6",
        "--points",
        "200",
        "--paths",
        "32",
        "--max-split-depth",
        "0",
        "-o",
        model,
    ])
}

#[test]
fn rrf_commands_train_render_and_refuse_another_scene() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let model = p("box.rrf");
    let (code, err) = train_small(&model);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("trained") && err.contains("networks"), "{err}");
    let out = p("r.exr");
    let render_at = |light: &str, res: &str| {
        radiant(&["rrf", "render", POINT_SCENE, "--model", &model, "--light", light, "--resolution", res, "-o", &out])
    };
    let (code, err) = render_at("300,450,250", "24x24");
    assert_eq!(code, Some(0), "{err}");
    let img = radiant::image_io::read_exr(std::path::Path::new(&out)).unwrap();
    for c in ["R", "direct.R", "indirect.R", "emitted.R"] {
        assert!(img.channels.contains_key(c), "no {c} channel");
    }
    assert!(img.channels["indirect.R"].iter().any(|&v| v > 0.0));
    assert!(img.channels.values().flatten().all(|v| v.is_finite()));

    // Another scene (the glossy box): refused, naming the model.
    let glossy = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cornell_glossy_point.toml");
    let (code, err) =
        radiant(&["rrf", "render", glossy, "--model", &model, "--light", "300,450,250", "-o", &p("x.exr")]);
    assert!(code == Some(2) && err.contains("box.rrf") && err.contains("another scene"), "{err}");
    // Not a model file; a scene without a point light; a light outside the box warns.
    std::fs::write(p("junk.rrf"), "{}").unwrap();
    let (code, err) = radiant(&["rrf", "render", POINT_SCENE, "--model", &p("junk.rrf"), "--light", "1,2,3"]);
    assert!(code == Some(2) && err.contains("junk.rrf") && err.contains("not a radiant rrf model"), "{err}");
    let default_box = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cornell_box.toml");
    let (code, err) = radiant(&["rrf", "train", default_box, "-o", &p("y.rrf")]);
    assert!(code == Some(2) && err.contains("exactly one point light"), "{err}");
    let (code, err) = render_at("278,540,280", "8x8");
    assert!(code == Some(0) && err.contains("outside the box"), "{err}");
    // --light needs a scene with one point light.
    let (code, err) = radiant(&["render", "--light", "1,2,3", "--resolution", "8x8", "-o", &p("z.exr")]);
    assert!(code == Some(2) && err.contains("--light"), "{err}");
}

#[test]
fn rrf_error_grows_outside_the_training_box() {
    // A failure case guarded: 20 mm from the green wall (the box keeps 80 mm) the wall's hot
    // spot and colour bleeding are outside anything trained. docs/rrf.md measures 12× the
    // worst held-out indirect error there with the full model; this small model must show at
    // least 2× its in-box error.
    let (scene, acc, model) = cornell_model();
    let opts = RenderOptions { width: 32, height: 32, spp: 16, ..Default::default() };
    let error = |p: Vec3A| {
        let lit = rrf::with_light(&scene, p);
        let a = rrf::render(&lit, acc.as_ref(), &model, &opts).unwrap();
        let reference = render(&lit, acc.as_ref(), &RenderOptions { spp: 1024, seed: 9, ..opts }).unwrap();
        layer_rel_mse(&a, &reference, "indirect")
    };
    let (inside, outside) = (error(Vec3A::new(330.0, 430.0, 210.0)), error(Vec3A::new(20.0, 440.0, 280.0)));
    eprintln!("indirect relMSE inside the box {inside:.3e}, by the wall {outside:.3e}");
    assert!(outside > 2.0 * inside, "inside {inside:.3e}, outside {outside:.3e}");
}

#[test]
fn scene_sets_the_training_light_count() {
    // The glossy box asks for 128; `[rrf] lights` is `rrf train`'s default, `--lights` wins,
    // and a count of 0 is refused naming the item (as is a split depth past 30).
    let glossy = Scene::load(&std::path::Path::new(POINT_SCENE).with_file_name("cornell_glossy_point.toml")).unwrap();
    assert_eq!(glossy.rrf_lights, Some(128));
    let dir = tempfile::tempdir().unwrap();
    let src = std::fs::read_to_string(POINT_SCENE).unwrap();
    let scene = dir.path().join("three.toml");
    std::fs::write(&scene, src.replace("lights = 128\n", "lights = 3\n")).unwrap();
    let model = dir.path().join("m.rrf");
    let train = |extra: &[&str]| {
        let mut args =
            vec!["rrf", "train", scene.to_str().unwrap(), "--points", "40", "--paths", "4", "--max-split-depth", "0"];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["-o", model.to_str().unwrap()]);
        radiant(&args)
    };
    let (code, err) = train(&[]);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains(": 3 light positions"), "{err}");
    let (code, err) = train(&["--lights", "2"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains(": 2 light positions"), "{err}");
    // A split depth past any training set's halvings is refused before training, naming the limit.
    let (code, err) =
        radiant(&["rrf", "train", scene.to_str().unwrap(), "--max-split-depth", "31", "-o", model.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--max-split-depth") && err.contains("31 is not in 0..=30"), "{err}");
    std::fs::write(&scene, src.replace("lights = 128\n", "lights = 0\n")).unwrap();
    let (code, err) = train(&[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("rrf.lights") && err.contains("three.toml"), "{err}");
}

#[test]
fn a_moved_camera_is_accepted_warned_outside_the_region_and_frames_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let model = p("box.rrf");
    let (code, err) = train_small(&model);
    assert_eq!(code, Some(0), "{err}");
    // Frame 0 inside the scene's camera region, frame 1 with its eye 300 mm behind it.
    let head = "eye_x,eye_y,eye_z,target_x,target_y,target_z,light_x,light_y,light_z";
    std::fs::write(
        p("walk.csv"),
        format!("{head}\n200,300,-700,300,200,450,300,450,250\n278,273,-1250,278,273,400,300,450,250\n"),
    )
    .unwrap();
    let out = p("walk.exr");
    let (code, err) = radiant(&[
        "rrf",
        "render",
        POINT_SCENE,
        "--model",
        &model,
        "--frames",
        &p("walk.csv"),
        "--resolution",
        "16x16",
        "-o",
        &out,
    ]);
    assert_eq!(code, Some(0), "{err}");
    let warned: Vec<&str> = err.lines().filter(|l| l.starts_with("warning:")).collect();
    assert!(
        warned.len() == 1 && warned[0].contains("frame 1 of 2") && warned[0].contains("outside the cameras"),
        "{err}"
    );
    for n in ["walk_0000.exr", "walk_0001.exr", "walk_0000.png", "walk_0001.png"] {
        assert!(dir.path().join(n).exists(), "no {n}");
    }
    assert!(err.contains("2 frames in") && err.contains("s per frame"), "{err}");
    // The issue's case: the camera moved in the scene file itself is the same scene to the model.
    let src = std::fs::read_to_string(POINT_SCENE).unwrap();
    let moved = src.replace(
        "position = [278, 273, -800]\nlook_at = [278, 273, 0]",
        "position = [120, 380, -500]\nlook_at = [330, 200, 300]",
    );
    assert_ne!(moved, src);
    std::fs::write(p("moved.toml"), moved).unwrap();
    let (code, err) =
        radiant(&["rrf", "render", &p("moved.toml"), "--model", &model, "--resolution", "16x16", "-o", &p("m.exr")]);
    assert!(code == Some(0) && err.contains("outside the cameras"), "{err}");
    // A bad row, for both renderers: refused with its line, nothing rendered.
    std::fs::write(p("bad.csv"), format!("{head}\n200,300,-700,300,200,450,300,450,250\n1,2,3,4,5,six,7,8,9\n"))
        .unwrap();
    for args in [
        vec!["rrf", "render", POINT_SCENE, "--model", &model, "--frames", &p("bad.csv"), "-o", &p("b.exr")],
        vec!["render", POINT_SCENE, "--frames", &p("bad.csv"), "-o", &p("b.exr")],
    ] {
        let (code, err) = radiant(&args);
        assert!(code == Some(2) && err.contains("bad.csv: line 3: target_z: 'six' is not a finite number"), "{err}");
        assert!(!dir.path().join("b_0000.exr").exists());
    }
}

/// A small model of the point-lit box trained through its camera region (as `cornell_model`).
fn walkthrough_model() -> (Scene, Box<dyn radiant::accel::Intersector>, rrf::Model) {
    let scene = Scene::load(std::path::Path::new(POINT_SCENE)).unwrap();
    assert!(scene.camera_region.is_some());
    let (acc, _) = build(&scene, &BuildOptions::new(Backend::default_available())).unwrap();
    let cfg = TrainConfig { lights: 64, ..small_config() };
    let model = rrf::fit(&scene, acc.as_ref(), &cfg, &|| {}, &|_| {}).unwrap();
    (scene, acc, model)
}

/// `scene` seen from `eye` looking at `target`, lit from `light`.
fn view(scene: &Scene, eye: [f32; 3], target: [f32; 3], light: [f32; 3]) -> Scene {
    let f =
        radiant::scene::frames::Frame { line: 0, eye: eye.into(), target: target.into(), light: Some(light.into()) };
    f.apply(scene)
}

#[test]
fn rrf_error_grows_for_cameras_outside_the_region() {
    // Held out, inside the region: an eye and a target off the training draws. Outside it: an
    // eye 270 mm beside the region looking obliquely through the box's open front, at walls
    // and blocks from directions no camera of the region has (docs/rrf.md, "eye-beside").
    let (scene, acc, model) = walkthrough_model();
    // The region travels with the model: its file reloads to the same model, bit for bit.
    let back: rrf::Model = serde_json::from_str(&serde_json::to_string(&model).unwrap()).unwrap();
    assert!(back == model && model.region() == scene.camera_region, "the region model changed on a round trip");
    let opts = RenderOptions { width: 32, height: 32, spp: 16, ..Default::default() };
    let error = |s: &Scene| {
        assert!(model.check(s).is_ok());
        let a = rrf::render(s, acc.as_ref(), &model, &opts).unwrap();
        let reference = render(s, acc.as_ref(), &RenderOptions { spp: 1024, seed: 9, ..opts }).unwrap();
        (layer_rel_mse(&a, &reference, "indirect"), layer_rel_mse(&a, &reference, "beauty"))
    };
    let light = [300.0, 430.0, 250.0];
    let inside = view(&scene, [298.0, 297.0, -681.0], [459.0, 366.0, 401.0], light);
    let beside = view(&scene, [700.0, 273.0, -800.0], [278.0, 273.0, 400.0], light);
    assert!(model.camera_warning(&inside.camera).is_none());
    assert!(model.camera_warning(&beside.camera).is_some());
    let (inside, beside) = (error(&inside), error(&beside));
    eprintln!("indirect, image relMSE: inside the region {inside:.3?}, beside {beside:.3?}");
    assert!(inside.1 < 0.01, "in-region image relMSE {:.3e}", inside.1);
    assert!(beside.0 > 2.0 * inside.0, "inside {inside:.3?}, beside {beside:.3?}");
}

#[test]
fn a_side_no_training_camera_saw_gets_no_indirect_light() {
    // From outside the red wall (x = 900) the camera sees only the wall's outside, which no
    // camera of the region sees: in the closed box no light reaches it, and the model, which
    // has no data there, gives exactly zero instead of extrapolating the inside's light.
    let (scene, acc, model) = walkthrough_model();
    let outside = view(&scene, [900.0, 273.0, 280.0], [278.0, 273.0, 280.0], [300.0, 430.0, 250.0]);
    let opts = RenderOptions { width: 16, height: 16, spp: 4, ..Default::default() };
    let a = rrf::render(&outside, acc.as_ref(), &model, &opts).unwrap();
    let hits = a.layer(2).len();
    assert!(hits > 0 && a.layer(2).iter().all(|c| *c == Vec3A::ZERO), "indirect light on the wall's outside");
    let pt = render(&outside, acc.as_ref(), &opts).unwrap();
    assert!(pt.beauty().iter().all(|c| c.max_element() < 1e-6), "the path tracer sees light outside the box");
}

#[test]
fn a_fixed_camera_model_warns_for_any_other_camera() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let (code, err) = radiant(&[
        "rrf",
        "train",
        POINT_SCENE,
        "--fixed-camera",
        "--lights",
        "4",
        "--points",
        "100",
        "--paths",
        "16",
        "--max-split-depth",
        "0",
        "-o",
        &p("fixed.rrf"),
    ]);
    assert!(code == Some(0) && err.contains("the scene's camera"), "{err}");
    let head = "eye_x,eye_y,eye_z,target_x,target_y,target_z";
    // Frame 0 is the scene's own camera; frame 1 is inside the scene's region, but this model
    // was not trained through it.
    std::fs::write(p("two.csv"), format!("{head}\n278,273,-800,278,273,0\n200,300,-700,300,200,450\n")).unwrap();
    let (code, err) = radiant(&[
        "rrf",
        "render",
        POINT_SCENE,
        "--model",
        &p("fixed.rrf"),
        "--frames",
        &p("two.csv"),
        "--resolution",
        "8x8",
        "-o",
        &p("f.exr"),
    ]);
    let warned: Vec<&str> = err.lines().filter(|l| l.starts_with("warning:")).collect();
    assert!(
        code == Some(0)
            && warned.len() == 1
            && warned[0].contains("frame 1 of 2")
            && warned[0].contains("not the one camera"),
        "{err}"
    );
}

#[test]
fn rrf_shades_smooth_meshes_as_the_path_tracer_does() {
    // A torus of 1152 quads with vertex normals on a floor, under a point light. The RRF's
    // direct layer is the path tracer's own point-light estimate: with the same camera rays
    // (seed, sampler) it must agree on the smooth surface, where geometric normals would shade
    // facets (with them, before this test, a pixel's direct light differed by up to 0.026).
    let torus = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/meshes/torus.ply");
    let src = format!(
        r#"
[camera]
position = [0, 3, 4]
look_at = [0, 0.3, 0]
fov_y = 35
[materials.white]
type = "lambert"
kd = [0.6, 0.6, 0.6]
[[quads]]
material = "white"
vertices = [[-4, 0, -4], [-4, 0, 4], [4, 0, 4], [4, 0, -4]]
[[meshes]]
file = "{torus}"
material = "white"
translate = [0, 0.6, 0]
rotate = [30, 0, 0]
[[point_lights]]
position = [1, 3, 1]
intensity = [10, 10, 10]
[rrf]
light_min = [0, 2.5, 0]
light_max = [2, 3.5, 2]
"#
    );
    let scene = Scene::from_toml(&src, "torus").unwrap();
    assert!(!scene.vertex_normals.is_empty(), "the torus must be smooth");
    let (acc, _) = build(&scene, &BuildOptions::new(Backend::default_available())).unwrap();
    let cfg = TrainConfig { lights: 4, points: 100, paths: 8, max_iter: 5, max_depth: 0, ..TrainConfig::default() };
    let model = rrf::fit(&scene, acc.as_ref(), &cfg, &|| {}, &|_| {}).unwrap();
    let opts = RenderOptions { width: 48, height: 36, spp: 4, seed: 5, ..Default::default() };
    let a = rrf::render(&scene, acc.as_ref(), &model, &opts).unwrap();
    let pt = render(&scene, acc.as_ref(), &opts).unwrap();
    let (da, dp) = (a.layer(1), pt.layer(1));
    let worst = da.iter().zip(&dp).map(|(x, y)| (*x - *y).abs().max_element()).fold(0.0f32, f32::max);
    assert!(worst <= 1e-6 * dp.iter().map(|c| c.max_element()).fold(0.0, f32::max), "direct layers differ by {worst}");
}
