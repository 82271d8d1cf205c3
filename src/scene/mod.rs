//! The scene: camera, render settings, materials and primitives (quads first, then
//! triangles, in one global primitive index), loaded from TOML files with OBJ/MTL meshes.

mod file;
pub mod frames;
mod mitsuba;
mod obj;
mod ply;
pub mod warnings;

use crate::bsdf::Bsdf;
use crate::camera::CameraDesc;
use crate::geometry::quad::{self, QuadClass};
use crate::geometry::{Aabb, Quad, Triangle};
use crate::sampler::SamplerKind;
use crate::Color;
use glam::Vec3A;
use std::path::Path;
pub use warnings::{Problem, Warnings};

/// The built-in default scene: the Cornell box, from the same file as scenes/cornell_box.toml
/// so the two cannot drift apart.
pub const CORNELL_BOX_TOML: &str = include_str!("../../scenes/cornell_box.toml");
pub const CORNELL_BOX_NAME: &str = "built-in Cornell box";

/// Bad scene input. Every message names the file and the item, and the line where known.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{path}: cannot read: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}:{line}:{column}: {message}")]
    Syntax { path: String, line: usize, column: usize, message: String },
    #[error("{path}: {item}: {message}")]
    Invalid { path: String, item: String, message: String },
    /// A file of another kind given where a scene belongs (an image, a mesh).
    #[error("{path}: {what}")]
    NotAScene { path: String, what: String },
}

/// The first bytes of every OpenEXR file.
pub const EXR_MAGIC: [u8; 4] = [0x76, 0x2f, 0x31, 0x01];

/// What a file given as a scene is instead, where its name or first bytes say so: an image
/// or a mesh, which a scene file names but is not.
fn not_a_scene(path: &Path, bytes: &[u8]) -> Option<String> {
    const SCENE: &str = "a scene is a TOML or Mitsuba XML file";
    let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase());
    if bytes.starts_with(&EXR_MAGIC) {
        Some(format!("an OpenEXR image, not a scene ({SCENE}; `radiant info` describes an image)"))
    } else if bytes.starts_with(b"\x89PNG") {
        Some(format!(
            "a PNG image, not a scene ({SCENE}; `radiant info` describes the EXR a render writes beside its PNG)"
        ))
    } else if matches!(ext.as_deref(), Some("obj" | "ply")) {
        Some(format!("a mesh, not a scene ({SCENE}): name it in a scene's [[meshes]] entry, `file = \"...\"`"))
    } else {
        None
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    pub bsdf: Bsdf,
    /// Radiance emitted on the front side; zero for non-emitters.
    pub emission: Color,
    /// Whether the BSDF reflects on both sides (radiant's default) or only on the front,
    /// where the geometric normal points, absorbing everything from behind (Mitsuba's
    /// `diffuse` without `twosided`).
    pub two_sided: bool,
}

impl Material {
    /// Whether light reaching the surface from the side `front` says (where the geometric
    /// normal points, or behind it) is reflected at all: a one-sided BSDF is black from behind.
    #[inline]
    pub fn reflects(&self, front: bool) -> bool {
        front || self.two_sided
    }
}

/// Defaults for a render; command-line flags override them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    /// Maximum number of scattering events; 0 = unbounded (Russian roulette ends paths).
    pub max_depth: u32,
    pub seed: u64,
    /// Which numbers the samples draw (`--sampler`).
    pub sampler: SamplerKind,
    /// Russian roulette from this many scattering events on (`--rr-depth`).
    pub rr_depth: u32,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 512,
            height: 512,
            spp: 64,
            max_depth: 0,
            seed: 0,
            sampler: SamplerKind::Sobol,
            rr_depth: 5,
        }
    }
}

/// A point light: radiant intensity `intensity` (W/sr) in every direction from `position`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointLight {
    pub position: Vec3A,
    pub intensity: Color,
}

/// One primitive's geometry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    Quad(Quad),
    Triangle(Triangle),
}

