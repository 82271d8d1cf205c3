//! Mitsuba 3 scene files (XML), the subset radiant renders exactly: a `perspective` sensor
//! with an `hdrfilm` and a `box` filter, a sampler's `sample_count`, the `path` integrator,
//! `diffuse` (also inside `twosided`) with RGB reflectance, `area` emitters with RGB radiance
//! and `point` emitters, and `obj`, `ply`, `rectangle` and `cube` shapes with `to_world`;
//! `ref`/`id`, `default` and `$name` substitution. Anything else is refused with its line
//! and what radiant would need, never approximated.

use super::{file::make_material, obj, ply, Material, PointLight, RenderSettings, Scene, SceneError};
use crate::camera::CameraDesc;
use crate::sampler::SamplerKind;
use crate::Color;
use glam::{Affine3A, Mat3A, Vec3A};
use roxmltree::Node;
use std::collections::HashMap;
use std::path::Path;

/// An error at `node`: "file: line N: <tag ...>: message".
struct At<'a> {
    path: &'a str,
    doc: &'a roxmltree::Document<'a>,
}

impl At<'_> {
    fn err(&self, node: Node, message: impl Into<String>) -> SceneError {
        let pos = self.doc.text_pos_at(node.range().start);
        let ty = node.attribute("type").map(|t| format!(" type=\"{t}\"")).unwrap_or_default();
        let name = node.attribute("name").map(|t| format!(" name=\"{t}\"")).unwrap_or_default();
        SceneError::Invalid {
            path: self.path.to_string(),
            item: format!("line {}: <{}{ty}{name}>", pos.row, node.tag_name().name()),
            message: message.into(),
        }
    }
}

/// Parses a Mitsuba XML scene; meshes are found relative to `dir`.
pub(super) fn parse(src: &str, path: &str, dir: &Path) -> Result<Scene, SceneError> {
    let doc = roxmltree::Document::parse(src).map_err(|e| {
        let p = e.pos();
        SceneError::Syntax {
            path: path.to_string(),
            line: p.row as usize,
            column: p.col as usize,
            message: e.to_string(),
        }
    })?;
    let at = At { path, doc: &doc };
    let root = doc.root_element();
    if root.tag_name().name() != "scene" {
        return Err(at.err(root, "the root element must be <scene>"));
    }
    // Ids (other than a <ref>'s) name one object each, as in Mitsuba, which refuses a second: a later BSDF of the
    // same id would otherwise change what the shapes after it reference.
    let mut ids: HashMap<&str, Node> = HashMap::new();
    for node in root.descendants().filter(|n| n.is_element() && n.tag_name().name() != "ref") {
        if let Some(first) = node.attribute("id").and_then(|id| ids.insert(id, node)) {
            let line = doc.text_pos_at(first.range().start).row;
            return Err(at.err(
                node,
                format!("id \"{}\" is taken: line {line} has it too", first.attribute("id").unwrap_or("")),
            ));
        }
    }
    let mut ctx = Ctx { at: &at, dir, defaults: HashMap::new(), bsdfs: HashMap::new() };
    // The sensor sets the camera; a scene without one is refused below.
    let camera = CameraDesc { position: Vec3A::ZERO, look_at: Vec3A::Z, up: Vec3A::Y, fov_y: 40.0 };
    let mut scene = Scene::empty(path, camera, RenderSettings::default());
    let mut sensor = false;
    for node in root.children().filter(Node::is_element) {
        match node.tag_name().name() {
            "default" => {
                let (name, value) = (req(&at, node, "name")?, req(&at, node, "value")?);
                ctx.defaults.entry(name.to_string()).or_insert_with(|| value.to_string());
            }
            "integrator" => ctx.integrator(node, &mut scene.settings)?,
            "sensor" => {
                ctx.sensor(node, &mut scene)?;
                sensor = true;
            }
            "bsdf" => {
                let id = req(&at, node, "id")?.to_string();
                let m = ctx.bsdf(node)?;
                ctx.bsdfs.insert(id, m);
            }
            "shape" => ctx.shape(node, &mut scene)?,
            "emitter" => ctx.point_emitter(node, &mut scene)?,
            other => return Err(at.err(node, format!("radiant cannot read <{other}> here"))),
        }
    }
    if !sensor {
        return Err(at.err(root, "has no <sensor>: radiant needs the camera"));
    }
    if scene.prim_count() == 0 {
        return Err(at.err(root, "has no shapes"));
    }
    let emits = (0..scene.prim_count() as u32).any(|p| scene.material(p).emission.max_element() > 0.0);
    if !emits && scene.point_lights.is_empty() {
        return Err(at.err(root, "has no light (an area emitter on a shape, or a point emitter)"));
    }
    Ok(scene)
}

