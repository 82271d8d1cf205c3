//! Renders split across machines: `render --samples A..B` parts merged with `radiant merge`
//! equal one render of the whole range, bit for bit, on block boundaries or not.

mod common;
use common::{backends, SAMPLERS};
use radiant::accel::{build, BuildOptions};
use radiant::render::{render, RenderOptions};
use radiant::scene::Scene;
use std::process::Command;

#[test]
fn parts_add_up_to_the_whole_render_bit_for_bit() {
    let scene = Scene::cornell_box();
    for (b, sampler) in backends().into_iter().flat_map(|b| SAMPLERS.map(|s| (b, s))) {
        let (acc, _) = build(&scene, &BuildOptions::new(b)).unwrap();
        let base = RenderOptions { width: 20, height: 18, seed: 3, sampler, ..Default::default() };
        let whole = render(&scene, acc.as_ref(), &RenderOptions { spp: 64, ..base }).unwrap();
        // On block boundaries (16) and off them: a part starting mid-block replays the block.
        for splits in [vec![0, 32, 64], vec![0, 20, 45, 64], vec![0, 1, 17, 63, 64]] {
            let mut merged = None::<radiant::film::Film>;
            for w in splits.windows(2) {
                let part =
                    render(&scene, acc.as_ref(), &RenderOptions { first_sample: w[0], spp: w[1] - w[0], ..base })
                        .unwrap();
                match &mut merged {
                    None => merged = Some(part),
                    Some(m) => m.add_film(&part),
                }
            }
            let merged = merged.unwrap();
            assert_eq!(merged.spp, 64);
            assert!(merged.sums() == whole.sums(), "{b:?} {sampler:?}: split at {splits:?} differs from one render");
        }
    }
}

