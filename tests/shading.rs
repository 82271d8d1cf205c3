//! Shading normals: a coarse sphere with vertex normals shades like the true sphere (no
//! facets, no dark ring at the terminator), the furnace holds with them, and normals equal to
//! the face normals change nothing.

mod common;

use common::{backends_for, render_with};
use glam::Vec3A;
use radiant::scene::Scene;

/// An icosphere of radius 1 (20·4^level triangles), outward winding.
fn icosphere(level: u32) -> (Vec<Vec3A>, Vec<[usize; 3]>) {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut v: Vec<Vec3A> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3A::new(x, y, z).normalize())
    .collect();
    let mut f: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        let mut mids = std::collections::HashMap::new();
        let mut mid = |a: usize, b: usize, v: &mut Vec<Vec3A>| {
            *mids.entry((a.min(b), a.max(b))).or_insert_with(|| {
                v.push(((v[a] + v[b]) / 2.0).normalize());
                v.len() - 1
            })
        };
        let mut next = Vec::new();
        for [a, b, c] in f {
            let (ab, bc, ca) = (mid(a, b, &mut v), mid(b, c, &mut v), mid(c, a, &mut v));
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = next;
    }
    (v, f)
}

/// The sphere as OBJ with vertex normals `normals(vertex, its face)`.
fn sphere_obj(level: u32, normals: impl Fn(Vec3A, [Vec3A; 3]) -> Vec3A) -> String {
    sphere_obj_wound(level, false, normals)
}

/// `inward`: faces wound to face the centre (their emission is one-sided).
fn sphere_obj_wound(level: u32, inward: bool, normals: impl Fn(Vec3A, [Vec3A; 3]) -> Vec3A) -> String {
    let (v, mut f) = icosphere(level);
    if inward {
        f.iter_mut().for_each(|t| t.swap(1, 2));
    }
    let mut s = String::new();
    // One `vn` per face corner, so a normal can depend on the face (the flat test's needs).
    for [a, b, c] in &f {
        for &i in &[*a, *b, *c] {
            s += &format!("v {} {} {}\n", v[i].x, v[i].y, v[i].z);
            let n = normals(v[i], [v[*a], v[*b], v[*c]]);
            s += &format!("vn {} {} {}\n", n.x, n.y, n.z);
        }
    }
    for k in 0..f.len() {
        let (a, b, c) = (3 * k + 1, 3 * k + 2, 3 * k + 3);
        s += &format!("f {a}//{a} {b}//{b} {c}//{c}\n");
    }
    s
}

/// A scene file around mesh.obj in `dir`, with `extra` TOML after the mesh entry.
fn scene_with_mesh(dir: &std::path::Path, obj: &str, head: &str, mesh_extra: &str) -> Scene {
    std::fs::write(dir.join("mesh.obj"), obj).unwrap();
    let toml = format!("{head}\n[[meshes]]\nfile = \"mesh.obj\"\nmaterial = \"m\"\n{mesh_extra}\n");
    std::fs::write(dir.join("scene.toml"), toml).unwrap();
    Scene::load(&dir.join("scene.toml")).unwrap_or_else(|e| panic!("{e}"))
}

const LIT_SPHERE: &str = r#"[camera]
position = [0, 0, 4]
look_at = [0, 0, 0]
fov_y = 32
[materials.m]
type = "lambert"
kd = [0.5, 0.5, 0.5]
[[point_lights]]
position = [6, 2, 3]
intensity = [49, 49, 49]
"#;

/// Per pixel of a `res`² image of LIT_SPHERE: the true sphere's direct radiance along the
/// pixel's centre ray (ρ/π · I · cos / d²), and its cosine toward the light; `None` off the
/// sphere or near its silhouette.
fn true_sphere(res: u32) -> Vec<Option<(f32, f32)>> {
    let scene = Scene::from_toml(
        &format!("{LIT_SPHERE}[[triangles]]\nmaterial = \"m\"\nvertices = [[0,0,0],[1,0,0],[0,1,0]]\n"),
        "t",
    )
    .unwrap();
    let cam = radiant::camera::Camera::new(&scene.camera, res, res);
    let light = Vec3A::new(6.0, 2.0, 3.0);
    (0..res * res)
        .map(|i| {
            let r = cam.ray((i % res) as f32 + 0.5, (i / res) as f32 + 0.5);
            // |o + t d|² = 1.
            let (b, c) = (r.o.dot(r.d), r.o.length_squared() - 1.0);
            let disc = b * b - c;
            if disc <= 0.0 {
                return None;
            }
            let x = r.o + r.d * (-b - disc.sqrt());
            if x.dot(-r.d) < 0.35 {
                return None; // near the silhouette the mesh and the sphere disagree on coverage
            }
            let to = light - x;
            let cos = x.dot(to.normalize());
            Some((0.5 / std::f32::consts::PI * 49.0 * cos.max(0.0) / to.length_squared(), cos))
        })
        .collect()
}