fn req<'a>(at: &At, node: Node<'a, '_>, attr: &str) -> Result<&'a str, SceneError> {
    node.attribute(attr).ok_or_else(|| at.err(node, format!("needs a {attr} attribute")))
}

struct Ctx<'a> {
    at: &'a At<'a>,
    dir: &'a Path,
    defaults: HashMap<String, String>,
    /// Top-level BSDFs by id: a diffuse reflectance.
    /// Each `id`'s diffuse reflectance, and whether it is two-sided.
    bsdfs: HashMap<String, (Color, bool)>,
}

impl Ctx<'_> {
    /// An attribute with `$name` replaced by its `<default>`.
    fn value(&self, node: Node, attr: &str) -> Result<String, SceneError> {
        let raw = req(self.at, node, attr)?;
        let mut out = String::new();
        let mut rest = raw;
        while let Some(i) = rest.find('$') {
            out += &rest[..i];
            let tail = &rest[i + 1..];
            let end = tail.find(|c: char| !(c.is_alphanumeric() || c == '_')).unwrap_or(tail.len());
            let name = &tail[..end];
            let v = self.defaults.get(name).ok_or_else(|| self.at.err(node, format!("${name} has no <default>")))?;
            out += v;
            rest = &tail[end..];
        }
        Ok(out + rest)
    }

    fn floats(&self, node: Node, attr: &str) -> Result<Vec<f64>, SceneError> {
        let v = self.value(node, attr)?;
        v.split(|c: char| c == ',' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .map(|s| s.parse::<f64>().ok().filter(|x| x.is_finite()))
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| self.at.err(node, format!("{attr} = \"{v}\" is not a list of finite numbers")))
    }

    fn float(&self, node: Node) -> Result<f64, SceneError> {
        match self.floats(node, "value")?.as_slice() {
            [x] => Ok(*x),
            _ => Err(self.at.err(node, "needs one number")),
        }
    }

    fn int(&self, node: Node) -> Result<i64, SceneError> {
        let v = self.value(node, "value")?;
        v.trim().parse().map_err(|_| self.at.err(node, format!("\"{v}\" is not an integer")))
    }

    fn boolean(&self, node: Node) -> Result<bool, SceneError> {
        match self.value(node, "value")?.as_str() {
            "true" => Ok(true),
            "false" => Ok(false),
            v => Err(self.at.err(node, format!("\"{v}\" is not true or false"))),
        }
    }

    fn rgb(&self, node: Node) -> Result<Color, SceneError> {
        let tag = node.tag_name().name();
        if tag != "rgb" && tag != "float" {
            return Err(self.unsupported(node, tag, "an RGB colour (<rgb>) or a <float>"));
        }
        match (tag, self.floats(node, "value")?.as_slice()) {
            ("rgb", [r, g, b]) => Ok(Color::new(*r as f32, *g as f32, *b as f32)),
            ("rgb" | "float", [x]) => Ok(Color::splat(*x as f32)),
            ("rgb", _) => Err(self.at.err(node, "needs three numbers")),
            (other, _) => Err(self.unsupported(node, other, "an RGB colour (<rgb>) or a <float>")),
        }
    }

    fn unsupported(&self, node: Node, what: &str, need: &str) -> SceneError {
        self.at.err(node, format!("radiant cannot render {what}: it needs {need}"))
    }

    /// The named child elements, each passed to `f`, refusing any name not in `known`.
    fn props<'n>(&self, node: Node<'n, 'n>, known: &[&str]) -> Result<Vec<(String, Node<'n, 'n>)>, SceneError> {
        let mut out = Vec::new();
        for c in node.children().filter(Node::is_element) {
            let name = c.attribute("name").unwrap_or(c.tag_name().name()).to_string();
            if !known.contains(&name.as_str()) {
                let ty = node.attribute("type").unwrap_or(node.tag_name().name());
                return Err(self
                    .at
                    .err(c, format!("radiant does not read '{name}' of {ty} (it reads: {})", known.join(", "))));
            }
            out.push((name, c));
        }
        Ok(out)
    }

    fn integrator(&self, node: Node, settings: &mut RenderSettings) -> Result<(), SceneError> {
        if node.attribute("type") != Some("path") {
            return Err(self.unsupported(node, "this integrator", "type=\"path\""));
        }
        for (name, c) in self.props(node, &["max_depth", "rr_depth", "hide_emitters"])? {
            match name.as_str() {
                // Mitsuba counts path vertices from the camera; radiant counts scattering events.
                "max_depth" => match self.int(c)? {
                    -1 => settings.max_depth = 0,
                    d @ 2..=1_000_000_001 => settings.max_depth = (d - 1) as u32,
                    d => {
                        let msg = format!("max_depth {d}: radiant renders -1 (unbounded) or 2 to 1000000001");
                        return Err(self.at.err(c, msg));
                    }
                },
                // Both start roulette at the same vertex for the same number (Mitsuba's q is
                // capped at 0.95, radiant's at 1: docs/performance.md).
                "rr_depth" => match self.int(c)? {
                    d @ 1..=1_000_000 => settings.rr_depth = d as u32,
                    d => return Err(self.at.err(c, format!("rr_depth {d} is not between 1 and 1000000"))),
                },
                _ => {
                    if self.boolean(c)? {
                        return Err(self.unsupported(c, "hide_emitters = true", "emitters seen by the camera"));
                    }
                }
            }
        }
        Ok(())
    }

    fn sensor(&self, node: Node, scene: &mut Scene) -> Result<(), SceneError> {
        if node.attribute("type") != Some("perspective") {
            return Err(self.unsupported(node, "this sensor", "type=\"perspective\""));
        }
        let (mut fov, mut axis, mut to_world) = (None, "x".to_string(), Affine3A::IDENTITY);
        let known = ["fov", "fov_axis", "to_world", "film", "sampler", "near_clip", "far_clip", "focus_distance"];
        let mut film = None;
        for (name, c) in self.props(node, &known)? {
            match name.as_str() {
                "fov" => fov = Some(self.float(c)?),
                "fov_axis" => axis = self.value(c, "value")?,
                "to_world" => to_world = self.transform(c)?,
                "film" => film = Some(c),
                "sampler" => self.sampler(c, &mut scene.settings)?,
                _ => {} // clipping planes and focus distance do not change a pinhole image
            }
        }
        let film = film.ok_or_else(|| self.at.err(node, "has no <film>: radiant needs the image size"))?;
        let (w, h) = self.film(film, &mut scene.settings)?;
        let fov = fov.ok_or_else(|| self.at.err(node, "has no fov"))?;
        if !(fov > 0.0 && fov < 180.0) {
            return Err(self.at.err(node, format!("fov {fov} is not between 0 and 180 degrees")));
        }
        let t = (fov.to_radians() / 2.0).tan();
        let (w, h) = (w as f64, h as f64);
        let ty = match axis.as_str() {
            "x" => t * h / w,
            "y" => t,
            "smaller" if w < h => t * h / w,
            "smaller" => t,
            "larger" if w > h => t * h / w,
            "larger" => t,
            "diagonal" => t * h / (w * w + h * h).sqrt(),
            a => return Err(self.at.err(node, format!("fov_axis \"{a}\" is not x, y, smaller, larger or diagonal"))),
        };
        let m = to_world.matrix3;
        if m.determinant() <= 0.0 {
            return Err(self.at.err(node, "to_world mirrors the camera: radiant's camera cannot be mirrored"));
        }
        let position = to_world.transform_point3a(Vec3A::ZERO);
        let dir = (m * Vec3A::Z).normalize();
        let up = (m * Vec3A::Y).normalize();
        scene.camera =
            CameraDesc { position, look_at: position + dir, up, fov_y: (2.0 * ty.atan()).to_degrees() as f32 };
        Ok(())
    }

    fn film(&self, node: Node, settings: &mut RenderSettings) -> Result<(u32, u32), SceneError> {
        if node.attribute("type") != Some("hdrfilm") {
            return Err(self.unsupported(node, "this film", "type=\"hdrfilm\""));
        }
        let (mut w, mut h, mut filter) = (768i64, 576i64, false);
        for (name, c) in
            self.props(node, &["width", "height", "rfilter", "pixel_format", "component_format", "file_format"])?
        {
            match name.as_str() {
                "width" => w = self.int(c)?,
                "height" => h = self.int(c)?,
                "rfilter" => {
                    if c.attribute("type") != Some("box") {
                        return Err(self.unsupported(
                            c,
                            "this pixel filter",
                            "type=\"box\" (radiant averages the samples in a pixel)",
                        ));
                    }
                    filter = true;
                }
                _ => {}
            }
        }
        if !filter {
            return Err(self.at.err(node, "has no rfilter: Mitsuba's default is gaussian, which radiant cannot render: add <rfilter type=\"box\"/>"));
        }
        if !(1..=65536).contains(&w) || !(1..=65536).contains(&h) {
            return Err(self.at.err(node, format!("{w}x{h} is not an image size")));
        }
        (settings.width, settings.height) = (w as u32, h as u32);
        Ok((w as u32, h as u32))
    }

    fn sampler(&self, node: Node, settings: &mut RenderSettings) -> Result<(), SceneError> {
        // Independent samples stay independent; any stratified sampler becomes radiant's Sobol.
        settings.sampler =
            if node.attribute("type") == Some("independent") { SamplerKind::Independent } else { SamplerKind::Sobol };
        for (name, c) in self.props(node, &["sample_count", "seed", "jitter", "scramble_seed"])? {
            match name.as_str() {
                "sample_count" => match self.int(c)? {
                    n @ 1..=1_000_000 => settings.spp = n as u32,
                    n => return Err(self.at.err(c, format!("sample_count {n} is not between 1 and 1000000"))),
                },
                "seed" => settings.seed = self.int(c)?.max(0) as u64,
                _ => {}
            }
        }
        Ok(())
    }

    /// A BSDF's diffuse reflectance and whether it reflects on both sides: `diffuse` (front
    /// only, as Mitsuba renders it), `twosided` around one, or a `ref`.
    fn bsdf(&self, node: Node) -> Result<(Color, bool), SceneError> {
        match (node.tag_name().name(), node.attribute("type")) {
            ("ref", _) => {
                let id = self.value(node, "id")?;
                self.bsdfs.get(&id).copied().ok_or_else(|| self.at.err(node, format!("no BSDF has id \"{id}\"")))
            }
            ("bsdf", Some("diffuse")) => {
                let mut kd = Color::splat(0.5);
                for (_, c) in self.props(node, &["reflectance"])? {
                    kd = self.rgb(c)?;
                    // Checked here, so that the error names this line rather than a shape's.
                    make_material("", kd, None, None, Color::ZERO).map_err(|msg| self.at.err(c, msg))?;
                }
                Ok((kd, false))
            }
            ("bsdf", Some("twosided")) => {
                let inner: Vec<Node> = node.children().filter(Node::is_element).collect();
                match inner.as_slice() {
                    [b] => self.bsdf(*b).map(|(kd, _)| (kd, true)),
                    _ => Err(self.at.err(node, "needs exactly one BSDF inside")),
                }
            }
            (_, ty) => {
                Err(self.unsupported(node, &format!("BSDF {}", ty.unwrap_or("?")), "diffuse (optionally in twosided)"))
            }
        }
    }

    fn material(
        &self,
        scene: &mut Scene,
        name: String,
        (kd, two_sided): (Color, bool),
        emission: Color,
        node: Node,
    ) -> Result<u32, SceneError> {
        let m = make_material(&name, kd, None, None, emission).map_err(|msg| self.at.err(node, msg))?;
        let m = Material { two_sided, ..m };
        if let Some(i) = scene.materials.iter().position(|x| {
            x.name == m.name && x.bsdf == m.bsdf && x.emission == m.emission && x.two_sided == m.two_sided
        }) {
            return Ok(i as u32);
        }
        scene.materials.push(m);
        Ok((scene.materials.len() - 1) as u32)
    }

    fn shape(&self, node: Node, scene: &mut Scene) -> Result<(), SceneError> {
        let ty = node.attribute("type").unwrap_or("");
        let known = ["to_world", "bsdf", "ref", "emitter", "filename", "face_normals", "flip_normals"];
        let (mut to_world, mut kd, mut bsdf_name, mut emission) =
            (Affine3A::IDENTITY, None, String::new(), Color::ZERO);
        let (mut filename, mut face_normals) = (None, false);
        for (name, c) in self.props(node, &known)? {
            match (name.as_str(), c.tag_name().name()) {
                ("to_world", _) => to_world = self.transform(c)?,
                (_, "bsdf" | "ref") => {
                    bsdf_name = c.attribute("id").unwrap_or("bsdf").to_string();
                    kd = Some(self.bsdf(c)?);
                }
                (_, "emitter") => {
                    if c.attribute("type") != Some("area") {
                        return Err(self.unsupported(c, "this emitter on a shape", "type=\"area\""));
                    }
                    for (_, r) in self.props(c, &["radiance"])? {
                        emission = self.rgb(r)?;
                    }
                }
                ("filename", _) => filename = Some(self.value(c, "value")?),
                ("face_normals", _) => face_normals = self.boolean(c)?,
                _ => {
                    if self.boolean(c)? {
                        return Err(self.unsupported(c, "flip_normals = true", "the file's own winding"));
                    }
                }
            }
        }
        // Mitsuba's default BSDF is a (one-sided) diffuse of reflectance 0.5.
        let kd = kd.unwrap_or((Color::splat(0.5), false));
        let id = node.attribute("id").map(str::to_string).unwrap_or_else(|| format!("{ty} shape"));
        let name = if emission.max_element() > 0.0 { format!("{bsdf_name}+emitter of {id}") } else { bsdf_name };
        let m = self.material(scene, name, kd, emission, node)?;
        let item = |k: usize| format!("<shape type=\"{ty}\"> '{id}' face {k}");
        match ty {
            "rectangle" => self.quads(scene, &[[0, 1, 2, 3]], &SQUARE, to_world, m, &item),
            "cube" => self.quads(scene, &CUBE_FACES, &CUBE, to_world, m, &item),
            "obj" | "ply" => {
                let file = filename.ok_or_else(|| self.at.err(node, "needs a filename"))?;
                let path = self.dir.join(&file);
                let r = if ty == "ply" {
                    ply::load(scene, &path, to_world, Some(m), !face_normals)
                } else {
                    obj::load(scene, &path, to_world, Some(m), !face_normals)
                };
                r.map_err(|e| self.at.err(node, e.to_string()))
            }
            other => Err(self.unsupported(
                node,
                &format!("shape {other}"),
                "obj, ply, rectangle or cube (convert it to a mesh)",
            )),
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn quads(
        &self,
        scene: &mut Scene,
        faces: &[[usize; 4]],
        corners: &[[f32; 3]],
        to_world: Affine3A,
        m: u32,
        item: &dyn Fn(usize) -> String,
    ) -> Result<(), SceneError> {
        // A mirroring transform reverses the winding; Mitsuba keeps the normal outward.
        let flip = to_world.matrix3.determinant() < 0.0;
        for (k, f) in faces.iter().enumerate() {
            let mut v: Vec<Vec3A> =
                f.iter().map(|&i| to_world.transform_point3a(Vec3A::from_array(corners[i]))).collect();
            if flip {
                v.reverse();
            }
            scene.add_polygon(&v, m, &scene.source.clone(), &item(k + 1))?;
        }
        Ok(())
    }

    /// `<transform name="to_world">`: its children applied in order (each after the last).
    fn transform(&self, node: Node) -> Result<Affine3A, SceneError> {
        if node.tag_name().name() != "transform" {
            return Err(self.at.err(node, "needs a <transform>"));
        }
        let mut t = glam::DAffine3::IDENTITY;
        for c in node.children().filter(Node::is_element) {
            let xyz = |default: f64| -> Result<glam::DVec3, SceneError> {
                if c.attribute("value").is_some() {
                    let v = self.floats(c, "value")?;
                    return match v.as_slice() {
                        [a] => Ok(glam::DVec3::splat(*a)),
                        [a, b, d] => Ok(glam::DVec3::new(*a, *b, *d)),
                        _ => Err(self.at.err(c, "value needs one or three numbers")),
                    };
                }
                let get = |a: &str| -> Result<f64, SceneError> {
                    match c.attribute(a) {
                        Some(_) => Ok(self.floats(c, a)?.first().copied().unwrap_or(default)),
                        None => Ok(default),
                    }
                };
                Ok(glam::DVec3::new(get("x")?, get("y")?, get("z")?))
            };
            let step = match c.tag_name().name() {
                "translate" => glam::DAffine3::from_translation(xyz(0.0)?),
                "scale" => glam::DAffine3::from_scale(xyz(1.0)?),
                "rotate" => {
                    let axis = xyz(0.0)?;
                    let angle = self.floats(c, "angle")?.first().copied().unwrap_or(0.0);
                    let axis = axis.try_normalize().ok_or_else(|| self.at.err(c, "needs a non-zero axis"))?;
                    glam::DAffine3::from_axis_angle(axis, angle.to_radians())
                }
                "matrix" => {
                    let v = self.floats(c, "value")?;
                    if v.len() != 16 || v[12..] != [0.0, 0.0, 0.0, 1.0] {
                        return Err(self
                            .at
                            .err(c, "needs 16 numbers, row by row, of an affine map (last row 0 0 0 1)"));
                    }
                    let m = glam::DMat3::from_cols_array(&[v[0], v[4], v[8], v[1], v[5], v[9], v[2], v[6], v[10]]);
                    glam::DAffine3::from_mat3_translation(m, glam::DVec3::new(v[3], v[7], v[11]))
                }
                "lookat" => {
                    let origin = glam::DVec3::from_slice(&self.three(c, "origin")?);
                    let target = glam::DVec3::from_slice(&self.three(c, "target")?);
                    let up = match c.attribute("up") {
                        Some(_) => glam::DVec3::from_slice(&self.three(c, "up")?),
                        None => glam::DVec3::Y,
                    };
                    let dir =
                        (target - origin).try_normalize().ok_or_else(|| self.at.err(c, "origin equals target"))?;
                    let left =
                        up.cross(dir).try_normalize().ok_or_else(|| self.at.err(c, "up is parallel to the view"))?;
                    let new_up = dir.cross(left);
                    glam::DAffine3::from_mat3_translation(glam::DMat3::from_cols(left, new_up, dir), origin)
                }
                other => return Err(self.at.err(c, format!("radiant cannot read <{other}> in a transform"))),
            };
            t = step * t;
        }
        let m = t.matrix3;
        let f = |v: glam::DVec3| Vec3A::new(v.x as f32, v.y as f32, v.z as f32);
        let a = Affine3A::from_mat3_translation(
            Mat3A::from_cols(f(m.x_axis), f(m.y_axis), f(m.z_axis)).into(),
            f(t.translation).into(),
        );
        if !a.is_finite() || a.matrix3.determinant() == 0.0 {
            return Err(self.at.err(node, "is not an invertible finite map"));
        }
        Ok(a)
    }

    fn three(&self, node: Node, attr: &str) -> Result<[f64; 3], SceneError> {
        match self.floats(node, attr)?.as_slice() {
            [a, b, c] => Ok([*a, *b, *c]),
            _ => Err(self.at.err(node, format!("{attr} needs three numbers"))),
        }
    }

    fn point_emitter(&self, node: Node, scene: &mut Scene) -> Result<(), SceneError> {
        if node.attribute("type") != Some("point") {
            return Err(self.unsupported(
                node,
                "this emitter",
                "type=\"point\" here, or an area emitter inside a shape",
            ));
        }
        let (mut position, mut intensity) = (Vec3A::ZERO, Color::ONE);
        for (name, c) in self.props(node, &["position", "intensity", "to_world"])? {
            match name.as_str() {
                "position" => position = Vec3A::from_array(self.three(c, "value")?.map(|x| x as f32)),
                "intensity" => intensity = self.rgb(c)?,
                _ => position = self.transform(c)?.transform_point3a(Vec3A::ZERO),
            }
        }
        if intensity.min_element() < 0.0 {
            return Err(self.at.err(node, "intensity must not be negative"));
        }
        scene.point_lights.push(PointLight { position, intensity });
        Ok(())
    }
}

/// Mitsuba's rectangle: [−1, 1]² in z = 0, facing +z.
const SQUARE: [[f32; 3]; 4] = [[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]];
/// Mitsuba's cube: [−1, 1]³, faces wound outward.
const CUBE: [[f32; 3]; 8] = [
    [-1.0, -1.0, -1.0],
    [1.0, -1.0, -1.0],
    [1.0, 1.0, -1.0],
    [-1.0, 1.0, -1.0],
    [-1.0, -1.0, 1.0],
    [1.0, -1.0, 1.0],
    [1.0, 1.0, 1.0],
    [-1.0, 1.0, 1.0],
];
const CUBE_FACES: [[usize; 4]; 6] =
    [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 4, 7, 3]];

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> (Scene, Scene) {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
        (
            Scene::load(&dir.join("mitsuba_cornell_box.xml")).unwrap(),
            Scene::load(&dir.join("mitsuba_cornell_box.toml")).unwrap(),
        )
    }

    /// Two loops of corners are the same quad: equal up to a cyclic shift, within `tol`.
    fn same_loop(a: [Vec3A; 4], b: [Vec3A; 4], tol: f32) -> bool {
        (0..4).any(|s| (0..4).all(|i| (a[i] - b[(i + s) % 4]).abs().max_element() <= tol))
    }

    #[test]
    fn cornell_box_xml_matches_the_export_of_the_loaded_mitsuba_scene() {
        let (xml, toml) = shipped();
        println!("xml camera {:?}\ntoml camera {:?}", xml.camera, toml.camera);
        assert_eq!((xml.quads.len(), xml.triangles.len()), (toml.quads.len(), 0));
        // A few float32 ulps at coordinates of magnitude 1: Mitsuba composes the transforms in
        // float32, radiant in f64 then rounds.
        let tol = 4.0 * f32::EPSILON;
        for (i, q) in toml.quads.iter().enumerate() {
            let m = &toml.materials[toml.quad_materials[i] as usize];
            let found = xml.quads.iter().enumerate().find(|(_, x)| same_loop(x.vertices(), q.vertices(), tol));
            let (j, _) = found.unwrap_or_else(|| panic!("quad {i} {:?} has no match in the XML", q.vertices()));
            let mx = &xml.materials[xml.quad_materials[j] as usize];
            assert_eq!((mx.bsdf, mx.emission, mx.two_sided), (m.bsdf, m.emission, m.two_sided), "quad {i}");
        }
        let c = (xml.camera, toml.camera);
        assert!((c.0.position - c.1.position).length() < 1e-6 && (c.0.up - c.1.up).length() < 1e-6, "{c:?}");
        assert!(((c.0.look_at - c.0.position).normalize() - (c.1.look_at - c.1.position).normalize()).length() < 1e-6);
        assert!((c.0.fov_y - c.1.fov_y).abs() < 1e-4, "{c:?}");
        assert_eq!(
            (xml.settings.width, xml.settings.height, xml.settings.spp, xml.settings.max_depth),
            (256, 256, 64, 0)
        );
    }

    const MINIMAL: &str = r#"<scene version="3.0.0">
    <default name="w" value="16"/>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="multijitter"><integer name="sample_count" value="8"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$w"/><integer name="height" value="8"/><rfilter type="box"/></film>
    </sensor>
    <bsdf type="twosided" id="white"><bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.5, 0.5"/></bsdf></bsdf>
    <shape type="rectangle">
        <ref id="white"/>
        <emitter type="area"><rgb name="radiance" value="1, 1, 1"/></emitter>
    </shape>
    <emitter type="point"><point name="position" value="0, 1, 1"/><rgb name="intensity" value="2, 2, 2"/></emitter>
