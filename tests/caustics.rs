//! Mirror sampling (`light::mirror`): bounces drawn toward point lights' images in glossy
//! quads leave every layer unbiased and remove the caustics' fireflies.

mod common;
use glam::Vec3A;
use radiant::accel::bvh::Bvh;
use radiant::geometry::Ray;
use radiant::integrator::PathTracer;
use radiant::light::Lights;
use radiant::rng::Rng;
use radiant::scene::Scene;

/// A diffuse floor, a glossy mirror standing at x = 1 facing −x, a point light between them
/// and a small area light above (so the MIS weights, which use the bounce density, count).
const SCENE: &str = r#"
[camera]
position = [0.3, 1.0, -1.0]
look_at = [0.3, 0, 0]
fov_y = 0.01
[materials.floor]
type = "lambert"
kd = [0.5, 0.5, 0.5]
[materials.mirror]
type = "phong"
kd = [0.05, 0.05, 0.05]
ks = [0.9, 0.9, 0.9]
exponent = 200
[materials.lamp]
type = "lambert"
emission = [4, 4, 4]
[[quads]]
material = "floor"
vertices = [[-2, 0, -2], [-2, 0, 2], [2, 0, 2], [2, 0, -2]]
[[quads]]
material = "mirror"
vertices = [[1, 0.2, -0.5], [1, 1.2, -0.5], [1, 1.2, 0.5], [1, 0.2, 0.5]]
[[quads]]
material = "lamp"
vertices = [[-0.2, 2, -0.2], [0.2, 2, -0.2], [0.2, 2, 0.2], [-0.2, 2, 0.2]]
[[point_lights]]
position = [0.5, 1.0, 0.0]
intensity = [2, 2, 2]
"#;

/// Per layer (direct, indirect): mean and variance of one sample's luminance at the floor point
/// (0.3, 0, 0), which sees the point light's reflection in the mirror.
fn estimate(src: &str, mirror_sampling: bool, n: usize, seed: u64) -> [(f64, f64); 2] {
    let scene = Scene::from_toml(src, "caustic").unwrap();
    let accel = Bvh::build(&scene);
    let lights = Lights::new(&scene);
    assert!(!lights.mirrors().is_empty());
    let mut tracer = PathTracer::new(&scene, 0);
    tracer.mirror_sampling = mirror_sampling;
    let o = Vec3A::new(0.3, 1.0, -1.0);
    let ray = Ray { o, d: (Vec3A::new(0.3, 0.0, 0.0) - o).normalize() };
    let first = radiant::accel::Intersector::intersect(&accel, &ray, 0.0, f32::INFINITY);
    assert!(first.is_some());
    let mut rng = Rng::for_stream(seed, 0, 0);
    let mut acc = [(0.0f64, 0.0f64); 2];
    for _ in 0..n {
        let l = tracer.li(&scene, &lights, &accel, ray, first, &mut radiant::sampler::Sampler::Independent(&mut rng));
        for (k, a) in acc.iter_mut().enumerate() {
            let y = radiant::luminance(l[k + 1]) as f64;
            a.0 += y;
            a.1 += y * y;
        }
    }
    acc.map(|(s, s2)| {
        let m = s / n as f64;
        (m, (s2 / n as f64 - m * m) * n as f64 / (n - 1) as f64)
    })
}

#[test]
fn mirror_sampling_is_unbiased_and_removes_caustic_noise() {
    // 4e5 samples each way; the two means of each layer must agree within 4.5 standard errors
    // of their difference (two-sided p ≈ 7e-6 per layer under the normal approximation).
    // The mirror as a quad, and as two triangles.
    let triangles = SCENE.replace(
        "[[quads]]\nmaterial = \"mirror\"\nvertices = [[1, 0.2, -0.5], [1, 1.2, -0.5], [1, 1.2, 0.5], [1, 0.2, 0.5]]",
        "[[triangles]]\nmaterial = \"mirror\"\nvertices = [[1, 0.2, -0.5], [1, 1.2, -0.5], [1, 1.2, 0.5]]\n\
         [[triangles]]\nmaterial = \"mirror\"\nvertices = [[1, 0.2, -0.5], [1, 1.2, 0.5], [1, 0.2, 0.5]]",
    );
    assert_ne!(triangles, SCENE);
    let n = 400_000;
    for (shape, src) in [("quad", SCENE), ("triangles", triangles.as_str())] {
        let on = estimate(src, true, n, 1);
        let off = estimate(src, false, n, 2);
        for (k, name) in ["direct", "indirect"].iter().enumerate() {
            let ((m1, v1), (m0, v0)) = (on[k], off[k]);
            let z = (m1 - m0).abs() / (v1 / n as f64 + v0 / n as f64).sqrt();
            assert!(z < 4.5, "{shape} {name}: {m1} with mirror sampling, {m0} without: z = {z:.2}");
            assert!(m1 > 0.0, "{shape} {name}: nothing measured");
        }
        // The caustic is in the indirect layer (floor ← mirror ← light); measured: 133× less
        // variance with the quad, 144× with the triangles. A factor of 10 must hold. (With the lobes' share left out of
        // the density the indirect means differ by z = 32.)
        let ratio = off[1].1 / on[1].1;
        assert!(ratio > 10.0, "{shape}: indirect variance only {ratio:.2}× lower with mirror sampling");
    }
}

#[test]
fn mirror_sampling_stays_finite_in_extreme_configurations() {
    // A light almost touching the mirror (lobe exponents at their 1e7 cap), an exponent of
    // 1e4, and the whole scene moved to 1e5: no sample is NaN or infinite, and light arrives.
    for (height, exponent, shift) in [(1e-4f32, 200.0f32, 0.0f32), (0.5, 1e4, 0.0), (0.5, 200.0, 1e5)] {
        let toml = SCENE
            .replace("exponent = 200", &format!("exponent = {exponent}"))
            .replace("position = [0.5, 1.0, 0.0]", &format!("position = [{}, 1.0, 0.0]", 1.0 - height));
        let mut scene = Scene::from_toml(&toml, "extreme").unwrap();
        let d = Vec3A::splat(shift);
        for q in &mut scene.quads {
            let v = q.vertices().map(|p| p + d);
            *q = radiant::geometry::Quad::new(v);
        }
        for l in &mut scene.point_lights {
            l.position += d;
        }
        scene.camera.position += d;
        scene.camera.look_at += d;
        scene.camera.fov_y = 60.0;
        assert!(!Lights::new(&scene).mirrors().is_empty());
        for b in common::backends() {
            let film = common::render_with(&scene, b, 16, 16, 32, 1, 0, 0);
            let label = format!("height {height} exponent {exponent} shift {shift} {b:?}");
            assert_eq!(film.discarded, 0, "{label}");
            let sum: f32 = film.layer(2).iter().map(|c| c.x + c.y + c.z).sum();
            assert!(sum.is_finite() && sum > 0.0, "{label}: indirect {sum}");
        }
    }
}
