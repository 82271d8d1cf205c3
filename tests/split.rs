//! Renders split across machines: `render --samples A..B` parts merged with `radiant merge`
//! equal one render of the whole range, bit for bit, on block boundaries or not.

mod common;
use common::backends;
use radiant::accel::{build, BuildOptions};
use radiant::render::{render, RenderOptions};
use radiant::scene::Scene;
use std::process::Command;

#[test]
fn parts_add_up_to_the_whole_render_bit_for_bit() {
    let scene = Scene::cornell_box();
    for b in backends() {
        let (acc, _) = build(&scene, &BuildOptions::new(b)).unwrap();
        let base = RenderOptions { width: 20, height: 18, seed: 3, ..Default::default() };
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
            assert!(merged.sums() == whole.sums(), "{b:?}: split at {splits:?} differs from one render");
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
    let o = p("other_seed.exr");
    assert_eq!(
        radiant(&["render", "--samples", "20..48", "-o", &o, "--resolution", "16x12", "--seed", "10"]).0,
        Some(0)
    );
    let (code, err) = radiant(&["merge", &p("a.exr"), &p("other_seed.exr"), "-o", &p("x.exr")]);
    assert!(code == Some(2) && err.contains("radiant:seed"), "{err}");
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