fn radiant(args: &[&str]) -> (Option<i32>, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_radiant")).args(args).output().unwrap();
    (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
}

#[test]
fn merge_command_equals_one_render_and_refuses_bad_sets() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let common = ["--resolution", "16x12", "--seed", "9"];
    let part = |range: &str, out: &str, extra: &[&str]| {
        let mut a = vec!["render", "--samples", range, "-o"];
        let out = p(out);
        a.push(&out);
        a.extend_from_slice(&common);
        a.extend_from_slice(extra);
        radiant(&a)
    };
    assert_eq!(part("0..20", "a.exr", &[]).0, Some(0));
    assert_eq!(part("20..48", "b.exr", &[]).0, Some(0));
    let mut whole = vec!["render", "--spp", "48", "-o"];
    let w = p("whole.exr");
    whole.push(&w);
    whole.extend_from_slice(&common);
    assert_eq!(radiant(&whole).0, Some(0));
    // Parts in any order.
    let (code, err) = radiant(&["merge", &p("b.exr"), &p("a.exr"), "-o", &p("m.exr")]);
    assert_eq!(code, Some(0), "{err}");
    let (m, w) = (
        radiant::image_io::read_exr(dir.path().join("m.exr").as_path()).unwrap(),
        radiant::image_io::read_exr(dir.path().join("whole.exr").as_path()).unwrap(),
    );
    assert!(m.channels == w.channels, "merged parts differ from one render");
    assert_eq!(m.attributes["radiant:spp"], "48");
    assert_eq!(m.attributes["radiant:samples"], "0..48");

    // Overlapping, missing and foreign parts are refused with exit code 2.
    assert_eq!(part("10..30", "overlap.exr", &[]).0, Some(0));
    let (code, err) = radiant(&["merge", &p("a.exr"), &p("overlap.exr"), "-o", &p("x.exr")]);
    assert!(code == Some(2) && err.contains("overlap in samples 10..20"), "{err}");
    assert_eq!(part("30..48", "late.exr", &[]).0, Some(0));
    let (code, err) = radiant(&["merge", &p("a.exr"), &p("late.exr"), "-o", &p("x.exr")]);
    assert!(code == Some(2) && err.contains("samples 20..30 are missing"), "{err}");
    // Parts are checked from their headers before any pixels are read: a set with a gap is
    // refused for the gap even where a part's pixels are cut off, and a whole set with a cut
    // part for the file that cannot be read.
    let cut = |from: &str, to: &str| {
        let bytes = std::fs::read(p(from)).unwrap();
        std::fs::write(p(to), &bytes[..bytes.len() * 2 / 3]).unwrap();
    };
    cut("late.exr", "late_cut.exr");
    let (code, err) = radiant(&["merge", &p("a.exr"), &p("late_cut.exr"), "-o", &p("x.exr")]);
    assert!(code == Some(2) && err.contains("samples 20..30 are missing"), "{err}");
    cut("b.exr", "b_cut.exr");
    let (code, err) = radiant(&["merge", &p("a.exr"), &p("b_cut.exr"), "-o", &p("x.exr")]);
    assert!(code == Some(2) && err.contains("b_cut.exr: cannot read EXR"), "{err}");
    assert!(!dir.path().join("x.exr").exists(), "nothing written");
    let o = p("other_seed.exr");
    assert_eq!(
        radiant(&["render", "--samples", "20..48", "-o", &o, "--resolution", "16x12", "--seed", "10"]).0,
        Some(0)
    );
    let (code, err) = radiant(&["merge", &p("a.exr"), &p("other_seed.exr"), "-o", &p("x.exr")]);
    assert!(code == Some(2) && err.contains("radiant:seed"), "{err}");
    assert_eq!(part("20..48", "independent.exr", &["--sampler", "independent"]).0, Some(0));
    let (code, err) = radiant(&["merge", &p("a.exr"), &p("independent.exr"), "-o", &p("x.exr")]);
    assert!(code == Some(2) && err.contains("radiant:sampler"), "{err}");
    if radiant::accel::embree::AVAILABLE {
        // The header names the backend options that change the bits (another backend renders
        // the same image in expectation, so merge and resume accept it; a reader sees how
        // each part was made). The defaults keep the plain name.
        assert_eq!(part("20..48", "fast.exr", &["--no-robust", "--quads", "native"]).0, Some(0));
        let fast = radiant::image_io::read_exr(dir.path().join("fast.exr").as_path()).unwrap();
        assert_eq!(fast.attributes["radiant:backend"], "embree, quads native, robust off");
        // Without the robust flag the quads default to Embree's quads or triangles (by the
        // CPU: `EmbreeOptions::quad_mode`), and the header says which.
        assert_eq!(part("20..48", "no_robust.exr", &["--no-robust", "--backend", "embree"]).0, Some(0));
        let no_robust = radiant::image_io::read_exr(dir.path().join("no_robust.exr").as_path()).unwrap();
        let mut opts = BuildOptions::new(radiant::accel::Backend::Embree);
        opts.embree.robust = false;
        let (acc, _) = build(&Scene::cornell_box(), &opts).unwrap();
        let made = acc.settings();
        assert!(["embree, quads native, robust off", "embree, quads triangles, robust off"].contains(&made.as_str()));
        assert_eq!(no_robust.attributes["radiant:backend"], made);
        // The default for the built-in box: the flat backend where this CPU vectorises it.
        let a = radiant::image_io::read_exr(dir.path().join("a.exr").as_path()).unwrap();
        let default = if radiant::accel::flat::vectorised() { "flat" } else { "embree" };
        assert_eq!(a.attributes["radiant:backend"], default);
    }
    let glossy = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cornell_glossy.toml");
    let g = p("glossy.exr");
    let (code, _) =
        radiant(&["render", glossy, "--samples", "20..48", "-o", &g, "--resolution", "16x12", "--seed", "9"]);
    assert_eq!(code, Some(0));
    let (code, err) = radiant(&["merge", &p("a.exr"), &g, "-o", &p("x.exr")]);
    assert!(code == Some(2) && err.contains("radiant:scene_hash"), "{err}");
    // A plain render (no exact sums) is not a part.
    let (code, err) = radiant(&["merge", &p("whole.exr"), "-o", &p("x.exr")]);
    assert!(code == Some(2) && err.contains("no exact sums"), "{err}");
    assert!(!dir.path().join("x.exr").exists());
}

#[test]
fn crop_windows_and_sample_ranges_add_up_to_the_whole_render_bit_for_bit() {
    use radiant::film::{Film, Window};
    let scene = Scene::cornell_box();
    for (b, sampler) in backends().into_iter().flat_map(|b| SAMPLERS.map(|s| (b, s))) {
        let (acc, _) = build(&scene, &BuildOptions::new(b)).unwrap();
        // 37×29 is not a whole number of 16-pixel tiles, and the windows cut tiles.
        let base = RenderOptions { width: 37, height: 29, seed: 5, sampler, ..Default::default() };
        let whole = render(&scene, acc.as_ref(), &RenderOptions { spp: 24, ..base }).unwrap();
        let windows = [
            Window { x0: 0, y0: 0, x1: 21, y1: 7 },
            Window { x0: 21, y0: 0, x1: 37, y1: 7 },
            Window { x0: 0, y0: 7, x1: 37, y1: 29 },
        ];
        let mut merged = Film::new(37, 29, radiant::integrator::LAYERS);
        for w in windows {
            let mut film = None::<Film>;
            for (first, spp) in [(0, 5), (5, 19)] {
                let part =
                    render(&scene, acc.as_ref(), &RenderOptions { first_sample: first, spp, crop: Some(w), ..base })
                        .unwrap();
                assert_eq!(part.sums().len(), w.area() as usize, "a crop holds only its window");
                match &mut film {
                    None => film = Some(part),
                    Some(f) => f.add_film(&part),
                }
            }
            let film = film.unwrap();
            merged.spp = film.spp;
            merged.paste(&film);
        }
        assert!(merged.sums() == whole.sums(), "{b:?} {sampler:?}: windows × sample ranges differ from one render");
    }
}