#[derive(Clone, Debug)]
pub struct Scene {
    /// The file it came from, or `CORNELL_BOX_NAME`.
    pub source: String,
    pub camera: CameraDesc,
    pub settings: RenderSettings,
    pub materials: Vec<Material>,
    pub quads: Vec<Quad>,
    pub quad_materials: Vec<u32>,
    pub triangles: Vec<Triangle>,
    pub triangle_materials: Vec<u32>,
    pub point_lights: Vec<PointLight>,
    /// Where the point light may move (`[rrf]` in the file): radiance regression trains there.
    pub light_box: Option<Aabb>,
    /// `[rrf] lights`: the training light positions this scene needs (`rrf train`'s default).
    pub rrf_lights: Option<u32>,
    /// Where a walkthrough's camera may be (`[rrf] camera_min` ... in the file): radiance
    /// regression trains through cameras drawn there; `None` trains through the scene's camera.
    pub camera_region: Option<CameraRegion>,
    /// Non-fatal notes from loading (split non-planar or concave quads), shown to the user.
    pub warnings: Warnings,
    /// Vertex normals of smoothly shaded primitives, by corner in the primitive's vertex order
    /// (a triangle uses the first three); unit length, oriented as the file gave them.
    pub vertex_normals: Vec<[Vec3A; 4]>,
    /// Each quad's entry in `vertex_normals`, or `FLAT`; quads past the end are flat.
    pub quad_normals: Vec<u32>,
    /// The same for triangles.
    pub triangle_normals: Vec<u32>,
}

/// Where cameras may be: the eye in one box, the point it looks at in another; up and the field
/// of view are the scene camera's. An eye box and a target box are how walkthroughs are laid out
/// (a path through a room, looking at what is in it), and the view directions they span are a
/// cone that a renderer can test a camera against (`contains`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraRegion {
    pub eye: Aabb,
    pub target: Aabb,
}

impl CameraRegion {
    /// Whether a camera lies inside: its eye in the eye box and its line of sight through the
    /// target box (the look-at point itself may be anywhere on that line).
    pub fn contains(&self, c: &CameraDesc) -> bool {
        let inside = |b: &Aabb, p: Vec3A| p.cmpge(b.min).all() && p.cmple(b.max).all();
        let d = c.look_at - c.position;
        if !inside(&self.eye, c.position) || d.length_squared() == 0.0 {
            return false;
        }
        // Slab test of the ray eye + t·d, t ≥ 0, against the target box.
        let inv = d.recip();
        let (t0, t1) = ((self.target.min - c.position) * inv, (self.target.max - c.position) * inv);
        let (near, far) = (t0.min(t1).max_element().max(0.0), t0.max(t1).min_element());
        near <= far
    }
}

/// A primitive without vertex normals: shaded with its geometric normal.
pub const FLAT: u32 = u32::MAX;

impl Scene {
    /// A scene with a camera and render settings and nothing in it yet: where both scene-file
    /// readers start.
    fn empty(source: &str, camera: CameraDesc, settings: RenderSettings) -> Scene {
        Scene {
            source: source.to_string(),
            camera,
            settings,
            materials: Vec::new(),
            quads: Vec::new(),
            quad_materials: Vec::new(),
            triangles: Vec::new(),
            triangle_materials: Vec::new(),
            point_lights: Vec::new(),
            light_box: None,
            rrf_lights: None,
            camera_region: None,
            warnings: Warnings::default(),
            vertex_normals: Vec::new(),
            quad_normals: Vec::new(),
            triangle_normals: Vec::new(),
        }
    }

    pub fn cornell_box() -> Scene {
        file::parse(CORNELL_BOX_TOML, CORNELL_BOX_NAME, Path::new(".")).expect("the built-in Cornell box parses")
    }

    /// Parses a scene from TOML text; `name` stands for the file in messages, and meshes are
    /// found relative to the current folder.
    pub fn from_toml(src: &str, name: &str) -> Result<Scene, SceneError> {
        file::parse(src, name, Path::new("."))
    }

    /// The same with meshes found relative to `dir`.
    pub fn from_toml_in(src: &str, name: &str, dir: &Path) -> Result<Scene, SceneError> {
        file::parse(src, name, dir)
    }

