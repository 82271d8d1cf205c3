//! OBJ/MTL meshes through tobj: Kd→kd, Ks→ks, Ns→Phong exponent, Ke→emission. Four-vertex
//! faces stay quads when planar and convex; every other face is triangulated.

use super::{file::make_material, Scene, SceneError};
use crate::Color;
use glam::{Affine3A, Vec3A};
use std::path::Path;

pub(super) fn load(
    scene: &mut Scene,
    path: &Path,
    transform: Affine3A,
    material: Option<u32>,
    smooth: bool,
) -> Result<(), SceneError> {
    let shown = path.display().to_string();
    check_mesh_file(path, &shown, "OBJ")?;
    let invalid = |item: String, message: String| SceneError::Invalid { path: shown.clone(), item, message };
    let (models, mtl) =
        tobj::load_obj(path, &OPTIONS).map_err(|e| invalid("OBJ".into(), format!("cannot parse: {e}")))?;
    add_models(scene, &shown, path, models, mtl, transform, material, smooth)
}

/// Refuses what cannot be a mesh file before reading it: a missing file, a device or pipe
/// (which would be read forever), or one too large for this machine to load. `kind` names
/// the format in messages.
pub(super) fn check_mesh_file(path: &Path, shown: &str, kind: &str) -> Result<(), SceneError> {
    // Read it ourselves first: the parsers' own open errors do not say why.
    let meta = std::fs::metadata(path).map_err(|source| SceneError::Io { path: shown.to_string(), source })?;
    let size = meta.len();
    let invalid = |message: String| SceneError::Invalid { path: shown.to_string(), item: kind.into(), message };
    if !meta.is_file() {
        return Err(invalid("is not a regular file".into()));
    }
    // The parsers hold the whole mesh in memory, and radiant's geometry and accelerators take
    // ~4× the text again: refuse a file that cannot fit before reading it. 4 GB of OBJ text is
    // also about 100M triangles, the most a render on one machine should be asked to hold.
    const MAX_MESH: u64 = 4_000_000_000;
    let avail = crate::system::available_memory();
    if size > MAX_MESH || size.saturating_mul(4) > avail {
        return Err(invalid(format!(
            "is {:.1} GB; the limit is {:.1} GB (loading needs about 4× the file, and the mesh limit is {:.0} GB, ~100M triangles)",
            size as f64 / 1e9,
            (avail / 4).min(MAX_MESH) as f64 / 1e9,
            MAX_MESH as f64 / 1e9
        )));
    }
    Ok(())
}

const OPTIONS: tobj::LoadOptions =
    tobj::LoadOptions { triangulate: false, single_index: false, ignore_points: true, ignore_lines: true };

/// OBJ text from memory into `scene` with one material for every face (no MTL): the fuzz
/// target's way in.
pub(super) fn load_bytes(scene: &mut Scene, data: &[u8], material: u32) -> Result<(), SceneError> {
    let shown = "<bytes>".to_string();
    let (models, mtl) =
        tobj::load_obj_buf(&mut std::io::BufReader::new(data), &OPTIONS, |_| Err(tobj::LoadError::OpenFileFailed))
            .map_err(|e| SceneError::Invalid {
                path: shown.clone(),
                item: "OBJ".into(),
                message: format!("cannot parse: {e}"),
            })?;
    add_models(scene, &shown, Path::new("<bytes>"), models, mtl, Affine3A::IDENTITY, Some(material), true)
}

