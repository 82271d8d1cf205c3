//! The command line: bad input gets one clear line naming the file and the item, exit code
//! 2, no panic and no output file; good input renders and compares.

use std::path::{Path, PathBuf};
use std::process::Command;

fn radiant() -> Command {
    Command::new(env!("CARGO_BIN_EXE_radiant"))
}

const GOOD: &str = r#"[camera]
position = [0, 1, 5]
look_at = [0, 0, 0]
fov_y = 40
[materials.white]
type = "lambert"
kd = [0.5, 0.5, 0.5]
[materials.lamp]
type = "lambert"
emission = [4, 4, 4]
[[quads]]
name = "floor"
material = "white"
vertices = [[-2, 0, -2], [-2, 0, 2], [2, 0, 2], [2, 0, -2]]
[[triangles]]
name = "lamp"
material = "lamp"
vertices = [[-1, 2, -1], [1, 2, -1], [0, 2, 1]]
"#;

/// Runs `radiant render` on a scene file holding `src` (plus `extra` args) in a fresh
/// folder; returns (exit code, stderr, folder).
fn render_src(src: &str, extra: &[&str]) -> (i32, String, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::write(&scene, src).unwrap();
    run_render(&scene, extra, dir)
}

fn run_render(scene: &Path, extra: &[&str], dir: tempfile::TempDir) -> (i32, String, tempfile::TempDir) {
    let out = dir.path().join("out.exr");
    let o = radiant()
        .arg("render")
        .arg(scene)
        .args(["--resolution", "8x8", "--spp", "2", "-o"])
        .arg(&out)
        .args(extra)
        .output()
        .unwrap();
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stderr).into_owned(), dir)
}

fn assert_rejected(src: &str, extra: &[&str], must_contain: &[&str]) {
    let (code, err, dir) = render_src(src, extra);
    assert_eq!(code, 2, "exit code for {must_contain:?}: {err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "one line: {err}");
    assert!(lines[0].starts_with("error: ") && !err.contains("panicked"), "{err}");
    for s in must_contain {
        assert!(err.contains(s), "'{s}' missing from: {err}");
    }
    let left: Vec<PathBuf> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(left, vec![dir.path().join("scene.toml")], "no output may be left behind");
}

#[test]
fn good_scene_renders_exr_and_png() {
    let (code, err, dir) = render_src(GOOD, &[]);
    assert_eq!(code, 0, "{err}");
    assert!(dir.path().join("out.exr").exists() && dir.path().join("out.png").exists());
}

#[test]
fn missing_scene_file() {
    let dir = tempfile::tempdir().unwrap();
    let (code, err, _) = run_render(&dir.path().join("nope.toml"), &[], dir);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("nope.toml: cannot read") && err.lines().count() == 1, "{err}");
}

#[test]
fn unreadable_scene_file() {
    // A folder where the file should be: reading it fails even for root.
    let dir = tempfile::tempdir().unwrap();
    let sub = dir.path().join("folder.toml");
    std::fs::create_dir(&sub).unwrap();
    let (code, err, _) = run_render(&sub, &[], dir);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("folder.toml: cannot read"), "{err}");
}

#[test]
fn toml_syntax_error_names_line_and_column() {
    assert_rejected(&GOOD.replace("fov_y = 40", "fov_y = = 40"), &[], &["scene.toml:4:"]);
}

#[test]
fn unknown_key() {
    assert_rejected(&GOOD.replace("fov_y = 40", "fov_y = 40\naperture = 2"), &[], &["scene.toml:5:1", "aperture"]);
}

#[test]
fn unknown_material() {
    assert_rejected(
        &GOOD.replace("material = \"white\"", "material = \"whte\""),
        &[],
        &["quads[0] 'floor'", "line 13", "'whte'"],
    );
}

#[test]
fn nan_and_infinite_numbers() {
    assert_rejected(&GOOD.replace("[2, 0, 2]", "[nan, 0, 2]"), &[], &["quads[0] 'floor'", "not a finite number"]);
    assert_rejected(
        &GOOD.replace("kd = [0.5, 0.5, 0.5]", "kd = [0.5, inf, 0.5]"),
        &[],
        &["materials.white", "not a finite"],
    );
    assert_rejected(&GOOD.replace("fov_y = 40", "fov_y = -inf"), &[], &["camera.fov_y", "not a finite"]);
}

