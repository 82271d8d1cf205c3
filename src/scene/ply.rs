//! PLY meshes (ASCII, binary little- and big-endian) through ply-rs-bw: the `vertex`
//! element's x, y, z and the `face` element's index lists. Faces follow the OBJ rules (planar
//! convex quads stay quads, larger polygons are fan-triangulated); other elements and
//! properties are read past and ignored. PLY has no materials: the scene names one.

use super::{Scene, SceneError};
use glam::{Affine3A, Vec3A};
use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{ElementDef, Property, PropertyAccess, PropertyAccessResult, PropertyType};
use std::io::BufRead;
use std::path::Path;

pub(super) fn load(
    scene: &mut Scene,
    path: &Path,
    transform: Affine3A,
    material: Option<u32>,
    smooth: bool,
) -> Result<(), SceneError> {
    let shown = path.display().to_string();
    super::obj::check_mesh_file(path, &shown, "PLY")?;
    let Some(material) = material else {
        return Err(invalid(&shown, "PLY", "has no materials: set material on the mesh in the scene".into()));
    };
    let file = std::fs::File::open(path).map_err(|source| SceneError::Io { path: shown.clone(), source })?;
    add(scene, &shown, std::io::BufReader::new(file), transform, material, smooth)
}

/// PLY bytes from memory with one material for every face: the fuzz target's way in.
pub(super) fn load_bytes(scene: &mut Scene, data: &[u8], material: u32) -> Result<(), SceneError> {
    add(scene, "<bytes>", data, Affine3A::IDENTITY, material, true)
}

/// The parser's message on one line: its first line and its cause, without the echoed input
/// (which may be binary).
fn one_line(e: &ply_rs_bw::parser::ParseError) -> String {
    let text = e.to_string();
    let mut lines = text.lines().map(str::trim).filter(|l| !l.is_empty());
    let first = lines.next().unwrap_or("malformed").to_string();
    match lines.find_map(|l| l.strip_prefix("Error: ")) {
        Some(cause) if cause != first => format!("{first} ({cause})"),
        _ => first,
    }
}

fn invalid(path: &str, item: &str, message: String) -> SceneError {
    SceneError::Invalid { path: path.to_string(), item: item.to_string(), message }
}

/// One vertex: its position and normal (NaN until set, so a missing or non-finite
/// position is caught).
struct Vertex([f32; 6]);

impl PropertyAccess for Vertex {
    fn new() -> Self {
        Vertex([f32::NAN; 6])
    }
    fn set_property(&mut self, name: &str, p: Property) -> PropertyAccessResult {
        let k = match name {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            "nx" => 3,
            "ny" => 4,
            "nz" => 5,
            _ => return PropertyAccessResult::Ignored,
        };
        match p.to_f32_lossy() {
            Some(v) => {
                self.0[k] = v;
                PropertyAccessResult::Set
            }
            None => PropertyAccessResult::UnsupportedType,
        }
    }
}

/// One face's vertex indices; `None` where an index is negative.
struct Face(Option<Vec<u32>>);

impl PropertyAccess for Face {
    fn new() -> Self {
        Face(Some(Vec::new()))
    }
    fn set_property(&mut self, name: &str, p: Property) -> PropertyAccessResult {
        if name != "vertex_indices" && name != "vertex_index" {
            return PropertyAccessResult::Ignored;
        }
        let floats = matches!(p, Property::ListFloat(_) | Property::ListDouble(_));
        if floats {
            return PropertyAccessResult::UnsupportedType;
        }
        self.0 = p.to_u32_list();
        PropertyAccessResult::Set
    }
}

/// Anything else in the file, read past.
struct Skip;

impl PropertyAccess for Skip {
    fn new() -> Self {
        Skip
    }
}

/// Whether `element` has a scalar property `name` (or a list, with `list`).
fn has(element: &ElementDef, name: &str, list: bool) -> bool {
    element.properties.get(name).is_some_and(|p| matches!(p.data_type, PropertyType::List(..)) == list)
}

