//! Analytic scenes: the furnace and a rectangle light over a diffuse floor.

mod common;
use common::{backends, closed_box_toml, render_sampled, render_with, SAMPLERS};
use radiant::scene::Scene;

const INSIDE_CAMERA: &str = "[camera]\nposition = [0.5, 0.5, 0.5]\nlook_at = [0.9, 0.3, 0.1]\nfov_y = 120\n";

/// A closed box whose walls all emit Le with albedo ρ has radiance Le/(1−ρ) everywhere.
#[test]
fn furnace_returns_le_over_one_minus_albedo() {
    let material = "[materials.wall]\ntype = \"lambert\"\nkd = [0.5, 0.5, 0.5]\nemission = [1, 1, 1]\n";
    let scene = Scene::from_toml(&closed_box_toml(1.0, material, INSIDE_CAMERA), "furnace").unwrap();
    for (backend, sampler) in backends().into_iter().flat_map(|b| SAMPLERS.map(|s| (b, s))) {
        let film = render_sampled(&scene, backend, sampler, 6, 6, 40960, 1, 0, 0);
        let beauty = film.beauty();
        let mean: f64 =
            beauty.iter().map(|c| c.x as f64 + c.y as f64 + c.z as f64).sum::<f64>() / (3 * beauty.len()) as f64;
        assert!((mean - 2.0).abs() < 0.01 * 2.0, "image mean {mean}, expected 2");
        // Every pixel within 1%: one path has σ ≈ 0.8 (measured: 1.25% per pixel at 1024 spp), so
        // 40960 paths give σ ≈ 0.2% per pixel and 1% is a 5σ bound.
        for (i, c) in beauty.iter().enumerate() {
            assert!((c.x - 2.0).abs() < 0.02 && c.x == c.y && c.y == c.z, "{backend:?} {sampler:?} pixel {i}: {c}");
        }
        assert_eq!(film.discarded, 0);
    }
}

/// With ρ = 0 the furnace shows only the walls' own emission: the direct and indirect layers
/// are exactly zero and the emitted layer is Le.
#[test]
fn black_furnace_is_emission_only() {
    let material = "[materials.wall]\ntype = \"lambert\"\nkd = [0, 0, 0]\nemission = [0.7, 0.7, 0.7]\n";
    let scene = Scene::from_toml(&closed_box_toml(1.0, material, INSIDE_CAMERA), "black furnace").unwrap();
    for backend in backends() {
        let film = render_with(&scene, backend, 8, 8, 16, 1, 0, 0);
        assert!(film.layer(0).iter().all(|c| (c.x - 0.7).abs() < 1e-6), "{backend:?}");
        assert!(film.layer(1).iter().chain(film.layer(2).iter()).all(|c| c.max_element() == 0.0), "{backend:?}");
    }
}

/// Irradiance at a point below the corner of a parallel a×b rectangle at height h, from a
/// Lambertian emitter of radiance Le: E = Le·π·F with the corner form factor
/// F = 1/(2π)·[A/√(1+A²)·atan(B/√(1+A²)) + B/√(1+B²)·atan(A/√(1+B²))], A = a/h, B = b/h.
fn corner_irradiance(le: f64, a: f64, b: f64, h: f64) -> f64 {
    let (x, y) = (a / h, b / h);
    let f = (x / (1.0 + x * x).sqrt() * (y / (1.0 + x * x).sqrt()).atan()
        + y / (1.0 + y * y).sqrt() * (x / (1.0 + y * y).sqrt()).atan())
        / (2.0 * std::f64::consts::PI);
    le * std::f64::consts::PI * f
}