#[test]
fn merge_command_joins_crops_and_refuses_overlaps_and_holes() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let part = |crop: &str, range: &str, out: &str| {
        let out = p(out);
        radiant(&["render", "--resolution", "24x20", "--seed", "4", "--samples", range, "--crop", crop, "-o", &out])
    };
    for (crop, range, out) in [
        ("0,0,10,20", "0..16", "left.exr"),
        ("10,0,24,20", "0..7", "right_a.exr"),
        ("10,0,24,20", "7..16", "right_b.exr"),
        ("8,0,24,20", "0..16", "wide_right.exr"),
        ("10,0,24,12", "0..16", "short_right.exr"),
    ] {
        let (code, err) = part(crop, range, out);
        assert_eq!(code, Some(0), "{err}");
    }
    let w = p("whole.exr");
    let (code, _) = radiant(&["render", "--resolution", "24x20", "--seed", "4", "--samples", "0..16", "-o", &w]);
    assert_eq!(code, Some(0));
    let (code, err) = radiant(&["merge", &p("right_b.exr"), &p("left.exr"), &p("right_a.exr"), "-o", &p("m.exr")]);
    assert_eq!(code, Some(0), "{err}");
    let read = |n: &str| radiant::image_io::read_exr(dir.path().join(n).as_path()).unwrap();
    let (m, whole) = (read("m.exr"), read("whole.exr"));
    let sums = |n: &str| radiant::image_io::read_film(&dir.path().join(n), radiant::integrator::LAYERS).unwrap();
    assert!(sums("m.exr").sums() == sums("whole.exr").sums(), "merged crops' exact sums differ from one render");
    assert!(m.channels == whole.channels, "merged crops differ from one render");
    assert_eq!((m.width, m.height, m.position), (24, 20, (0, 0)));
    // A crop is an EXR data window in the full display window.
    let left = read("left.exr");
    assert_eq!((left.width, left.height, left.position, left.display), (10, 20, (0, 0), (24, 20)));
    let right = read("right_a.exr");
    assert_eq!((right.width, right.position), (14, (10, 0)));

    let refused = |parts: &[&str], want: &str| {
        let mut a = vec!["merge".to_string()];
        a.extend(parts.iter().map(|n| p(n)));
        a.extend(["-o".to_string(), p("x.exr")]);
        let (code, err) = radiant(&a.iter().map(|s| s.as_str()).collect::<Vec<_>>());
        assert!(code == Some(2) && err.contains(want), "{parts:?}: {err}");
    };
    refused(&["left.exr", "wide_right.exr"], "overlap in pixels 8,0,10,20");
    refused(&["left.exr", "short_right.exr"], "pixels are missing");
    refused(&["left.exr", "right_a.exr"], "every window needs the same samples");
    assert!(!dir.path().join("x.exr").exists());
    // A crop outside the image is refused before rendering.
    let (code, err) = part("0,0,25,20", "0..1", "y.exr");
    assert!(code == Some(2) && err.contains("leaves the 24x20 image"), "{err}");
}

#[test]
fn merge_with_an_expected_range_refuses_a_missing_last_part() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    for (range, out) in [("0..8", "a.exr"), ("8..16", "b.exr")] {
        let (code, err) = radiant(&["render", "--samples", range, "-o", &p(out), "--resolution", "8x6"]);
        assert_eq!(code, Some(0), "{err}");
    }
    // Without the range the two parts are a valid image of 16 samples; with it, the end is missing.
    let (code, err) = radiant(&["merge", "--samples", "0..24", &p("a.exr"), &p("b.exr"), "-o", &p("x.exr")]);
    assert!(code == Some(2) && err.contains("samples 16..24 are missing: the parts hold 0..16"), "{err}");
    assert!(!dir.path().join("x.exr").exists());
    let (code, err) = radiant(&["merge", "--samples", "0..16", &p("a.exr"), &p("b.exr"), "-o", &p("x.exr")]);
    assert_eq!(code, Some(0), "{err}");
}