/// A sphere of 80 triangles (adjacent vertex normals 32° apart): with its vertex normals it
/// shades as the true sphere does, without facets and without the dark ring a shading normal
/// brings at the terminator when the facets shadow themselves.
#[test]
fn smooth_sphere_of_few_triangles_shades_like_the_true_sphere() {
    let res = 64;
    let truth = true_sphere(res);
    let dir = tempfile::tempdir().unwrap();
    let smooth = scene_with_mesh(dir.path(), &sphere_obj(1, |p, _| p), LIT_SPHERE, "");
    let flat = scene_with_mesh(dir.path(), &sphere_obj(1, |p, _| p), LIT_SPHERE, "smooth = false");
    assert!(!smooth.vertex_normals.is_empty() && flat.vertex_normals.is_empty());
    for b in backends_for(&smooth) {
        let err = |scene: &Scene| {
            let direct = render_with(scene, b, res, res, 16, 1, 0, 1).layer(1);
            let (mut sum_err, mut sum, mut ring, mut ring_true) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
            for (c, t) in direct.iter().zip(&truth) {
                let Some((l, cos)) = *t else { continue };
                sum_err += (c.x as f64 - l as f64).abs();
                sum += l as f64;
                if cos > 0.0 && cos < 0.15 {
                    ring += c.x as f64;
                    ring_true += l as f64;
                }
            }
            (sum_err / sum, ring / ring_true)
        };
        let ((e_smooth, ring_smooth), (e_flat, ring_flat)) = (err(&smooth), err(&flat));
        println!("{b:?}: mean abs error smooth {e_smooth:.4} flat {e_flat:.4}; terminator ring smooth {ring_smooth:.3} flat {ring_flat:.3} of the true sphere's");
        // Facets: flat shading's error is several times the smooth one's.
        assert!(e_smooth < 0.4 * e_flat, "{b:?}: smooth {e_smooth} against flat {e_flat}");
        assert!(e_smooth < 0.05, "{b:?}: smooth error {e_smooth}");
        // Near the terminator (cos < 0.15) the smooth sphere is not darker than the faceted one
        // by more than a little (measured: 0.84 against 0.91 of the true light; 0.61 when
        // shadow rays leave from the facets instead of the lifted points).
        assert!(ring_smooth > 0.8 * ring_flat, "{b:?}: terminator ring {ring_smooth}, flat {ring_flat}");
    }
}

/// Inside a closed sphere of 320 triangles whose walls emit Le = 1 and reflect ρ = 0.5, every
/// pixel sees Le/(1 − ρ) = 2 with flat faces (the furnace): with the vertex normals too, to
/// within 1% (the energy shading normals lose, bounces drawn into a facet, stays below it).
#[test]
fn furnace_holds_with_smooth_normals() {
    let head = "[camera]\nposition = [0.1, 0.05, 0]\nlook_at = [1, 0.2, 0.3]\nfov_y = 90\n[materials.m]\ntype = \"lambert\"\nkd = [0.5, 0.5, 0.5]\nemission = [1, 1, 1]\n";
    let dir = tempfile::tempdir().unwrap();
    // Wound inward (emission faces the centre) with outward vertex normals, as files have them
    // the other way round: the shading normal turns to the side being shaded.
    let scene = scene_with_mesh(dir.path(), &sphere_obj_wound(2, true, |p, _| p), head, "");
    assert_eq!(scene.vertex_normals.len(), 320);
    for b in backends_for(&scene) {
        let beauty = render_with(&scene, b, 4, 4, 10240, 1, 0, 0).beauty();
        let mean = beauty.iter().map(|c| c.x as f64).sum::<f64>() / beauty.len() as f64;
        println!("{b:?}: furnace mean {mean:.5}");
        assert!((mean - 2.0).abs() < 0.02, "{b:?}: furnace mean {mean}, expected 2");
    }
}

/// Vertex normals equal to the face normals give the flat image: the shading frame, the
/// lifted shadow origins and the sampled directions agree to rounding, so the two renders
/// differ far less than two seeds do.
#[test]
fn vertex_normals_equal_to_face_normals_change_nothing() {
    let res = 32;
    let dir = tempfile::tempdir().unwrap();
    let face_normal = |_: Vec3A, t: [Vec3A; 3]| (t[1] - t[0]).cross(t[2] - t[0]).normalize();
    let with = scene_with_mesh(dir.path(), &sphere_obj(1, face_normal), LIT_SPHERE, "");
    let without = scene_with_mesh(dir.path(), &sphere_obj(1, face_normal), LIT_SPHERE, "smooth = false");
    assert!(!with.vertex_normals.is_empty());
    for b in backends_for(&with) {
        let a = render_with(&with, b, res, res, 64, 1, 0, 0).beauty();
        let f = render_with(&without, b, res, res, 64, 1, 0, 0).beauty();
        let other_seed = render_with(&without, b, res, res, 64, 2, 0, 0).beauty();
        let diff = |x: &[radiant::Color], y: &[radiant::Color]| {
            x.iter().zip(y).map(|(p, q)| ((p.x - q.x) as f64).powi(2)).sum::<f64>()
                / y.iter().map(|q| (q.x as f64).powi(2)).sum::<f64>()
        };
        let (same, seeds) = (diff(&a, &f), diff(&other_seed, &f));
        println!("{b:?}: relative squared difference {same:.3e}, between seeds {seeds:.3e}");
        assert!(same < 1e-3 * seeds, "{b:?}: {same} against {seeds} between seeds");
    }
}