/// A diffuse floor (ρ = 0.5, half-width 5·scale, facing up or turned over) under a 2×1
/// rectangle light (Le = 3) at height 1.5, all times `scale`, seen at the world origin by a
/// one-pixel camera (a 0.01° field of view).
fn floor_under_lamp(scale: f32, floor_up: bool, two_sided: bool) -> Scene {
    let (w, d, h, f) = (2.0 * scale, 1.0 * scale, 1.5 * scale, 5.0 * scale);
    let (x0, x1, z0, z1) = (-w / 2.0, w / 2.0, -d / 2.0, d / 2.0);
    // The first winding's normal points up, toward the light.
    let floor = if floor_up {
        format!("[[-{f}, 0, -{f}], [-{f}, 0, {f}], [{f}, 0, {f}], [{f}, 0, -{f}]]")
    } else {
        format!("[[-{f}, 0, -{f}], [{f}, 0, -{f}], [{f}, 0, {f}], [-{f}, 0, {f}]]")
    };
    let src = format!(
        r#"
[camera]
position = [{cx}, {cy}, 0]
look_at = [0, 0, 0]
fov_y = 0.01
[materials.floor]
type = "lambert"
kd = [0.5, 0.5, 0.5]
two_sided = {two_sided}
[materials.lamp]
type = "lambert"
kd = [0, 0, 0]
emission = [3, 3, 3]
[[quads]]
material = "floor"
vertices = {floor}
[[quads]]
material = "lamp"
vertices = [[{x0}, {h}, {z0}], [{x1}, {h}, {z0}], [{x1}, {h}, {z1}], [{x0}, {h}, {z1}]]
"#,
        cx = 3.0 * scale,
        cy = 0.8 * scale,
    );
    Scene::from_toml(&src, "rectangle light").unwrap()
}

/// `floor_under_lamp`'s direct layer, analytic: ρ/π·E, where the point below the centre sees
/// four corner rectangles of (w/2)×(d/2).
fn floor_under_lamp_direct(scale: f32) -> f64 {
    let s = scale as f64;
    0.5 / std::f64::consts::PI * 4.0 * corner_irradiance(3.0, s, 0.5 * s, 1.5 * s)
}

/// The direct layer of a diffuse floor under a rectangle light equals ρ/π·E at the point the
/// one-pixel camera sees (a 0.01° field of view), and nothing else lights it. At every scale:
/// with the floor's corners at 5e3 and the seen point at the world origin, a self-intersection
/// margin that ignores the primitive's size shadows the floor (acne: 10-40% too dark).
#[test]
fn direct_layer_matches_rectangle_irradiance_at_every_scale() {
    for scale in [1e-3f32, 1.0, 1e3] {
        let scene = floor_under_lamp(scale, true, true);
        // 4e5 samples: past the 2^16 samples of one Sobol sequence, so its later runs count too.
        for (backend, sampler) in backends().into_iter().flat_map(|b| SAMPLERS.map(|s| (b, s))) {
            let film = render_sampled(&scene, backend, sampler, 1, 1, 400_000, 3, 0, 0);
            let expected = floor_under_lamp_direct(scale);
            let got = film.layer(1)[0].x as f64;
            // 4e5 samples of a smooth integrand: the standard error is below 0.1%; 0.5% bounds it.
            assert!(
                (got - expected).abs() < 5e-3 * expected,
                "{backend:?} {sampler:?} scale {scale}: direct {got}, analytic {expected}"
            );
            assert_eq!(film.layer(2)[0].max_element(), 0.0, "nothing bounces back to the floor");
        }
    }
}

/// A one-sided BSDF (`two_sided = false`, Mitsuba's `diffuse`) reflects on its front only: the
/// floor under the rectangle light, lit and seen on the side its normal points to, gives ρ/π·E
/// either way; turned over (lit and seen from behind) it gives ρ/π·E two-sided and exactly
/// nothing one-sided.
#[test]
fn one_sided_bsdf_is_black_from_behind() {
    let expected = floor_under_lamp_direct(1.0);
    for (floor_up, two_sided, lit) in [(true, false, true), (false, true, true), (false, false, false)] {
        let scene = floor_under_lamp(1.0, floor_up, two_sided);
        for backend in backends() {
            let film = render_with(&scene, backend, 1, 1, 40_000, 1, 0, 0);
            let got = film.layer(1)[0].x as f64;
            let what = format!("{backend:?}, floor facing up: {floor_up}, two_sided = {two_sided}");
            if lit {
                // 4e4 Sobol samples of a smooth integrand: well under 0.5% error; 2% bounds it.
                assert!((got - expected).abs() < 0.02 * expected, "{what}: direct {got}, analytic {expected}");
            } else {
                assert!((0..3).all(|l| film.layer(l)[0] == glam::Vec3A::ZERO), "{what}: not black");
            }
        }
    }
}
