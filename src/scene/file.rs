//! The TOML scene format. Every table denies unknown keys; every number must be finite.

use super::{obj, ply, CameraRegion, Material, PointLight, RenderSettings, Scene, SceneError};
use crate::bsdf::{Bsdf, Lambert, Phong};
use crate::camera::{self, CameraDesc};
use crate::geometry::Aabb;
use crate::Color;
use glam::{Affine3A, EulerRot, Quat, Vec3, Vec3A};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;
use toml::Spanned;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    camera: CameraFile,
    #[serde(default)]
    render: RenderFile,
    materials: BTreeMap<String, MaterialFile>,
    #[serde(default)]
    quads: Vec<PolygonFile>,
    #[serde(default)]
    triangles: Vec<PolygonFile>,
    #[serde(default)]
    meshes: Vec<MeshFile>,
    #[serde(default)]
    point_lights: Vec<PointLightFile>,
    rrf: Option<RrfFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PointLightFile {
    position: [f32; 3],
    /// Radiant intensity, W/sr per channel.
    intensity: [f32; 3],
}

/// Settings for radiance regression functions (`radiant rrf`).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RrfFile {
    /// The box the point light moves in: training positions are drawn inside it.
    light_min: [f32; 3],
    light_max: [f32; 3],
    /// How many light positions `rrf train` draws unless `--lights` says.
    lights: Option<u32>,
    /// The box the camera's eye moves in and the box it looks into (all four or none).
    camera_min: Option<[f32; 3]>,
    camera_max: Option<[f32; 3]>,
    target_min: Option<[f32; 3]>,
    target_max: Option<[f32; 3]>,
}