    /// Loads a scene file (and the meshes it names, relative to its folder): radiant's TOML,
    /// or a Mitsuba 3 XML scene (`.xml`, the subset radiant renders exactly).
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        let shown = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| SceneError::Io { path: shown.clone(), source })?;
        if let Some(what) = not_a_scene(path, &bytes) {
            return Err(SceneError::NotAScene { path: shown, what });
        }
        let text = String::from_utf8(bytes).map_err(|e| SceneError::NotAScene {
            path: shown.clone(),
            what: format!(
                "not text (byte {} is not UTF-8): a scene is a TOML or Mitsuba XML file",
                e.utf8_error().valid_up_to()
            ),
        })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("xml")) {
            return mitsuba::parse(&text, &shown, dir);
        }
        file::parse(&text, &shown, dir)
    }

    /// Parses Mitsuba 3 XML text; meshes are found relative to `dir`.
    pub fn from_mitsuba_xml(src: &str, name: &str, dir: &Path) -> Result<Scene, SceneError> {
        mitsuba::parse(src, name, dir)
    }

    /// The scene under a translation or uniform scale of space (geometry, camera, point
    /// lights), e.g. to test that results do not depend on where or at what size a scene is
    /// modelled. Vertex normals are kept as they are, which is right for exactly those maps
    /// (a rotation or a shear would have to turn them: not supported). Point lights keep their
    /// intensity, so under a scale their irradiance changes as 1/d² does.
    pub fn transformed(&self, f: impl Fn(Vec3A) -> Vec3A) -> Scene {
        let mut s = self.clone();
        s.quads = self.quads.iter().map(|q| Quad::new(q.vertices().map(&f))).collect();
        s.triangles = self.triangles.iter().map(|t| Triangle { v: t.v.map(&f) }).collect();
        for l in &mut s.point_lights {
            l.position = f(l.position);
        }
        let (p, at) = (f(self.camera.position), f(self.camera.look_at));
        s.camera.position = p;
        s.camera.look_at = at;
        s
    }

    /// A hash of what the image depends on (camera, materials, geometry; not the file name or
    /// render settings): parts of one render must agree on it. FNV-1a over the exact values.
    pub fn content_hash(&self) -> u64 {
        let mut h = self.world_fnv();
        h.text(&format!("{:?}{:?}", self.camera, self.point_lights));
        h.0
    }

    /// A hash of what the scene holds without the camera (shapes, materials, normals): a
    /// radiance regression model serves any camera of the scene it was trained on.
    pub fn world_hash(&self) -> u64 {
        self.world_fnv().0
    }

    /// The geometry as the bits of its floats (formatting a million-triangle mesh as text
    /// took seconds); the few materials as text.
    fn world_fnv(&self) -> Fnv {
        let mut h = Fnv::default();
        h.text(&format!("{:?}", self.materials));
        let bits = |v: &Vec3A| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
        // Each list after its length, so no two scenes give the same sequence of words.
        let len = |n: usize| std::iter::once(n as u32);
        h.words(len(self.quads.len()).chain(self.quads.iter().flat_map(|q| q.vertices()).flat_map(|v| bits(&v))));
        h.words(self.quad_materials.iter().copied());
        h.words(len(self.triangles.len()).chain(self.triangles.iter().flat_map(|t| t.v.iter().flat_map(bits))));
        h.words(self.triangle_materials.iter().copied());
        // Only scenes with vertex normals hash them, so flat scenes hash no empty lists.
        if !self.vertex_normals.is_empty() {
            h.words(
                len(self.vertex_normals.len()).chain(self.vertex_normals.iter().flat_map(|n| n.iter().flat_map(bits))),
            );
            h.words(
                len(self.quad_normals.len()).chain(self.quad_normals.iter().chain(&self.triangle_normals).copied()),
            );
        }
        h
    }

    pub fn prim_count(&self) -> usize {
        self.quads.len() + self.triangles.len()
    }

    #[inline]
    pub fn shape(&self, prim: u32) -> Shape {
        let p = prim as usize;
        if p < self.quads.len() {
            Shape::Quad(self.quads[p])
        } else {
            Shape::Triangle(self.triangles[p - self.quads.len()])
        }
    }

    #[inline]
    pub fn material(&self, prim: u32) -> &Material {
        &self.materials[self.material_index(prim) as usize]
    }

    /// The index of primitive `prim`'s material in `materials`.
    #[inline]
    pub fn material_index(&self, prim: u32) -> u32 {
        let p = prim as usize;
        if p < self.quads.len() {
            self.quad_materials[p]
        } else {
            self.triangle_materials[p - self.quads.len()]
        }
    }

    /// The vertex normals of a smoothly shaded primitive; `None` where it shades flat.
    #[inline]
    pub fn vertex_normals_of(&self, prim: u32) -> Option<&[Vec3A; 4]> {
        let p = prim as usize;
        let k = if p < self.quads.len() {
            self.quad_normals.get(p)
        } else {
            self.triangle_normals.get(p - self.quads.len())
        };
        k.filter(|&&k| k != FLAT).map(|&k| &self.vertex_normals[k as usize])
    }

    /// Unnormalised geometric normal of a primitive (constant over flat primitives).
    #[inline]
    pub fn normal_raw(&self, prim: u32) -> Vec3A {
        let p = prim as usize;
        if p < self.quads.len() {
            self.quads[p].normal_raw()
        } else {
            self.triangles[p - self.quads.len()].normal_raw()
        }
    }

    /// The largest vertex coordinate magnitude of a primitive: the scale of the rounding in
    /// intersection tests against it (see `geometry::offset_origin`).
    #[inline]
    pub fn prim_scale(&self, prim: u32) -> f32 {
        let p = prim as usize;
        let m = if p < self.quads.len() {
            self.quads[p].vertices().into_iter().fold(Vec3A::ZERO, |m, v| m.max(v.abs()))
        } else {
            self.triangles[p - self.quads.len()].v.into_iter().fold(Vec3A::ZERO, |m, v| m.max(v.abs()))
        };
        m.max_element()
    }

    pub fn bounds(&self) -> Aabb {
        let q = self.quads.iter().fold(Aabb::EMPTY, |b, q| b.union(Aabb::from_points(&q.vertices())));
        self.triangles.iter().fold(q, |b, t| b.union(t.bounds()))
    }

    /// Adds a polygon of 3 or 4 vertices (or more, fan-triangulated): convex planar quads stay
    /// quads, non-planar and concave ones are split into two triangles with a warning, and
    /// zero-area ones are an error naming `item`.
    pub(crate) fn add_polygon(&mut self, v: &[Vec3A], material: u32, path: &str, item: &str) -> Result<(), SceneError> {
        self.add_smooth_polygon(v, None, material, path, item)
    }

    /// `add_polygon` with a vertex normal per vertex (`normals[i]` belongs to `v[i]`): the
    /// pieces shade with the interpolated normal. Zero or non-finite normals shade the face
    /// flat, with a warning.
    pub(crate) fn add_smooth_polygon(
        &mut self,
        v: &[Vec3A],
        normals: Option<&[Vec3A]>,
        material: u32,
        path: &str,
        item: &str,
    ) -> Result<(), SceneError> {
        let invalid = |message: String| SceneError::Invalid { path: path.to_string(), item: item.to_string(), message };
        if let Some(bad) = v.iter().find(|p| !p.is_finite()) {
            return Err(invalid(format!("vertex {bad} is not finite")));
        }
        let normals: Option<Vec<Vec3A>> = match normals {
            Some(ns) if ns.len() == v.len() && ns.len() >= 3 => {
                let unit: Option<Vec<Vec3A>> = ns.iter().map(|n| n.try_normalize()).collect();
                if unit.is_none() {
                    self.warnings.push(path, item, Problem::BadNormals);
                }
                unit
            }
            _ => None,
        };
        let corner = |i: usize| normals.as_ref().map(|ns| ns[i]);
        match v.len() {
            3 => {
                self.add_triangle(Triangle::new(v[0], v[1], v[2]), material).map_err(invalid)?;
                self.smooth_triangle([0, 1, 2].map(corner));
                Ok(())
            }
            4 => {
                let p = [v[0], v[1], v[2], v[3]];
                self.warnings.count_quad(path);
                match quad::classify(p) {
                    QuadClass::Convex => {
                        self.quads.push(Quad::new(p));
                        self.quad_materials.push(material);
                        if let Some(ns) = &normals {
                            let k = self.push_normals([ns[0], ns[1], ns[2], ns[3]]);
                            self.quad_normals.resize(self.quads.len() - 1, FLAT);
                            self.quad_normals.push(k);
                        }
                        Ok(())
                    }
                    QuadClass::NonPlanar { deviation } => {
                        self.warnings.push(path, item, Problem::NonPlanarQuad { deviation });
                        self.add_split(p, 0, material, &corner).map_err(invalid)
                    }
                    QuadClass::Concave { reflex } => {
                        self.warnings.push(path, item, Problem::ConcaveQuad { reflex });
                        self.add_split(p, reflex, material, &corner).map_err(invalid)
                    }
                    QuadClass::Degenerate => Err(invalid("degenerate quad (zero area or collinear vertices)".into())),
                }
            }
            n if n > 4 => {
                for i in 1..n - 1 {
                    self.add_triangle(Triangle::new(v[0], v[i], v[i + 1]), material).map_err(invalid)?;
                    self.smooth_triangle([0, i, i + 1].map(corner));
                }
                Ok(())
            }
            n => Err(invalid(format!("a polygon needs at least 3 vertices, found {n}"))),
        }
    }

    fn push_normals(&mut self, n: [Vec3A; 4]) -> u32 {
        self.vertex_normals.push(n);
        (self.vertex_normals.len() - 1) as u32
    }

    /// Records the last triangle's vertex normals, if it has them.
    fn smooth_triangle(&mut self, n: [Option<Vec3A>; 3]) {
        if let [Some(a), Some(b), Some(c)] = n {
            let k = self.push_normals([a, b, c, Vec3A::ZERO]);
            self.triangle_normals.resize(self.triangles.len() - 1, FLAT);
            self.triangle_normals.push(k);
        }
    }

    fn add_split(
        &mut self,
        p: [Vec3A; 4],
        at: usize,
        material: u32,
        corner: &dyn Fn(usize) -> Option<Vec3A>,
    ) -> Result<(), String> {
        // `quad::split`'s triangles: (at, at+1, at+2) and (at, at+2, at+3), corners mod 4.
        let c = |k: usize| corner((at + k) % 4);
        for (t, ks) in quad::split(p, at).into_iter().zip([[0, 1, 2], [0, 2, 3]]) {
            self.add_triangle(t, material)?;
            self.smooth_triangle(ks.map(c));
        }
        Ok(())
    }

    fn add_triangle(&mut self, t: Triangle, material: u32) -> Result<(), String> {
        let longest = (0..3).map(|i| (t.v[i] - t.v[(i + 1) % 3]).length_squared()).fold(0.0, f32::max);
        // Twice the area against the longest edge squared: a scale-free sliver measure.
        let twice_area = t.normal_raw().length();
        if !(longest.is_finite() && twice_area.is_finite()) {
            let size = (0..3).map(|i| (t.v[i] - t.v[(i + 1) % 3]).as_dvec3().length()).fold(0.0, f64::max);
            return Err(format!(
                "triangle too large: an edge of {size:.3e} overflows 32-bit floats once squared (is the scale right?)"
            ));
        }
        if twice_area <= 1e-7 * longest {
            return Err("degenerate triangle (zero area)".into());
        }
        self.triangles.push(t);
        self.triangle_materials.push(material);
        Ok(())
    }
}