#[allow(clippy::too_many_arguments)]
fn add_models(
    scene: &mut Scene,
    shown: &str,
    path: &Path,
    models: Vec<tobj::Model>,
    mtl: Result<Vec<tobj::Material>, tobj::LoadError>,
    transform: Affine3A,
    material: Option<u32>,
    smooth: bool,
) -> Result<(), SceneError> {
    let invalid = |item: String, message: String| SceneError::Invalid { path: shown.to_string(), item, message };

    // MTL materials become scene materials named "file.obj:name", created only when used.
    let mut mtl_index: Vec<Option<u32>> = Vec::new();
    // Without an override every face needs the library, so its failure is the error to name.
    let mtl = if material.is_none() {
        mtl.map_err(|e| {
            // tobj's error names no file: the OBJ's own mtllib lines do (read again only here).
            let libs: Vec<String> = std::fs::read_to_string(path)
                .unwrap_or_default()
                .lines()
                .filter_map(|l| l.trim().strip_prefix("mtllib "))
                .map(|l| l.trim().to_string())
                .collect();
            let named = if libs.is_empty() { String::new() } else { format!(" {}", libs.join(", ")) };
            invalid("MTL".into(), format!("cannot load the material library{named} (beside the OBJ): {e}"))
        })?
    } else {
        mtl.unwrap_or_default()
    };
    mtl_index.resize(mtl.len(), None);
    let file_name = path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();

    let mut face_no = 0usize;
    for model in &models {
        let mesh = &model.mesh;
        let m = match (material, mesh.material_id) {
            (Some(m), _) => m,
            (None, Some(id)) => {
                let Some(src) = mtl.get(id) else {
                    return Err(invalid(
                        format!("object '{}'", model.name),
                        format!("material #{id} is not in the MTL file"),
                    ));
                };
                match mtl_index[id] {
                    Some(m) => m,
                    None => {
                        let name = format!("{file_name}:{}", src.name);
                        let kd = Color::from(src.diffuse.unwrap_or([0.0; 3]));
                        let ks = src.specular.map(Color::from).filter(|ks| ks.max_element() > 0.0);
                        let exponent = ks.map(|_| src.shininess.unwrap_or(1.0));
                        let ke = Color::from(src.emissive.unwrap_or([0.0; 3]));
                        let mat = make_material(&name, kd, ks, exponent, ke)
                            .map_err(|msg| invalid(format!("material '{}'", src.name), msg))?;
                        let idx = scene.materials.len() as u32;
                        scene.materials.push(mat);
                        mtl_index[id] = Some(idx);
                        idx
                    }
                }
            }
            (None, None) => {
                return Err(invalid(
                    format!("object '{}'", model.name),
                    "has no material: add usemtl and an MTL file, or set material in the scene".into(),
                ))
            }
        };
        let pos = |i: u32| -> Vec3A {
            let i = i as usize * 3;
            transform.transform_point3a(Vec3A::new(mesh.positions[i], mesh.positions[i + 1], mesh.positions[i + 2]))
        };
        // Normals map by the inverse transpose; `vn` indices parallel the position indices.
        let normal_map = transform.matrix3.inverse().transpose();
        let has_normals = smooth && !mesh.normals.is_empty() && mesh.normal_indices.len() == mesh.indices.len();
        let normal = |i: u32| -> Option<Vec3A> {
            let i = i as usize * 3;
            let n = mesh.normals.get(i..i + 3)?;
            Some(normal_map * Vec3A::new(n[0], n[1], n[2]))
        };
        let arities: Vec<u32> =
            if mesh.face_arities.is_empty() { vec![3; mesh.indices.len() / 3] } else { mesh.face_arities.clone() };
        let mut start = 0usize;
        for arity in arities {
            face_no += 1;
            let idx = &mesh.indices[start..start + arity as usize];
            start += arity as usize;
            if let Some(&bad) = idx.iter().find(|&&i| i as usize * 3 + 2 >= mesh.positions.len()) {
                return Err(invalid(format!("face {face_no}"), format!("vertex index {} out of range", bad + 1)));
            }
            let verts: Vec<Vec3A> = idx.iter().map(|&i| pos(i)).collect();
            let item = format!("face {face_no} (object '{}')", model.name);
            let normals: Option<Vec<Vec3A>> = match has_normals {
                true => mesh.normal_indices[start - arity as usize..start].iter().map(|&i| normal(i)).collect(),
                false => None,
            };
            if has_normals && normals.is_none() {
                return Err(invalid(item, "normal index out of range".into()));
            }
            scene.add_smooth_polygon(&verts, normals.as_deref(), m, shown, &item)?;
        }
    }
    if face_no == 0 {
        return Err(invalid("OBJ".into(), "has no faces".into()));
    }
    Ok(())
}