/// `[rrf] camera_min/camera_max/target_min/target_max`: all four, or none.
fn camera_region(r: &RrfFile) -> Result<Option<CameraRegion>, (String, String)> {
    let given = [r.camera_min, r.camera_max, r.target_min, r.target_max];
    if given.iter().all(Option::is_none) {
        return Ok(None);
    }
    let names = ["camera_min", "camera_max", "target_min", "target_max"];
    let mut v = [Vec3A::ZERO; 4];
    for (k, (g, name)) in given.iter().zip(names).enumerate() {
        let item = format!("rrf.{name}");
        let Some(g) = g else {
            return Err((
                "rrf".into(),
                format!("{name} is missing: a camera region needs camera_min, camera_max, target_min and target_max"),
            ));
        };
        v[k] = finite3(*g).map_err(|m| (item, m))?;
    }
    let (eye, target) = (Aabb { min: v[0], max: v[1] }, Aabb { min: v[2], max: v[3] });
    for (b, what) in [(eye, "camera"), (target, "target")] {
        if b.min.cmpgt(b.max).any() {
            return Err(("rrf".into(), format!("{what}_min {} exceeds {what}_max {}", b.min, b.max)));
        }
    }
    Ok(Some(CameraRegion { eye, target }))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraFile {
    position: [f32; 3],
    look_at: [f32; 3],
    #[serde(default = "default_up")]
    up: [f32; 3],
    fov_y: f32,
}

fn default_up() -> [f32; 3] {
    [0.0, 1.0, 0.0]
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RenderFile {
    resolution: Option<[u32; 2]>,
    spp: Option<u32>,
    max_depth: Option<u32>,
    seed: Option<u64>,
    sampler: Option<crate::sampler::SamplerKind>,
    rr_depth: Option<u32>,
}

#[derive(Deserialize, Clone, Copy, PartialEq)]
#[serde(rename_all = "lowercase")]
enum MaterialKind {
    Lambert,
    Phong,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MaterialFile {
    #[serde(rename = "type")]
    kind: MaterialKind,
    kd: Option<[f32; 3]>,
    ks: Option<[f32; 3]>,
    exponent: Option<f32>,
    emission: Option<[f32; 3]>,
    two_sided: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PolygonFile {
    name: Option<String>,
    material: Spanned<String>,
    vertices: Spanned<Vec<[f32; 3]>>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum Scale {
    Uniform(f32),
    Axes([f32; 3]),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MeshFile {
    file: Spanned<String>,
    /// Overrides the MTL materials for every face.
    material: Option<Spanned<String>>,
    translate: Option<[f32; 3]>,
    /// Degrees about x, then y, then z.
    rotate: Option<[f32; 3]>,
    scale: Option<Scale>,
    /// Shade with the file's vertex normals where it has them (the default); false: flat.
    smooth: Option<bool>,
}

/// 1-based line and column of a byte offset.
fn line_col(src: &str, offset: usize) -> (usize, usize) {
    let before = &src[..offset.min(src.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
    (line, column)
}

pub(super) fn parse(src: &str, path: &str, dir: &Path) -> Result<Scene, SceneError> {
    let file: SceneFile = toml::from_str(src).map_err(|e| {
        let (line, column) = e.span().map_or((0, 0), |s| line_col(src, s.start));
        SceneError::Syntax { path: path.into(), line, column, message: e.message().trim().replace('\n', " ") }
    })?;
    let invalid = |item: &str, message: String| SceneError::Invalid { path: path.into(), item: item.into(), message };
    let at = |item: &str, span: std::ops::Range<usize>| {
        let (l, _) = line_col(src, span.start);
        format!("{item} (line {l})")
    };

    let c = &file.camera;
    let camera = CameraDesc {
        position: finite3(c.position).map_err(|m| invalid("camera.position", m))?,
        look_at: finite3(c.look_at).map_err(|m| invalid("camera.look_at", m))?,
        up: finite3(c.up).map_err(|m| invalid("camera.up", m))?,
        fov_y: finite(c.fov_y).map_err(|m| invalid("camera.fov_y", m))?,
    };
    camera::is_valid(&camera).map_err(|m| invalid("camera", m))?;

    let mut settings = RenderSettings::default();
    if let Some([w, h]) = file.render.resolution {
        if w == 0 || h == 0 {
            return Err(invalid("render.resolution", format!("{w}x{h} has a zero side")));
        }
        (settings.width, settings.height) = (w, h);
    }
    if let Some(spp) = file.render.spp {
        if spp == 0 {
            return Err(invalid("render.spp", "must be at least 1".into()));
        }
        settings.spp = spp;
    }
    settings.max_depth = file.render.max_depth.unwrap_or(settings.max_depth);
    settings.seed = file.render.seed.unwrap_or(settings.seed);
    settings.sampler = file.render.sampler.unwrap_or(settings.sampler);
    settings.rr_depth = file.render.rr_depth.unwrap_or(settings.rr_depth);

    let mut scene = Scene::empty(path, camera, settings);
    for (i, l) in file.point_lights.iter().enumerate() {
        let item = format!("point_lights[{i}]");
        let position = finite3(l.position).map_err(|m| invalid(&format!("{item}.position"), m))?;
        let intensity = finite3(l.intensity).map_err(|m| invalid(&format!("{item}.intensity"), m))?;
        if intensity.min_element() < 0.0 {
            return Err(invalid(&format!("{item}.intensity"), "must not be negative".into()));
        }
        scene.point_lights.push(PointLight { position, intensity });
    }
    if let Some(r) = &file.rrf {
        let lo = finite3(r.light_min).map_err(|m| invalid("rrf.light_min", m))?;
        let hi = finite3(r.light_max).map_err(|m| invalid("rrf.light_max", m))?;
        if lo.cmpgt(hi).any() {
            return Err(invalid("rrf", format!("light_min {lo} exceeds light_max {hi}")));
        }
        scene.light_box = Some(crate::geometry::Aabb { min: lo, max: hi });
        if let Some(n) = r.lights {
            if !(1..=100_000).contains(&n) {
                return Err(invalid("rrf.lights", format!("{n} light positions: give 1 to 100000")));
            }
        }
        scene.rrf_lights = r.lights;
        scene.camera_region = camera_region(r).map_err(|(item, m)| invalid(&item, m))?;
    }
    let mut index = BTreeMap::new();
    for (name, m) in &file.materials {
        let item = format!("materials.{name}");
        let material = material(name, m).map_err(|msg| invalid(&item, msg))?;
        index.insert(name.clone(), scene.materials.len() as u32);
        scene.materials.push(material);
    }
    let lookup = |item: &str, name: &Spanned<String>| -> Result<u32, SceneError> {
        index
            .get(name.get_ref())
            .copied()
            .ok_or_else(|| invalid(&at(item, name.span()), format!("unknown material '{}'", name.get_ref())))
    };

    for (kind, list, count) in [("quads", &file.quads, 4), ("triangles", &file.triangles, 3)] {
        for (i, p) in list.iter().enumerate() {
            let item = match &p.name {
                Some(n) => format!("{kind}[{i}] '{n}'"),
                None => format!("{kind}[{i}]"),
            };
            let m = lookup(&item, &p.material)?;
            let item = at(&item, p.vertices.span());
            let verts = p.vertices.get_ref();
            if verts.len() != count {
                return Err(invalid(&item, format!("needs {count} vertices, found {}", verts.len())));
            }
            let verts: Vec<Vec3A> =
                verts.iter().map(|v| finite3(*v)).collect::<Result<_, _>>().map_err(|msg| invalid(&item, msg))?;
            scene.add_polygon(&verts, m, path, &item)?;
        }
    }

    for (i, mesh) in file.meshes.iter().enumerate() {
        let item = at(&format!("meshes[{i}]"), mesh.file.span());
        let transform = transform(mesh).map_err(|msg| invalid(&item, msg))?;
        let material = mesh.material.as_ref().map(|m| lookup(&item, m)).transpose()?;
        let mesh_path = dir.join(mesh.file.get_ref());
        let ply = mesh_path.extension().is_some_and(|e| e.eq_ignore_ascii_case("ply"));
        let smooth = mesh.smooth.unwrap_or(true);
        let loaded = if ply {
            ply::load(&mut scene, &mesh_path, transform, material, smooth)
        } else {
            obj::load(&mut scene, &mesh_path, transform, material, smooth)
        };
        // A mesh that cannot be read is named by the scene entry that asked for it, with the
        // path it resolved to.
        loaded.map_err(|e| match e {
            SceneError::Io { source, .. } => {
                let resolved = std::path::absolute(&mesh_path).unwrap_or(mesh_path.clone());
                let file = mesh.file.get_ref();
                invalid(&item, format!("cannot read the mesh {} (file = \"{file}\"): {source}", resolved.display()))
            }
            other => other,
        })?;
    }

    if scene.prim_count() == 0 {
        return Err(invalid("scene", "has no quads, triangles or meshes".into()));
    }
    let emitting_surface = (0..scene.prim_count() as u32).any(|p| scene.material(p).emission.max_element() > 0.0);
    if !emitting_surface && scene.point_lights.iter().all(|l| l.intensity.max_element() <= 0.0) {
        return Err(invalid(
            "scene",
            "has no light (give a material an emission, or add a [[point_lights]] entry)".into(),
        ));
    }
    Ok(scene)
}

fn finite(x: f32) -> Result<f32, String> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(format!("{x} is not a finite number"))
    }
}

fn finite3(v: [f32; 3]) -> Result<Vec3A, String> {
    for x in v {
        finite(x)?;
    }
    Ok(Vec3A::from(v))
}

/// A material from its file entry: reflectances in [0, 1], kd + ks ≤ 1 per channel (the
/// Phong normalisation conserves energy only then), emission ≥ 0.
pub(crate) fn make_material(
    name: &str,
    kd: Color,
    ks: Option<Color>,
    exponent: Option<f32>,
    emission: Color,
) -> Result<Material, String> {
    for (what, c) in [("kd", kd), ("ks", ks.unwrap_or(Color::ZERO)), ("emission", emission)] {
        if !c.is_finite() {
            return Err(format!("{what} = {c} is not finite"));
        }
        if c.min_element() < 0.0 {
            return Err(format!("{what} = {c} is negative"));
        }
    }
    let bsdf = match ks {
        None => {
            if kd.max_element() > 1.0 {
                return Err(format!("kd = {kd} exceeds 1 (reflects more than it receives)"));
            }
            Bsdf::Lambert(Lambert { kd })
        }
        Some(ks) => {
            let exponent = exponent.ok_or("a phong material needs an exponent")?;
            if !(exponent.is_finite() && exponent >= 0.0) {
                return Err(format!("exponent = {exponent} must be a finite number ≥ 0"));
            }
            if exponent > crate::bsdf::phong::MOST_EXPONENT {
                return Err(format!(
                    "exponent = {exponent:e} exceeds {:e}: a lobe that narrow is finer than 32-bit floats resolve around the mirror direction",
                    crate::bsdf::phong::MOST_EXPONENT
                ));
            }
            let sum = kd + ks;
            if sum.max_element() > 1.0 {
                let ch = ["red", "green", "blue"][(0..3).max_by(|&a, &b| sum[a].total_cmp(&sum[b])).unwrap_or(0)];
                return Err(format!(
                    "kd + ks = {sum} exceeds 1 in the {ch} channel; Phong conserves energy only for kd + ks ≤ 1"
                ));
            }
            Bsdf::Phong(Phong::new(kd, ks, exponent))
        }
    };
    Ok(Material { name: name.to_string(), bsdf, emission, two_sided: true })
}

fn material(name: &str, m: &MaterialFile) -> Result<Material, String> {
    let kd = finite3(m.kd.unwrap_or([0.0; 3]))?;
    let emission = finite3(m.emission.unwrap_or([0.0; 3]))?;
    let made = match m.kind {
        MaterialKind::Lambert => {
            if m.ks.is_some() || m.exponent.is_some() {
                return Err("a lambert material takes only kd, emission and two_sided".into());
            }
            make_material(name, kd, None, None, emission)
        }
        MaterialKind::Phong => {
            let ks = finite3(m.ks.ok_or("a phong material needs ks")?)?;
            let exponent = finite(m.exponent.ok_or("a phong material needs an exponent")?)?;
            make_material(name, kd, Some(ks), Some(exponent), emission)
        }
    };
    made.map(|made| Material { two_sided: m.two_sided.unwrap_or(true), ..made })
}

fn transform(m: &MeshFile) -> Result<Affine3A, String> {
    let t = finite3(m.translate.unwrap_or([0.0; 3]))?;
    let r = finite3(m.rotate.unwrap_or([0.0; 3]))?;
    let s = match m.scale {
        None => Vec3A::ONE,
        Some(Scale::Uniform(s)) => Vec3A::splat(finite(s)?),
        Some(Scale::Axes(a)) => finite3(a)?,
    };
    if s.cmpeq(Vec3A::ZERO).any() {
        return Err(format!("scale {s} has a zero axis"));
    }
    let rot = Quat::from_euler(EulerRot::ZYX, r.z.to_radians(), r.y.to_radians(), r.x.to_radians());
    Ok(Affine3A::from_scale_rotation_translation(Vec3::from(s), rot, Vec3::from(t)))
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
[camera]
position = [0, 0, 5]
look_at = [0, 0, 0]
fov_y = 40
[materials.lamp]
type = "lambert"
emission = [1, 1, 1]
[[quads]]
material = "lamp"
vertices = [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]
"#;

    fn err(src: &str) -> String {
        parse(src, "t.toml", Path::new(".")).expect_err("should fail").to_string()
    }

    #[test]
    fn minimal_scene_parses_with_defaults() {
        let s = parse(MINIMAL, "t.toml", Path::new(".")).unwrap();
        assert_eq!(s.quads.len(), 1);
        assert_eq!(s.settings, RenderSettings::default());
    }

    #[test]
    fn errors_name_file_item_and_line() {
        let e = err(&MINIMAL.replace("material = \"lamp\"", "material = \"lmap\""));
        assert!(e.starts_with("t.toml: quads[0] (line 10): unknown material 'lmap'"), "{e}");
        let e = err(&MINIMAL.replace("fov_y = 40", "fov_y = 40\nfocus = 3"));
        assert!(e.starts_with("t.toml:6:1: unknown field `focus`"), "{e}");
        let e = err(&MINIMAL.replace("[1, 1, 0], [-1", "[1, nan, 0], [-1"));
        assert!(e.contains("quads[0] (line 11): NaN is not a finite number"), "{e}");
        let e = err(&MINIMAL.replace("fov_y = 40", "fov_y = inf"));
        assert!(e.contains("camera.fov_y: inf is not a finite number"), "{e}");
        let e = err(&MINIMAL.replace("[1, 1, 0], [-1, 1, 0]", "[1, -1, 0], [-1, -1, 0]"));
        assert!(e.contains("quads[0] (line 11): degenerate quad"), "{e}");
        let e = err(&MINIMAL
            .replace("emission = [1, 1, 1]", "emission = [1, 1, 1]\nkd = [0.6, 0.5, 0.5]\n")
            .replace("\"lambert\"", "\"phong\"\nks = [0.5, 0.2, 0.2]\nexponent = 10"));
        assert!(e.contains("materials.lamp: kd + ks = [1.1, 0.7, 0.7] exceeds 1 in the red channel"), "{e}");
        let e = err(&format!("{MINIMAL}[render]\nspp = 0\n"));
        assert!(e.contains("render.spp: must be at least 1"), "{e}");
        let e = err(&format!("{MINIMAL}[render]\nresolution = [0, 10]\n"));
        assert!(e.contains("render.resolution: 0x10 has a zero side"), "{e}");
        let e = err("[camera\n");
        assert!(e.starts_with("t.toml:1:"), "{e}");
    }

    #[test]
    fn render_table_sets_the_sampler_and_refuses_unknown_ones() {
        let with =
            |v: &str| MINIMAL.replace("[materials.lamp]", &format!("[render]\nsampler = \"{v}\"\n[materials.lamp]"));
        let s = parse(&with("independent"), "t.toml", Path::new(".")).unwrap();
        assert_eq!(s.settings.sampler, crate::sampler::SamplerKind::Independent);
        assert_eq!(RenderSettings::default().sampler, crate::sampler::SamplerKind::Sobol);
        let rr = MINIMAL.replace("[materials.lamp]", "[render]\nrr_depth = 8\n[materials.lamp]");
        assert_eq!(parse(&rr, "t.toml", Path::new(".")).unwrap().settings.rr_depth, 8);
        assert_eq!(RenderSettings::default().rr_depth, 5);
        let e = err(&with("halton"));
        assert!(e.starts_with("t.toml:7:11: unknown variant `halton`, expected `sobol` or `independent`"), "{e}");
    }

    #[test]
    fn nonplanar_and_concave_quads_are_split_with_a_warning() {
        let bent = MINIMAL.replace("[1, 1, 0], [-1", "[1, 1, 0.3], [-1");
        let s = parse(&bent, "t.toml", Path::new(".")).unwrap();
        assert_eq!((s.quads.len(), s.triangles.len()), (0, 2));
        assert!(s.warnings.summary()[0].contains("1 of 1 quads is not planar"), "{:?}", s.warnings.summary());
        let dart = MINIMAL.replace("[1, 1, 0], [-1, 1, 0]", "[-0.5, -0.5, 0], [-1, 1, 0]");
        let s = parse(&dart, "t.toml", Path::new(".")).unwrap();
        assert_eq!((s.quads.len(), s.triangles.len()), (0, 2));
        assert!(s.warnings.summary()[0].contains("concave"), "{:?}", s.warnings.summary());
    }
}