/// FNV-1a over the bytes of `text`.
/// FNV-1a, 64 bits, over bytes (text) and 32-bit words (one step per word: the geometry).
struct Fnv(u64);

impl Default for Fnv {
    fn default() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv {
    const PRIME: u64 = 0x0000_0100_0000_01b3;

    fn text(&mut self, text: &str) {
        self.words(text.bytes().map(u32::from));
    }

    fn words(&mut self, words: impl Iterator<Item = u32>) {
        self.0 = words.fold(self.0, |h, w| (h ^ w as u64).wrapping_mul(Self::PRIME));
    }
}

/// The built-in Cornell box plus the faces of OBJ text `data` (one white material): how the
/// fuzz target and its regression tests reach the OBJ import.
pub fn obj_from_bytes(data: &[u8]) -> Result<Scene, SceneError> {
    static BASE: std::sync::OnceLock<Scene> = std::sync::OnceLock::new();
    let mut scene = BASE.get_or_init(Scene::cornell_box).clone();
    obj::load_bytes(&mut scene, data, 0)?;
    Ok(scene)
}

/// The built-in Cornell box plus the faces of PLY data `data` (one white material): the PLY
/// fuzz target's way in.
pub fn ply_from_bytes(data: &[u8]) -> Result<Scene, SceneError> {
    static BASE: std::sync::OnceLock<Scene> = std::sync::OnceLock::new();
    let mut scene = BASE.get_or_init(Scene::cornell_box).clone();
    ply::load_bytes(&mut scene, data, 0)?;
    Ok(scene)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn world_hash_changes_with_any_vertex_bit_material_or_normal() {
        let base = obj_from_bytes(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
        let h = base.world_hash();
        let nudge = |v: Vec3A| Vec3A::new(f32::from_bits(v.x.to_bits() ^ 1), v.y, v.z);
        let mut s = base.clone();
        s.triangles[0] = Triangle::new(nudge(s.triangles[0].v[0]), s.triangles[0].v[1], s.triangles[0].v[2]);
        assert_ne!(s.world_hash(), h, "one ulp of a triangle vertex");
        let mut s = base.clone();
        let q = s.quads[3].vertices();
        s.quads[3] = Quad::new([q[0], q[1], q[2], nudge(q[3])]);
        assert_ne!(s.world_hash(), h, "one ulp of a quad vertex");
        let mut s = base.clone();
        s.quad_materials.swap(0, 4);
        assert_ne!(s.world_hash(), h, "materials swapped between quads");
        let mut s = base.clone();
        s.triangle_materials[0] ^= 1;
        assert_ne!(s.world_hash(), h, "the triangle's material");
        let mut s = base.clone();
        s.vertex_normals.push([Vec3A::Z; 4]);
        s.triangle_normals = vec![0];
        assert_ne!(s.world_hash(), h, "a smooth-shaded triangle");
        let mut q = s.clone();
        (q.quad_normals, q.triangle_normals) = (vec![0], vec![]);
        assert_ne!(q.world_hash(), s.world_hash(), "the smooth face is a quad, not the triangle");
        assert_eq!(base.clone().world_hash(), h, "the same scene");
    }

    #[test]
    fn cornell_box_is_all_quads_with_one_light() {
        let s = Scene::cornell_box();
        assert!(s.warnings.is_empty(), "{:?}", s.warnings.summary());
        assert_eq!(s.triangles.len(), 0);
        // 5 walls, 1 light, 5 + 5 block faces.
        assert_eq!(s.quads.len(), 16);
        let lights: Vec<u32> =
            (0..s.prim_count() as u32).filter(|&p| s.material(p).emission.max_element() > 0.0).collect();
        assert_eq!(lights.len(), 1);
        // The light faces down into the box.
        assert!(s.normal_raw(lights[0]).normalize().dot(-Vec3A::Y) > 0.999);
        assert_eq!(s.camera.position, Vec3A::new(278.0, 273.0, -800.0));
    }

    #[test]
    fn camera_region_contains_eyes_in_its_box_looking_through_its_target() {
        let point = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell_point.toml");
        let scene = Scene::load(&point).unwrap();
        let r = scene.camera_region.expect("the point-lit box has a camera region");
        let cam = |e: [f32; 3], t: [f32; 3]| CameraDesc { position: e.into(), look_at: t.into(), ..scene.camera };
        assert!(r.contains(&scene.camera), "the scene's own camera");
        // The look-at point may lie before the target box: its line of sight counts.
        assert!(r.contains(&cam([278.0, 273.0, -800.0], [278.0, 273.0, -700.0])));
        assert!(!r.contains(&cam([278.0, 273.0, -1250.0], [278.0, 273.0, 400.0])), "eye behind the box");
        assert!(!r.contains(&cam([278.0, 273.0, -800.0], [278.0, 0.0, 100.0])), "looks at the front floor");
        assert!(!r.contains(&cam([278.0, 273.0, -800.0], [278.0, 273.0, -900.0])), "looks away");
        // The world hash ignores the camera; the content hash does not.
        let moved = Scene { camera: cam([120.0, 380.0, -500.0], [330.0, 200.0, 300.0]), ..scene.clone() };
        assert_eq!(moved.world_hash(), scene.world_hash());
        assert_ne!(moved.content_hash(), scene.content_hash());
    }

    #[test]
    fn a_camera_region_needs_all_four_corners_in_order() {
        let src =
            std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell_point.toml")).unwrap();
        let err = |from: &str, to: &str| {
            let text = src.replace(from, to);
            assert_ne!(text, src, "{from}");
            Scene::from_toml(&text, "p.toml").unwrap_err().to_string()
        };
        let e = err("target_max = [556, 548.8, 559.2]\n", "");
        assert!(e.contains("rrf: target_max is missing"), "{e}");
        let e = err("camera_max = [428, 423, -650]", "camera_max = [428, 423, -1000]");
        assert!(e.contains("camera_min [128, 123, -950] exceeds camera_max [428, 423, -1000]"), "{e}");
        let e = err("target_min = [0, 0, 280]", "target_min = [0, nan, 280]");
        assert!(e.contains("rrf.target_min"), "{e}");
    }

    #[test]
    fn shipped_cornell_file_is_the_built_in_scene() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell_box.toml");
        let from_file = Scene::load(&path).unwrap();
        let built_in = Scene::cornell_box();
        assert_eq!(from_file.quads, built_in.quads);
        assert_eq!(from_file.materials, built_in.materials);
        assert_eq!(from_file.camera, built_in.camera);
        assert_eq!(from_file.settings, built_in.settings);
    }

    #[test]
    fn every_shipped_scene_loads() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
        let mut n = 0;
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let s = Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
                assert!(s.prim_count() > 0 && !crate::light::Lights::new(&s).is_empty(), "{}", path.display());
                n += 1;
            }
        }
        assert!(n >= 3);
    }
}