fn add<R: BufRead>(
    scene: &mut Scene,
    shown: &str,
    source: R,
    transform: Affine3A,
    material: u32,
    smooth: bool,
) -> Result<(), SceneError> {
    let mut reader = Reader::new(source);
    let header = Parser::<Skip>::new()
        .read_header(&mut reader)
        .map_err(|e| invalid(shown, "PLY header", format!("cannot parse: {}", one_line(&e))))?;
    let Some(vdef) = header.elements.get("vertex") else {
        return Err(invalid(shown, "PLY header", "has no vertex element".into()));
    };
    if let Some(axis) = ["x", "y", "z"].into_iter().find(|a| !has(vdef, a, false)) {
        return Err(invalid(shown, "element vertex", format!("has no scalar property {axis}")));
    }
    let Some(fdef) = header.elements.get("face") else {
        return Err(invalid(shown, "PLY header", "has no face element".into()));
    };
    if !has(fdef, "vertex_indices", true) && !has(fdef, "vertex_index", true) {
        return Err(invalid(shown, "element face", "has no vertex_indices list".into()));
    }

    // Elements come in header order; each is read whole.
    let (mut vertices, mut faces) = (Vec::new(), Vec::new());
    for (name, def) in header.elements.iter() {
        let item = format!("element {name}");
        let cannot = |e: ply_rs_bw::parser::ParseError| {
            invalid(shown, &item, format!("cannot read its {} declared entries: {}", def.count, one_line(&e)))
        };
        match name.as_str() {
            "vertex" => {
                vertices =
                    Parser::<Vertex>::new().read_payload_for_element(&mut reader, def, &header).map_err(cannot)?
            }
            "face" => {
                faces = Parser::<Face>::new().read_payload_for_element(&mut reader, def, &header).map_err(cannot)?
            }
            _ => {
                Parser::<Skip>::new().read_payload_for_element(&mut reader, def, &header).map_err(cannot)?;
            }
        }
    }
    if faces.is_empty() {
        return Err(invalid(shown, "element face", "is empty".into()));
    }

    let mut positions = Vec::with_capacity(vertices.len());
    for (i, v) in vertices.iter().enumerate() {
        let p = Vec3A::new(v.0[0], v.0[1], v.0[2]);
        if !p.is_finite() {
            return Err(invalid(shown, &format!("vertex {i}"), format!("position {p} is not finite")));
        }
        positions.push(transform.transform_point3a(p));
    }
    // Normals where the vertex element has all three (a bad one shades its faces flat).
    let smooth = smooth && ["nx", "ny", "nz"].into_iter().all(|a| has(vdef, a, false));
    let normal_map = transform.matrix3.inverse().transpose();
    let normals: Vec<Vec3A> = match smooth {
        true => vertices.iter().map(|v| normal_map * Vec3A::new(v.0[3], v.0[4], v.0[5])).collect(),
        false => Vec::new(),
    };
    let (mut verts, mut vnormals) = (Vec::new(), Vec::new());
    for (k, face) in faces.iter().enumerate() {
        // Faces are numbered from 1 as in OBJ; PLY's indices count from 0.
        let item = format!("face {}", k + 1);
        let Some(idx) = &face.0 else {
            return Err(invalid(shown, &item, "has a negative vertex index".into()));
        };
        verts.clear();
        vnormals.clear();
        for &i in idx {
            let Some(&p) = positions.get(i as usize) else {
                return Err(invalid(
                    shown,
                    &item,
                    format!("vertex index {i} out of range (the file has {} vertices)", positions.len()),
                ));
            };
            verts.push(p);
            if smooth {
                vnormals.push(normals[i as usize]);
            }
        }
        let ns = smooth.then_some(vnormals.as_slice());
        scene.add_smooth_polygon(&verts, ns, material, shown, &item)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit quad in z = 0 (vertices 0–3), a triangle above it (4–6) and a pentagon (7–11).
    const POINTS: [[f32; 3]; 12] = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 1.0],
        [0.0, 1.0, 1.0],
        [2.0, 0.0, 0.0],
        [3.0, 0.0, 0.0],
        [3.5, 1.0, 0.0],
        [2.5, 2.0, 0.0],
        [1.5, 1.0, 0.0],
    ];
    const FACES: [&[u32]; 3] = [&[0, 1, 2, 3], &[4, 5, 6], &[7, 8, 9, 10, 11]];

    fn header(format: &str) -> String {
        format!(
            "ply\nformat {format} 1.0\ncomment made by radiant's tests\nelement vertex 12\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nelement face 3\nproperty list uchar int vertex_indices\nproperty int flags\nelement edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n"
        )
    }

    fn ascii() -> Vec<u8> {
        let mut s = header("ascii");
        for p in POINTS {
            s += &format!("{} {} {} 200\n", p[0], p[1], p[2]);
        }
        for f in FACES {
            s += &format!("{} {} 7\n", f.len(), f.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(" "));
        }
        s += "0 1\n";
        s.into_bytes()
    }

    fn binary(big: bool) -> Vec<u8> {
        let mut b = header(if big { "binary_big_endian" } else { "binary_little_endian" }).into_bytes();
        let f32b = |v: f32| if big { v.to_be_bytes() } else { v.to_le_bytes() };
        let i32b = |v: i32| if big { v.to_be_bytes() } else { v.to_le_bytes() };
        for p in POINTS {
            for c in p {
                b.extend(f32b(c));
            }
            b.push(200);
        }
        for f in FACES {
            b.push(f.len() as u8);
            for &i in f {
                b.extend(i32b(i as i32));
            }
            b.extend(i32b(7));
        }
        b.extend(i32b(0));
        b.extend(i32b(1));
        b
    }

    fn load(data: &[u8]) -> Result<Scene, String> {
        let mut scene = Scene::cornell_box();
        let (q, t) = (scene.quads.len(), scene.triangles.len());
        load_bytes(&mut scene, data, 0).map_err(|e| e.to_string())?;
        scene.quads.drain(..q);
        scene.triangles.drain(..t);
        Ok(scene)
    }

    #[test]
    fn ascii_and_both_binary_encodings_give_the_same_faces() {
        let a = load(&ascii()).unwrap();
        // The quad stays a quad, the triangle a triangle, the pentagon becomes a fan of three.
        assert_eq!((a.quads.len(), a.triangles.len()), (1, 4));
        assert_eq!(a.quads[0].vertices(), [0, 1, 2, 3].map(|i| Vec3A::from_array(POINTS[i])));
        assert_eq!(a.triangles[0].v, [4, 5, 6].map(|i| Vec3A::from_array(POINTS[i])));
        for big in [false, true] {
            let b = load(&binary(big)).unwrap();
            assert_eq!(b.quads.iter().map(|q| q.vertices()).collect::<Vec<_>>(), vec![a.quads[0].vertices()]);
            assert_eq!(
                b.triangles.iter().map(|t| t.v).collect::<Vec<_>>(),
                a.triangles.iter().map(|t| t.v).collect::<Vec<_>>()
            );
        }
    }

    #[test]
    fn vertex_normals_are_read_and_zero_ones_shade_flat_with_one_warning() {
        let ply = |n: &str| {
            format!("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 {n}\n1 1 0 0 0 1\n3 0 1 2\n3 1 3 2\n")
        };
        let s = load(ply("0 0.6 0.8").as_bytes()).unwrap();
        assert_eq!(s.vertex_normals.len(), 2);
        assert!((s.vertex_normals[0][2] - Vec3A::new(0.0, 0.6, 0.8)).length() < 1e-6);
        let s = load(ply("0 0 0").as_bytes()).unwrap();
        assert_eq!(s.vertex_normals.len(), 0);
        assert_eq!(s.warnings.summary().len(), 1, "{:?}", s.warnings.summary());
        assert!(s.warnings.summary()[0]
            .contains("2 faces have a zero or non-finite vertex normal (first: face 1); they are shaded flat"));
    }

    #[test]
    fn integer_coordinates_and_unsigned_index_lists_are_read() {
        let ply = "ply\nformat ascii 1.0\nelement vertex 3\nproperty short x\nproperty short y\nproperty short z\nelement face 1\nproperty list uchar uint vertex_index\nend_header\n0 0 0\n4 0 0\n0 4 0\n3 0 1 2\n";
        let s = load(ply.as_bytes()).unwrap();
        assert_eq!(s.triangles[0].v[1], Vec3A::new(4.0, 0.0, 0.0));
    }

    #[test]
    fn bad_files_are_refused_naming_the_element_or_face() {
        let ascii = String::from_utf8(ascii()).unwrap();
        let cases: Vec<(String, &str)> = vec![
            (ascii.replace("4 5 6 7", "4 5 16 7"), "face 2: vertex index 16 out of range (the file has 12 vertices)"),
            (ascii.replace("3 4 5 6 7", "2 4 5 7"), "face 2: a polygon needs at least 3 vertices, found 2"),
            (ascii.replace("3 4 5 6 7", "3 4 -5 6 7"), "face 2: has a negative vertex index"),
            (ascii.replacen("1 0 0 200", "nan 0 0 200", 1), "element vertex: cannot read its 12 declared entries: Line 17"),
            (ascii.replace("element edge 1", "element edge 2"), "element edge: cannot read its 2 declared entries"),
            (ascii.replace("property float z\n", ""), "element vertex: has no scalar property z"),
            (ascii.replace("list uchar int vertex_indices", "list uchar int corners"), "element face: has no vertex_indices list"),
            ("ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n".into(), "PLY header: has no face element"),
            ("not a ply file\n".into(), "PLY header: cannot parse"),
        ];
        for (data, want) in cases {
            let e = load(data.as_bytes()).err().unwrap_or_else(|| panic!("accepted: {want}"));
            assert!(e.contains(want), "'{want}' missing from: {e}");
        }
        // Binary numbers can be infinite or NaN: refused by vertex.
        let mut inf = binary(false);
        let at = header("binary_little_endian").len() + 13;
        inf[at..at + 4].copy_from_slice(&f32::INFINITY.to_le_bytes());
        let e = load(&inf).unwrap_err();
        assert!(e.contains("vertex 1: position [inf, 0, 0] is not finite"), "{e}");
        // Binary data cut short anywhere is an error naming the element it was in.
        let b = binary(false);
        let payload = header("binary_little_endian").len();
        assert_eq!(b.len(), payload + 12 * 13 + (21 + 17 + 25) + 8);
        for cut in [payload + 5, payload + 12 * 13 + 2, b.len() - 3] {
            let e = load(&b[..cut]).unwrap_err();
            assert!(e.contains("element ") && e.contains("cannot read") && !e.contains('\n'), "{cut}: {e}");
        }
    }
}