#[test]
fn degenerate_quad_and_triangle() {
    assert_rejected(
        &GOOD.replace("[2, 0, 2], [2, 0, -2]", "[-2, 0, 2], [-2, 0, -2]"),
        &[],
        &["quads[0] 'floor'", "degenerate quad"],
    );
    assert_rejected(&GOOD.replace("[0, 2, 1]", "[0, 2, -1]"), &[], &["triangles[0] 'lamp'", "degenerate triangle"]);
    // Finite vertices whose edges overflow once squared are too large, not of zero area.
    assert_rejected(
        &GOOD.replace("[0, 2, 1]", "[0, 2, 1e30]"),
        &[],
        &["triangles[0] 'lamp'", "triangle too large: an edge of 1.000e30 overflows"],
    );
}

#[test]
fn phong_kd_plus_ks_above_one() {
    let src = GOOD.replace(
        "type = \"lambert\"\nkd = [0.5, 0.5, 0.5]",
        "type = \"phong\"\nkd = [0.5, 0.5, 0.5]\nks = [0.2, 0.6, 0.2]\nexponent = 50",
    );
    assert_rejected(&src, &[], &["materials.white", "kd + ks", "green channel"]);
    // A lobe narrower than f32 resolves rounds every sample onto the mirror direction.
    let narrow = GOOD.replace(
        "type = \"lambert\"\nkd = [0.5, 0.5, 0.5]",
        "type = \"phong\"\nkd = [0.1, 0.1, 0.1]\nks = [0.8, 0.8, 0.8]\nexponent = 1e20",
    );
    assert_rejected(&narrow, &[], &["materials.white", "exponent = 1e20 exceeds 1e6"]);
    assert_eq!(render_src(&narrow.replace("1e20", "1e6"), &[]).0, 0, "1e6 renders");
}

#[test]
fn zero_spp_and_zero_resolution() {
    assert_rejected(&format!("{GOOD}[render]\nspp = 0\n"), &[], &["render.spp"]);
    assert_rejected(&format!("{GOOD}[render]\nresolution = [64, 0]\n"), &[], &["render.resolution", "zero side"]);
    // On the command line clap reports these (also exit code 2).
    let (code, err, _) = render_src(GOOD, &["--spp", "0"]);
    assert!(code == 2 && err.contains("--spp"), "{err}");
    let o = radiant().args(["render", "--resolution", "0x10"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.code() == Some(2) && err.contains("zero side"), "{err}");
}

#[test]
fn missing_and_broken_obj() {
    let with_mesh = |file: &str| format!("{GOOD}[[meshes]]\nfile = \"{file}\"\nmaterial = \"white\"\n");
    // The scene file and its entry, the path the mesh resolved to, and why.
    assert_rejected(
        &with_mesh("missing.obj"),
        &[],
        &["scene.toml: meshes[0]", "cannot read the mesh ", "/missing.obj (file = \"missing.obj\"): No such file"],
    );
    // A face with a zero-area triangle in an OBJ of our own.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("flat.obj"), "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n").unwrap();
    std::fs::write(dir.path().join("scene.toml"), with_mesh("flat.obj")).unwrap();
    let (code, err, _) = run_render(&dir.path().join("scene.toml"), &[], dir);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("flat.obj: face 1") && err.contains("degenerate triangle"), "{err}");
    // An OBJ whose material library is missing names the library, not "no material".
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("m.obj"), "mtllib gone.mtl\nusemtl x\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
        .unwrap();
    std::fs::write(dir.path().join("scene.toml"), format!("{GOOD}[[meshes]]\nfile = \"m.obj\"\n")).unwrap();
    let (code, err, _) = run_render(&dir.path().join("scene.toml"), &[], dir);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("m.obj: MTL: cannot load the material library gone.mtl"), "{err}");
}

#[test]
fn compare_reports_every_layer_and_json() {
    let (code, err, dir) = render_src(GOOD, &[]);
    assert_eq!(code, 0, "{err}");
    let exr = dir.path().join("out.exr");
    let o = radiant().arg("compare").arg(&exr).arg(&exr).arg("--json").output().unwrap();
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let layers: Vec<&str> = v.as_array().unwrap().iter().map(|d| d["layer"].as_str().unwrap()).collect();
    assert_eq!(layers, ["beauty", "direct", "emitted", "indirect"]);
    assert!(v.as_array().unwrap().iter().all(|d| d["rmse"].as_f64() == Some(0.0)));
    let o = radiant().arg("compare").arg(&exr).arg(dir.path().join("none.exr")).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("none.exr"));
}

