//! The fuzz seeds (and every crash the fuzzers ever find, added here) through the parser and
//! the OBJ import: a scene or an error, never a panic.

use std::path::Path;

fn files(dir: &str) -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    std::fs::read_dir(dir).unwrap().map(|e| std::fs::read(e.unwrap().path()).unwrap()).collect()
}

#[test]
fn scene_parser_survives_seeds_and_mutations() {
    let seeds = files("fuzz/seeds/scene");
    assert!(!seeds.is_empty());
    for seed in seeds {
        let text = String::from_utf8_lossy(&seed).into_owned();
        // The seed itself, and every truncation of it (half-written files are common input).
        for end in (0..text.len()).step_by(7).chain([text.len()]) {
            if let Some(t) = text.get(..end) {
                let _ = radiant::scene::Scene::from_toml_in(t, "fuzz.toml", Path::new("/nonexistent-fuzz-dir"));
            }
        }
    }
}

#[test]
fn obj_import_survives_seeds_and_mutations() {
    for seed in files("fuzz/seeds/obj") {
        for end in (0..seed.len()).step_by(3).chain([seed.len()]) {
            let _ = radiant::scene::obj_from_bytes(&seed[..end]);
        }
        // Indices out of range and non-numbers must be errors.
        for bad in [&b"v 0 0 0\nf 1 2 3\n"[..], b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -9\n", b"v a b c\nf 1 2 3\n"] {
            assert!(radiant::scene::obj_from_bytes(bad).is_err(), "{}", String::from_utf8_lossy(bad));
        }
    }
}

#[test]
fn a_device_file_as_mesh_is_refused_not_read_forever() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("s.toml");
    std::fs::write(
        &scene,
        "[camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\nfov_y = 40\n[materials.m]\ntype = \"lambert\"\nemission = [1, 1, 1]\n[[meshes]]\nfile = \"/dev/zero\"\nmaterial = \"m\"\n",
    )
    .unwrap();
    let e = radiant::scene::Scene::load(&scene).unwrap_err().to_string();
    assert!(e.contains("/dev/zero") && e.contains("not a regular file"), "{e}");
}

#[test]
fn ply_import_survives_seeds_and_mutations() {
    let seeds = files("fuzz/seeds/ply");
    assert!(seeds.len() >= 3);
    for seed in seeds {
        assert!(radiant::scene::ply_from_bytes(&seed).is_ok(), "a seed must load");
        // Every truncation, and every byte flipped in turn: a scene or an error.
        for end in (0..seed.len()).step_by(3) {
            assert!(radiant::scene::ply_from_bytes(&seed[..end]).is_err(), "cut at {end} accepted");
        }
        for i in 0..seed.len() {
            let mut bad = seed.clone();
            bad[i] ^= 0x5a;
            let _ = radiant::scene::ply_from_bytes(&bad);
        }
    }
}

#[test]
fn mitsuba_xml_reader_survives_seeds_and_mutations() {
    let seeds = files("fuzz/seeds/mitsuba");
    assert!(seeds.len() >= 2);
    let dir = Path::new("/nonexistent-fuzz-dir");
    for seed in seeds {
        let text = String::from_utf8(seed).unwrap();
        for end in (0..text.len()).step_by(5) {
            if let Some(t) = text.get(..end) {
                let _ = radiant::scene::Scene::from_mitsuba_xml(t, "fuzz.xml", dir);
            }
        }
        // Every attribute value replaced by something else a file could hold.
        for bad in ["", "-1", "nan", "1e40", "$x", "a, b, c", "0, 0, 0"] {
            let mutated = each_value_replaced(&text, bad);
            let _ = radiant::scene::Scene::from_mitsuba_xml(&mutated, "fuzz.xml", dir);
        }
    }
}

/// Replaces the k-th `value="..."` for each k in turn (one at a time), returning the last;
/// each intermediate document goes through the reader as well.
fn each_value_replaced(text: &str, with: &str) -> String {
    let mut last = text.to_string();
    let mut start = 0;
    while let Some(i) = text[start..].find("value=\"") {
        let open = start + i + 7;
        let Some(len) = text[open..].find('"') else { break };
        last = format!("{}{with}{}", &text[..open], &text[open + len..]);
        let _ = radiant::scene::Scene::from_mitsuba_xml(&last, "fuzz.xml", Path::new("/nonexistent-fuzz-dir"));
        start = open + len;
    }
    last
}
