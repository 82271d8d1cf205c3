//! Long renders: a render killed at any moment resumes from its last checkpoint to the same
//! bits as an uninterrupted one; SIGINT leaves a readable partial image and checkpoint;
//! checkpoints of another render are refused.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

// One thread, so the render lasts ~4 s here and a faster machine still cannot finish it before
// the signals arrive.
const ARGS: [&str; 8] = ["--resolution", "48x48", "--spp", "4096", "--seed", "4", "--threads", "1"];

fn radiant() -> Command {
    Command::new(env!("CARGO_BIN_EXE_radiant"))
}

fn start(out: &Path, extra: &[&str]) -> Child {
    radiant()
        .arg("render")
        .args(ARGS)
        .args(["--checkpoint", "0.05", "-o"])
        .arg(out)
        .args(extra)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits until the render has written its first checkpoint (so it is past start-up, with its
/// signal handlers in place), at most 20 s.
fn wait_for(ckpt: &Path) {
    for _ in 0..2000 {
        if ckpt.exists() {
            return;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    panic!("no checkpoint {} after 20 s", ckpt.display());
}

fn channels(p: &Path) -> std::collections::BTreeMap<String, Vec<f32>> {
    radiant::image_io::read_exr(p).unwrap().channels
}

#[test]
fn killed_and_interrupted_renders_resume_to_the_same_bits() {
    let dir = tempfile::tempdir().unwrap();
    let reference = dir.path().join("reference.exr");
    assert!(radiant().arg("render").args(ARGS).arg("-o").arg(&reference).status().unwrap().success());
    let want = channels(&reference);

    // SIGKILL at a moment that is not a pass boundary: 0–600 ms after the first checkpoint,
    // varying from run to run.
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().subsec_nanos();
    let delay = Duration::from_millis((nanos % 600) as u64);
    let out = dir.path().join("killed.exr");
    let ckpt = dir.path().join("killed.exr.checkpoint");
    let mut child = start(&out, &[]);
    wait_for(&ckpt);
    std::thread::sleep(delay);
    child.kill().unwrap();
    child.wait().unwrap();
    let o = radiant().arg("render").args(ARGS).arg("-o").arg(&out).arg("--resume").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("resuming from"));
    assert!(channels(&out) == want, "resumed after SIGKILL at {delay:?} differs from one render");
    assert!(!ckpt.exists(), "the checkpoint is removed once the render is complete");

    // SIGINT: a partial image marked as such, a checkpoint, exit code 130.
    let out = dir.path().join("interrupted.exr");
    let child = start(&out, &[]);
    wait_for(&dir.path().join("interrupted.exr.checkpoint"));
    std::thread::sleep(Duration::from_millis(200));
    assert!(Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap().success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", String::from_utf8_lossy(&o.stderr));
    let partial = radiant::image_io::read_exr(&out).unwrap();
    assert_eq!(partial.attributes.get("radiant:partial").map(String::as_str), Some("true"));
    let spp: u32 = partial.attributes["radiant:spp"].parse().unwrap();
    assert!(spp > 0 && spp < 4096 && spp.is_multiple_of(16), "{spp}");
    let ckpt = dir.path().join("interrupted.exr.checkpoint");
    let film = radiant::image_io::read_film(&ckpt, radiant::integrator::LAYERS).unwrap();
    assert_eq!(film.spp, spp);
    let o = radiant().arg("render").args(ARGS).arg("-o").arg(&out).arg("--resume").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(channels(&out) == want, "resumed after SIGINT differs from one render");
}

#[test]
fn checkpoints_of_another_render_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("a.exr");
    let child = start(&out, &[]);
    wait_for(&dir.path().join("a.exr.checkpoint"));
    Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert_eq!(child.wait_with_output().unwrap().status.code(), Some(130));
    for (flag, value, key) in [
        ("--seed", "5", "seed"),
        ("--spp", "8192", "spp_target"),
        ("--max-depth", "3", "max_depth"),
        ("--sampler", "independent", "sampler"),
        ("--integrator", "scalar", "integrator"),
    ] {
        let mut args: Vec<&str> = ARGS.to_vec();
        let i = args.iter().position(|a| *a == flag).map(|i| i + 1);
        match i {
            Some(i) => args[i] = value,
            None => args.extend([flag, value]),
        }
        let o = radiant().arg("render").args(&args).arg("-o").arg(&out).arg("--resume").output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{flag}: {err}");
        assert!(err.contains("refusing to mix") && err.contains(key), "{flag}: {err}");
    }
}