#[test]
fn missing_output_folder_is_refused_before_rendering() {
    let o = radiant()
        .args(["render", "--resolution", "8x8", "--spp", "1", "-o", "/nonexistent/folder/x.exr"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("/nonexistent/folder") && !err.contains("rendered"), "{err}");
}

/// A full disk, simulated by a file-size limit (RLIMIT_FSIZE through `ulimit -f`, with SIGXFSZ
/// ignored): writes past it fail with EFBIG, through the same error path as ENOSPC, without
/// needing root or a small file system.
#[test]
fn full_disk_gives_a_clear_error_and_keeps_the_old_image() {
    let dir = tempfile::tempdir().unwrap();
    let exr = dir.path().join("x.exr");
    let old = b"the image of an earlier render";
    std::fs::write(&exr, old).unwrap();
    let bin = env!("CARGO_BIN_EXE_radiant");
    // 16 blocks: 8 KB in dash (512-byte blocks), 16 KB in bash; the EXR needs ~100 KB.
    let script = format!(
        "trap '' XFSZ; ulimit -f 16 && exec '{bin}' render --resolution 64x64 --spp 1 --checkpoint 0 -o '{}'",
        exr.display()
    );
    let o = Command::new("sh").args(["-c", &script]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("x.exr: cannot write") && err.to_lowercase().contains("file too large"), "{err}");
    // The earlier image is untouched and no temporary file is left beside it.
    assert_eq!(std::fs::read(&exr).unwrap(), old);
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, ["x.exr"], "leftovers after a failed write");
}