</scene>"#;

    fn load(src: &str) -> Result<Scene, String> {
        parse(src, "t.xml", Path::new("/nonexistent")).map_err(|e| e.to_string())
    }

    #[test]
    fn minimal_scene_reads_defaults_stratified_samplers_point_lights_and_fov_axes() {
        let s = load(MINIMAL).unwrap();
        assert_eq!((s.settings.width, s.settings.height, s.settings.spp), (16, 8, 8));
        assert_eq!(s.settings.sampler, SamplerKind::Sobol);
        assert_eq!(s.point_lights.len(), 1);
        assert_eq!(s.quads.len(), 1);
        // fov is along x by default: 40° across 16 pixels is tan(20°)/2 up the 8.
        let fy = (2.0 * (20f64.to_radians().tan() / 2.0).atan()).to_degrees();
        assert!((s.camera.fov_y as f64 - fy).abs() < 1e-4, "{}", s.camera.fov_y);
        let y =
            load(&MINIMAL.replace(r#"<float name="fov""#, r#"<string name="fov_axis" value="y"/><float name="fov""#))
                .unwrap();
        assert!((y.camera.fov_y - 40.0).abs() < 1e-5);
        assert_eq!(s.settings.rr_depth, 5);
        let rr = MINIMAL
            .replace("<sensor", r#"<integrator type="path"><integer name="rr_depth" value="3"/></integrator><sensor"#);
        assert_eq!(load(&rr).unwrap().settings.rr_depth, 3);
    }

    /// Mitsuba's `diffuse` is black from behind unless wrapped in `twosided`; a shape with no
    /// BSDF gets Mitsuba's default, a one-sided diffuse.
    #[test]
    fn diffuse_is_one_sided_and_twosided_reflects_on_both_sides() {
        let sided = |src: &str| load(src).unwrap().materials.iter().map(|m| m.two_sided).collect::<Vec<_>>();
        assert_eq!(sided(MINIMAL), [true]);
        let one = MINIMAL.replace(
            r#"<bsdf type="twosided" id="white"><bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.5, 0.5"/></bsdf></bsdf>"#,
            r#"<bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.5, 0.5, 0.5"/></bsdf>"#,
        );
        assert_eq!(sided(&one), [false]);
        assert_eq!(sided(&MINIMAL.replace(r#"<ref id="white"/>"#, "")), [false]);
    }

    #[test]
    fn features_radiant_cannot_render_are_refused_with_their_line() {
        let cases: &[(&str, &str, &str)] = &[
            (
                r#"<rfilter type="box"/>"#,
                r#"<rfilter type="gaussian"/>"#,
                "line 7: <rfilter type=\"gaussian\">: radiant cannot render this pixel filter",
            ),
            (r#"<rfilter type="box"/>"#, "", "has no rfilter: Mitsuba's default is gaussian"),
            (
                r#"<rgb name="reflectance" value="0.5, 0.5, 0.5"/>"#,
                r#"<texture type="bitmap" name="reflectance"/>"#,
                "line 9: <texture type=\"bitmap\" name=\"reflectance\">: radiant cannot render texture",
            ),
            (r#"<bsdf type="diffuse">"#, r#"<bsdf type="roughplastic">"#, "radiant cannot render BSDF roughplastic"),
            (
                r#"<shape type="rectangle">"#,
                r#"<shape type="sphere">"#,
                "radiant cannot render shape sphere: it needs obj, ply, rectangle or cube",
            ),
            (r#"value="$w""#, r#"value="$width""#, "$width has no <default>"),
            (r#"<emitter type="point">"#, r#"<emitter type="envmap">"#, "radiant cannot render this emitter"),
            (
                r#"value="0.5, 0.5, 0.5""#,
                r#"value="0.5, 1.5, 0.5""#,
                "line 9: <rgb name=\"reflectance\">: kd = [0.5, 1.5, 0.5] exceeds 1",
            ),
            (
                r#"<emitter type="point">"#,
                r#"<bsdf type="diffuse" id="white"/><emitter type="point">"#,
                "<bsdf type=\"diffuse\">: id \"white\" is taken: line 9 has it too",
            ),
            (
                r#"<float name="fov" value="40"/>"#,
                r#"<float name="fov" value="40"/><float name="aperture_radius" value="0.1"/>"#,
                "radiant does not read 'aperture_radius' of perspective",
            ),
            (
                r#"<lookat origin="0, 0, 4""#,
                r#"<scale x="-1"/><lookat origin="0, 0, 4""#,
                "to_world mirrors the camera",
            ),
            (
                "<sensor",
                "<integrator type=\"path\"><boolean name=\"hide_emitters\" value=\"true\"/></integrator><sensor",
                "hide_emitters = true",
            ),
        ];
        for (from, to, want) in cases {
            let src = MINIMAL.replacen(from, to, 1);
            assert_ne!(src, MINIMAL, "{from}");
            let e = load(&src).err().unwrap_or_else(|| panic!("accepted: {want}"));
            assert!(e.contains(want), "'{want}' missing from: {e}");
        }
        for (depth, ok) in [("-1", true), ("2", true), ("1", false), ("0", false), ("4294967298", false)] {
            let src = MINIMAL.replacen(
                "<sensor",
                &format!(
                    "<integrator type=\"path\"><integer name=\"max_depth\" value=\"{depth}\"/></integrator><sensor"
                ),
                1,
            );
            assert_eq!(load(&src).is_ok(), ok, "max_depth {depth}");
        }
        let e = load("<scene><shape").unwrap_err();
        assert!(e.starts_with("t.xml:1:"), "{e}");
    }

    #[test]
    fn mesh_shapes_load_with_their_transform_and_face_normals_choice() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
        let shape = |extra: &str| {
            MINIMAL.replacen(
                "<emitter type=\"point\">",
                &format!("<shape type=\"ply\"><string name=\"filename\" value=\"meshes/torus.ply\"/>{extra}<transform name=\"to_world\"><translate x=\"5\"/></transform></shape><emitter type=\"point\">"),
                1,
            )
        };
        let smooth = parse(&shape(""), "t.xml", &dir).unwrap();
        assert_eq!((smooth.quads.len(), smooth.vertex_normals.len()), (1 + 48 * 24, 48 * 24));
        assert!(smooth.quads[1..].iter().all(|q| q.vertices().iter().all(|v| v.x > 3.5)));
        let flat = parse(&shape("<boolean name=\"face_normals\" value=\"true\"/>"), "t.xml", &dir).unwrap();
        assert!(flat.vertex_normals.is_empty());
        let e = parse(&shape("").replace("torus.ply", "nope.ply"), "t.xml", &dir).unwrap_err().to_string();
        assert!(e.contains("<shape type=\"ply\">") && e.contains("nope.ply: cannot read"), "{e}");
    }
}