#[test]
fn absurd_requests_are_refused_before_allocating() {
    let run = |args: &[&str]| {
        let o = radiant().args(args).output().unwrap();
        (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.exr");
    let out = out.to_str().unwrap();
    let (code, err) = run(&["render", "--resolution", "100000x100000", "-o", out]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("1440.0 GB") && err.contains("available"), "{err}");
    let (code, err) = run(&["render", "--spp", "1000000000000", "-o", out]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("exceeds the limit of 4294967295"), "{err}");
    // A mistyped thread count would spawn that many threads before rendering anything.
    let (code, err) = run(&["render", "--threads", "100000", "-o", out]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("100000 exceeds the limit of 1024 threads"), "{err}");
    // A 10 GB OBJ (sparse: no disk used) is refused from its size, before tobj reads it.
    std::fs::File::create(dir.path().join("huge.obj")).unwrap().set_len(10_000_000_000).unwrap();
    let scene = dir.path().join("s.toml");
    std::fs::write(&scene, format!("{GOOD}[[meshes]]\nfile = \"huge.obj\"\nmaterial = \"white\"\n")).unwrap();
    let (code, err) = run(&["render", scene.to_str().unwrap(), "-o", out]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("huge.obj") && err.contains("10.0 GB"), "{err}");
    assert!(!std::path::Path::new(out).exists());
    // Max depth 1e9 needs no memory (paths are traced iteratively); without roulette the paths
    // end when their throughput underflows (after ~300 bounces off 0.7-albedo walls), so the
    // image equals the one bounded at 1e4 bit for bit, and the render finishes.
    let deep = |depth: &str, name: &str| {
        let p = dir.path().join(name);
        let (code, err) = run(&[
            "render",
            "--resolution",
            "8x8",
            "--spp",
            "4",
            "--no-roulette",
            "--max-depth",
            depth,
            "-o",
            p.to_str().unwrap(),
        ]);
        assert_eq!(code, Some(0), "{err}");
        radiant::image_io::read_exr(&p).unwrap().channels
    };
    assert!(deep("1000000000", "deep.exr") == deep("10000", "bounded.exr"), "depth 1e9 and 1e4 differ");
}

#[test]
fn time_limit_writes_the_actual_sample_count() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.exr");
    let o =
        radiant().args(["render", "--resolution", "16x16", "--time-limit", "0.2", "-o"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let img = radiant::image_io::read_exr(&out).unwrap();
    let spp: u32 = img.attributes["radiant:spp"].parse().unwrap();
    assert!(spp >= 16 && spp.is_multiple_of(16), "{spp}");
}

#[test]
fn info_says_how_each_kind_of_ray_is_traced() {
    let o = radiant().arg("info").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    if radiant::accel::embree::AVAILABLE {
        let line = text.lines().find(|l| l.starts_with("bounces:")).unwrap_or_else(|| panic!("{text}"));
        assert!(line.contains("--no-robust") && line.contains("in packets of"), "{line}");
        // And which quad test each setting runs here: by the CPU without the robust flag.
        let quads = text.lines().find(|l| l.starts_with("quad test:")).unwrap_or_else(|| panic!("{text}"));
        let packet16 = text.contains("--packet auto = 16");
        let want =
            if packet16 { "with --no-robust Embree's own quads" } else { "with --no-robust two Embree triangles" };
        assert!(quads.contains("Lagae–Dutré") && quads.contains(want), "{quads}");
    }
}

#[test]
fn info_says_which_primitives_shadow_rays_skip() {
    // The built-in box's floor, ceiling, back and left walls have the whole scene on one
    // side (its right wall leans: the floor's corner pokes out past it).
    let o = radiant().arg("info").output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    let line = text.lines().find(|l| l.starts_with("shadows:")).unwrap_or_else(|| panic!("{text}"));
    assert!(line.contains("skip 4 of 16 primitives"), "{line}");
    // Two triangles through each other's planes: either can block the other's shadow rays.
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("cross.obj");
    std::fs::write(&obj, "v 0 0 0\nv 2 0 0\nv 0 2 0\nv 1 0 -1\nv 1 0 1\nv 1 1 0\nf 1 2 3\nf 4 5 6\n").unwrap();
    let toml = dir.path().join("cross.toml");
    std::fs::write(
        &toml,
        "[camera]\nposition = [2, 2, 2]\nlook_at = [0, 0, 0]\nfov_y = 40\n\n[materials.white]\ntype = \"lambert\"\nkd = [0.5, 0.5, 0.5]\n\n[[meshes]]\nfile = \"cross.obj\"\nmaterial = \"white\"\n\n[[point_lights]]\nposition = [3, 3, 3]\nintensity = [10, 10, 10]\n",
    )
    .unwrap();
    let o = radiant().arg("info").arg(&toml).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let line = text.lines().find(|l| l.starts_with("shadows:")).unwrap_or_else(|| panic!("{text}"));
    assert!(line.contains("test all 2 primitives"), "{line}");
}

#[test]
fn info_and_render_name_the_backend_a_scene_gets() {
    // The built-in box is 20 flat pieces (12 parallelograms, 4 quads that are not): the flat
    // backend's where its lanes are vectorised; the mesh box is past its 64.
    let default = if radiant::accel::flat::vectorised() { "flat" } else { "embree" };
    let o = radiant().arg("info").output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    let line = text.lines().find(|l| l.starts_with("backends:")).unwrap_or_else(|| panic!("{text}"));
    assert!(line.contains("20 flat pieces") && line.contains(&format!("{default} (default")), "{line}");
    let mesh = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cornell_mesh.toml");
    let o = radiant().args(["info", mesh]).output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    let line = text.lines().find(|l| l.starts_with("backends:")).unwrap_or_else(|| panic!("{text}"));
    assert!(line.contains("not for this scene: 1294 flat pieces, past 64"), "{line}");
    // A render says which it used; `--quads` asks for Embree.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.exr");
    let render = |extra: &[&str]| {
        let o = radiant()
            .args(["render", "--resolution", "8x8", "--spp", "1", "-o"])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    assert!(render(&[]).contains(&format!("{default} backend")));
    if radiant::accel::embree::AVAILABLE {
        assert!(render(&["--quads", "native"]).contains("embree backend"));
    }
    // The flat backend by name on a scene past it: an error that says so, not a panic.
    let o = radiant().args(["render", mesh, "--backend", "flat", "-o"]).arg(&out).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("at most 64 flat pieces") && !err.contains("panicked"), "{err}");
}

#[test]
fn closed_stdout_is_not_a_panic() {
    // `radiant info | head -1`: the reader is gone before radiant writes.
    let mut child = radiant()
        .arg("info")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(o.status.code(), Some(0), "{err}");
}

/// A mesh of `n` bent quads (each corner lifted off the plane) and one concave quad, as OBJ.
fn bad_quads_obj(n: usize) -> String {
    let mut obj = String::new();
    for i in 0..n {
        let (x, lift) = (i as f32 * 0.001, 0.01 + 0.01 * (i % 7) as f32);
        obj += &format!("v {x} 0 0\nv {} 0 0\nv {} {lift} 0.001\nv {x} 0 0.001\n", x + 0.001, x + 0.001);
        obj += &format!("f {} {} {} {}\n", 4 * i + 1, 4 * i + 2, 4 * i + 3, 4 * i + 4);
    }
    let b = 4 * n;
    obj += "v 0 1 0\nv 1 1 0\nv 0.2 1 0.2\nv 0 1 1\n";
    obj += &format!("f {} {} {} {}\n", b + 1, b + 2, b + 3, b + 4);
    obj
}

#[test]
fn ten_thousand_bad_quads_give_one_warning_line_per_kind_and_verbose_lists_them() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("bent.obj"), bad_quads_obj(10_000)).unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::write(&scene, format!("{GOOD}[[meshes]]\nfile = \"bent.obj\"\nmaterial = \"white\"\n")).unwrap();
    let warnings = |err: &str| err.lines().filter(|l| l.starts_with("warning: ")).map(String::from).collect::<Vec<_>>();

    let (code, err, dir) = run_render(&scene, &[], dir);
    assert_eq!(code, 0, "{err}");
    let w = warnings(&err);
    assert_eq!(w.len(), 2, "{err}");
    assert!(
        w[0].contains("bent.obj: 10,000 of 10,001 quads are not planar (up to ")
            && w[0].contains("first: face 1 (object ")
            && w[0].ends_with("each is split into two triangles"),
        "{}",
        w[0]
    );
    assert!(w[1].contains("bent.obj: 1 of 10,001 quads is concave (first: face 10001"), "{}", w[1]);
    // The whole of stderr stays short: the warnings and the render's own line.
    assert!(err.lines().count() <= 4, "{err}");

    let (code, err, _dir) = run_render(&scene, &["--verbose"], dir);
    assert_eq!(code, 0, "{err}");
    let w = warnings(&err);
    assert_eq!(w.len(), 10_001);
    assert!(w[9_999].contains("face 10000 (object ") && w[9_999].contains("quad is not planar"), "{}", w[9_999]);
}

#[test]
fn a_ply_mesh_renders_and_one_without_a_material_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let ply = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n-1 0.5 -1\n1 0.5 -1\n1 0.5 1\n-1 0.5 1\n4 0 1 2 3\n";
    std::fs::write(dir.path().join("plate.ply"), ply).unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::write(&scene, format!("{GOOD}[[meshes]]\nfile = \"plate.ply\"\nmaterial = \"white\"\n")).unwrap();
    let (code, err, dir) = run_render(&scene, &[], dir);
    assert_eq!(code, 0, "{err}");
    assert!(dir.path().join("out.exr").exists());
    std::fs::write(&scene, format!("{GOOD}[[meshes]]\nfile = \"plate.ply\"\n")).unwrap();
    let (code, err, _dir) = run_render(&scene, &[], dir);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("plate.ply: PLY: has no materials: set material on the mesh in the scene"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
}

#[test]
fn the_scenes_roulette_depth_applies_and_the_flag_overrides_it() {
    let src = GOOD.replace("[materials.white]", "[render]\nrr_depth = 2\n[materials.white]");
    let rr = |extra: &[&str]| {
        let (code, err, dir) = render_src(&src, extra);
        assert_eq!(code, 0, "{err}");
        let img = radiant::image_io::read_exr(&dir.path().join("out.exr")).unwrap();
        img.attributes.get("radiant:rr_depth").cloned().unwrap_or_default()
    };
    assert_eq!(rr(&[]), "2");
    assert_eq!(rr(&["--rr-depth", "7"]), "7");
    assert_eq!(rr(&["--no-roulette", "--max-depth", "3"]), "off");
}

#[test]
fn frames_that_move_a_light_the_scene_lacks_are_refused_with_their_line() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("walk.csv");
    std::fs::write(
        &frames,
        "eye_x,eye_y,eye_z,target_x,target_y,target_z,light_x,light_y,light_z\n# the light moves\n0,1,5,0,0,0,0,1.5,0\n",
    )
    .unwrap();
    let (code, err, _dir) = render_src(GOOD, &["--frames", frames.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("walk.csv: line 3: moves the point light") && err.contains("has 0 point lights"), "{err}");
    // Without the light columns the same camera path renders, one numbered image per row.
    std::fs::write(&frames, "eye_x,eye_y,eye_z,target_x,target_y,target_z\n0,1,5,0,0,0\n1,1,5,0,0,0\n").unwrap();
    let (code, err, dir) = render_src(GOOD, &["--frames", frames.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    for n in ["out_0000.exr", "out_0001.exr", "out_0001.png"] {
        assert!(dir.path().join(n).exists(), "no {n}: {err}");
    }
}

#[test]
fn an_image_or_a_mesh_given_as_a_scene_is_named_for_what_it_is() {
    let (code, err, dir) = render_src(GOOD, &[]);
    assert_eq!(code, 0, "{err}");
    let d = dir.path();
    std::fs::write(d.join("mesh.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    std::fs::write(d.join("noise.toml"), [0x41, 0xff, 0xfe, 0x00]).unwrap();
    for (file, says) in [
        ("out.exr", "out.exr: an OpenEXR image, not a scene"),
        ("out.png", "out.png: a PNG image, not a scene"),
        ("mesh.obj", "mesh.obj: a mesh, not a scene"),
        ("noise.toml", "noise.toml: not text (byte 1 is not UTF-8)"),
    ] {
        let o = radiant().arg("render").arg(d.join(file)).arg("-o").arg(d.join("again.exr")).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{file}: {err}");
        assert!(err.contains(says) && err.lines().count() == 1 && !err.contains("panicked"), "{file}: {err}");
        assert!(!d.join("again.exr").exists(), "{file}: no output");
    }
}

#[test]
fn info_describes_an_image_radiant_wrote() {
    let (code, err, dir) = render_src(GOOD, &["--seed", "7", "--crop", "2,1,8,8"]);
    assert_eq!(code, 0, "{err}");
    let exr = dir.path().join("out.exr");
    let o = radiant().arg("info").arg(&exr).output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for line in [
        "size:       6x7, a crop: pixels 2,1 to 8,8 of a 8x8 image",
        "samples:    2 per pixel",
        "header:     seed = 7",
        "header:     sampler = sobol",
    ] {
        assert!(text.contains(line), "'{line}' missing from:\n{text}");
    }
    // Each layer's mean is the one `compare` reports for it (to the printed digits).
    let o = radiant().arg("compare").arg(&exr).arg(&exr).arg("--json").output().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for d in v.as_array().unwrap() {
        let m: Vec<String> =
            d["mean_a"].as_array().unwrap().iter().map(|x| format!("{:.6}", x.as_f64().unwrap())).collect();
        let line = format!("layer:      {:<9} mean {}", d["layer"].as_str().unwrap(), m.join(" "));
        assert!(text.contains(&line), "'{line}' missing from:\n{text}");
    }
    // A part of a split render holds exact sums, which `merge` joins.
    let part = dir.path().join("part.exr");
    let o = radiant().args(["render", "--resolution", "8x8", "--samples", "0..2", "-o"]).arg(&part).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = radiant().arg("info").arg(&part).output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("sums:       exact") && text.contains("header:     samples = 0..2"), "{text}");
    // A truncated image: one line naming it, exit code 2.
    let bytes = std::fs::read(&exr).unwrap();
    let cut = dir.path().join("cut.exr");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let o = radiant().arg("info").arg(&cut).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("cut.exr: cannot read EXR") && err.lines().count() == 1 && !err.contains("panicked"), "{err}");
}

#[test]
fn an_adaptive_mean_of_one_block_says_it_is_all_pilot() {
    // `--adaptive --spp 8` has nothing past its pilot to allocate: the render says so rather
    // than leaving out the adaptive line as if the flag had been ignored.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("a.exr");
    let run = |spp: &str| {
        let o = radiant()
            .args(["render", "--resolution", "8x8", "--adaptive", "--spp", spp, "-o"])
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0));
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let err = run("8");
    assert!(err.contains("adaptive: 8 samples every pixel, a mean of 8 is all pilot"), "{err}");
    let err = run("64");
    assert!(err.contains("samples a pixel, 64 on average") && !err.contains("all pilot"), "{err}");
    // So small an image's estimate is called rough; a 64x64 one's is not.
    assert!(err.contains("note: an estimate over 64 pixels is rough"), "{err}");
    let o = radiant()
        .args(["render", "--resolution", "64x64", "--adaptive", "--spp", "32", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("estimated relMSE") && !err.contains("rough"), "{err}");
    // One pixel past its pilot is split evenly, which is not the pilot's doing.
    let o =
        radiant().args(["render", "--resolution", "1x1", "--target-relmse", "1e-3", "-o"]).arg(&out).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("samples every pixel, the pilot's noise called for no other split"), "{err}");
}
