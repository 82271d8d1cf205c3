//! A render job: one image to its files, with the policies around the scheduler that a render
//! farm or a long render needs — a header that records how the image was made, checkpoints
//! every few seconds (written atomically), resuming from a checkpoint to the bits of an
//! uninterrupted render, and stopping on request (the caller's flag: a signal handler, a farm's
//! own scheduler) with the partial image and a checkpoint on disk.

use super::{render_part_from, RenderOptions};
use crate::accel::Intersector;
use crate::film::Film;
use crate::image_io::{self, Metadata};
use crate::integrator::LAYERS;
use crate::scene::Scene;
use anyhow::Result;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// A checkpoint that cannot be resumed from: another render's, or not a radiant part. It is the
/// user's file, so the command line treats it as bad input.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct CheckpointError(pub String);

/// What to render and where.
pub struct Job {
    pub opts: RenderOptions,
    /// The image (multi-layer EXR) and its preview (PNG).
    pub exr: PathBuf,
    pub png: PathBuf,
    /// Seconds between checkpoints; `None` writes none (a stop still writes one).
    pub checkpoint_every: Option<f64>,
    /// Continue from the checkpoint beside `exr`, when there is one.
    pub resume: bool,
    /// Write the exact sums too: a part of a split render (samples or crop) that `merge` joins.
    pub part: bool,
    /// How the image is made (see `metadata`), written into the EXR header.
    pub metadata: Metadata,
    /// The whole image's merged pilot, for a part of an adaptive render past it
    /// (`RenderOptions::adaptive_part`).
    pub pilot: Option<Film>,
}

/// How a job ended.
pub struct Report {
    pub film: Film,
    /// Samples per pixel the job began with (from a checkpoint), so `film.spp - resumed` were
    /// rendered by this run.
    pub resumed: u32,
    /// Seconds spent rendering (not loading, building or writing).
    pub seconds: f64,
    /// Stopped by the flag before all samples: `exr` is the partial image (marked
    /// `radiant:partial`), and the checkpoint holds its samples.
    pub interrupted: bool,
    pub checkpoint: PathBuf,
}

/// What an image, a part or a checkpoint records about how it was made; `merge` and a resume
/// refuse to mix files that differ in any of it but the sample range.
pub fn metadata(scene: &Scene, opts: &RenderOptions, backend: &str) -> Metadata {
    let mut meta = Metadata::new();
    meta.insert("seed".into(), opts.seed.to_string());
    meta.insert("max_depth".into(), opts.max_depth.to_string());
    meta.insert("estimator".into(), format!("{:?}", opts.estimator).to_lowercase());
    meta.insert("sampler".into(), opts.sampler.name().into());
    meta.insert("integrator".into(), format!("{:?}", opts.integrator).to_lowercase());
    meta.insert("rr_depth".into(), opts.rr_depth.map_or("off".into(), |d| d.to_string()));
    meta.insert("mirror_sampling".into(), if opts.mirror_sampling { "on" } else { "off" }.into());
    meta.insert("scene".into(), scene.source.clone());
    meta.insert("scene_hash".into(), format!("{:016x}", scene.content_hash()));
    meta.insert("backend".into(), backend.to_string());
    meta.insert("version".into(), env!("CARGO_PKG_VERSION").to_string());
    meta.insert("window".into(), opts.window().to_string());
    if opts.adaptive {
        // spp is then the mean; the EXR's `samples` channel holds each pixel's count. The
        // passes decide the independent sampler's streams, so a resume must keep them.
        meta.insert("adaptive".into(), "on".into());
        meta.insert("adaptive_passes".into(), super::adaptive::passes(opts).to_string());
        if let Some(t) = opts.target_relmse {
            meta.insert("target_relmse".into(), format!("{t:e}"));
        }
        if let Some((a, b)) = opts.adaptive_part {
            meta.insert("adaptive_part".into(), format!("{a}..{b}"));
            meta.insert("adaptive_spp".into(), opts.spp.to_string());
        }
    }
    meta
}

/// The checkpoint file of an image: `<exr>.checkpoint`.
pub fn checkpoint_path(exr: &Path) -> PathBuf {
    PathBuf::from(format!("{}.checkpoint", exr.display()))
}

/// Runs `job`: resumes, renders, checkpoints, and writes the image, stopping after the current
/// pass once `stop` is set. `note` hears what a user should know on the way (resuming, or no
/// checkpoint to resume from).
pub fn run(
    scene: &Scene,
    accel: &dyn Intersector,
    job: &Job,
    stop: &AtomicBool,
    mut note: impl FnMut(&str),
) -> Result<Report> {
    let opts = job.opts;
    // A part of an adaptive render holds its share of the mean's samples.
    let samples = |film: &Film| opts.adaptive_part.unwrap_or((opts.first_sample, opts.first_sample + film.spp));
    let mut metadata = job.metadata.clone();
    if let Some(p) = &job.pilot {
        let key = crate::film::merge::PILOT_HASH.trim_start_matches("radiant:");
        metadata.insert(key.into(), crate::film::merge::pilot_hash(p));
    }
    let with_counts = |film: &Film, meta: &Metadata| {
        let mut m = meta.clone();
        m.insert("spp".into(), film.spp.to_string());
        let (a, b) = samples(film);
        m.insert("samples".into(), format!("{a}..{b}"));
        m.insert("discarded_samples".into(), film.discarded.to_string());
        if let Some(e) = film.estimated_relmse {
            m.insert("estimated_relmse".into(), format!("{e:.4e}"));
        }
        m
    };
    let checkpoint = checkpoint_path(&job.exr);
    let mut ckpt_meta = metadata.clone();
    ckpt_meta.insert("spp_target".into(), opts.spp.to_string());

    let mut start = Film::cropped(opts.width, opts.height, opts.window(), LAYERS);
    if job.resume {
        start = match resume_from(&checkpoint, &ckpt_meta, &start)? {
            None => {
                note(&format!("no checkpoint {}: starting from sample 0", checkpoint.display()));
                start
            }
            Some(film) => {
                note(&format!("resuming from {} at {} of {} spp", checkpoint.display(), film.spp, opts.spp));
                film
            }
        };
    }
    let resumed = start.spp;
    let mut todo = opts;
    // An adaptive film knows where it stands (its pilot, or each pixel's count); a uniform one
    // continues at the sample after its last.
    if !opts.adaptive {
        todo.first_sample = opts.first_sample + resumed;
        todo.spp = opts.spp - resumed;
    }

    let mut last = Instant::now();
    let mut ckpt_error = None;
    let t0 = Instant::now();
    let film = render_part_from(scene, accel, &todo, start, job.pilot.as_ref(), |film| {
        if stop.load(Ordering::Relaxed) {
            return false;
        }
        if job.checkpoint_every.is_some_and(|e| last.elapsed().as_secs_f64() >= e) && film.spp < opts.spp {
            if let Err(e) = image_io::write_exr(&checkpoint, film, &with_counts(film, &ckpt_meta), true) {
                ckpt_error = Some(e);
                return false;
            }
            last = Instant::now();
        }
        true
    })?;
    if let Some(e) = ckpt_error {
        return Err(e.context("writing the checkpoint"));
    }
    let seconds = t0.elapsed().as_secs_f64();
    // A time limit ends the render by design, without the flag: that is not an interruption.
    let interrupted = stop.load(Ordering::Relaxed) && film.spp < opts.spp;
    let mut out_meta = with_counts(&film, &metadata);
    if interrupted {
        out_meta.insert("partial".into(), "true".into());
        // A render with a target error is not resumed (it chose its count from its first
        // samples), so it leaves no checkpoint.
        if opts.target_relmse.is_none() {
            image_io::write_exr(&checkpoint, &film, &with_counts(&film, &ckpt_meta), true)?;
        }
    }
    // A part of a split render carries its exact sums so `merge` can add them bit for bit.
    image_io::write_exr(&job.exr, &film, &out_meta, job.part)?;
    image_io::write_png(&job.png, &film)?;
    if !interrupted && checkpoint.exists() {
        let _ = std::fs::remove_file(&checkpoint);
    }
    Ok(Report { film, resumed, seconds, interrupted, checkpoint })
}

/// The checkpoint's film, if there is a checkpoint; refuses one made with other settings
/// (`want`) or for another image than `like`.
fn resume_from(checkpoint: &Path, want: &Metadata, like: &Film) -> Result<Option<Film>> {
    let img = match image_io::read_header(checkpoint) {
        Err(_) if !checkpoint.exists() => return Ok(None),
        Err(e) => return Err(CheckpointError(format!("{e:#}")).into()),
        Ok(img) => img,
    };
    // Every setting this render has, and the adaptive ones it may lack (a uniform render must
    // not take up an adaptive one's counts).
    let adaptive = ["adaptive", "adaptive_passes"].map(String::from);
    let keys = want.keys().chain(adaptive.iter().filter(|k| !want.contains_key(*k)));
    for key in keys {
        if key == "scene" || key == "backend" {
            continue; // a moved file or another backend renders the same image
        }
        if let Some((got, want)) = differs(&img.attributes, want, key) {
            return Err(CheckpointError(format!(
                "{}: made with {key} = {got}, this render has {want}; refusing to mix (delete it or drop --resume)",
                checkpoint.display()
            ))
            .into());
        }
    }
    let film = image_io::read_film(checkpoint, LAYERS).map_err(|e| CheckpointError(format!("{e:#}")))?;
    if (film.width, film.height, film.window) != (like.width, like.height, like.window) {
        return Err(CheckpointError(format!("{}: another image size", checkpoint.display())).into());
    }
    Ok(Some(film))
}

/// Setting `key` as a file's header (`attributes`, keys `radiant:<key>`) and this render's
/// `want` give it, where they differ ("nothing" for a missing one).
fn differs(attributes: &Metadata, want: &Metadata, key: &str) -> Option<(String, String)> {
    let (got, want) = (attributes.get(&format!("radiant:{key}")), want.get(key));
    let text = |v: Option<&String>| v.map_or("nothing".to_string(), String::clone);
    (got != want).then(|| (text(got), text(want)))
}

/// The merged pilot that a part of an adaptive render past it allocates its samples from
/// (`RenderOptions::adaptive_part`): `path`'s film, refused unless it is the whole image's
/// pilot of `opts`'s render, made with the settings `want` (this render's `metadata`).
pub fn read_pilot(path: &Path, want: &Metadata, opts: &RenderOptions) -> Result<Film> {
    let bad = |m: String| anyhow::Error::from(CheckpointError(format!("{}: {m}", path.display())));
    let img = image_io::read_header(path).map_err(|e| CheckpointError(format!("{e:#}")))?;
    if !img.attributes.contains_key("radiant:adaptive_part") {
        return Err(bad(
            "not the merged pilot of a split adaptive render (render the pilot's parts with --adaptive --spp N --samples A..B, then merge them)".into(),
        ));
    }
    for key in crate::film::merge::SAME_RENDER {
        let k = key.strip_prefix("radiant:").unwrap_or(key);
        if let Some((got, want)) = differs(&img.attributes, want, k) {
            return Err(bad(format!("made with {k} = {got}, this render has {want}: not the pilot of this render")));
        }
    }
    let film = image_io::read_film(path, LAYERS).map_err(|e| CheckpointError(format!("{e:#}")))?;
    super::adaptive::check_pilot(opts, &film).map_err(bad)?;
    Ok(film)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::{self, Backend, BuildOptions};

    fn job(dir: &Path, seed: u64, resume: bool) -> Job {
        let opts = RenderOptions { width: 24, height: 20, spp: 48, seed, threads: 1, ..RenderOptions::default() };
        let scene = Scene::cornell_box();
        Job {
            opts,
            exr: dir.join("out.exr"),
            png: dir.join("out.png"),
            checkpoint_every: None,
            resume,
            part: false,
            metadata: metadata(&scene, &opts, "bvh"),
            pilot: None,
        }
    }

    #[test]
    fn a_stopped_job_resumed_gives_the_uninterrupted_bits() {
        let dir = tempfile::tempdir().unwrap();
        let scene = Scene::cornell_box();
        let (bvh, _) = accel::build(&scene, &BuildOptions::new(Backend::Bvh)).unwrap();
        // Stopped before it starts: it renders one pass, writes it partial with a checkpoint.
        let stopped = run(&scene, bvh.as_ref(), &job(dir.path(), 7, false), &AtomicBool::new(true), |_| {}).unwrap();
        assert!(stopped.interrupted && stopped.film.spp == super::super::BLOCK && stopped.checkpoint.exists());
        let partial = image_io::read_exr(&dir.path().join("out.exr")).unwrap();
        assert_eq!(partial.attributes.get("radiant:partial").map(String::as_str), Some("true"));
        let mut notes = Vec::new();
        let go = AtomicBool::new(false);
        let resumed = run(&scene, bvh.as_ref(), &job(dir.path(), 7, true), &go, |n| notes.push(n.to_string())).unwrap();
        assert!(!resumed.interrupted && resumed.resumed == stopped.film.spp && !stopped.checkpoint.exists());
        assert!(notes[0].starts_with("resuming from"), "{notes:?}");
        let whole = super::super::render(&scene, bvh.as_ref(), &job(dir.path(), 7, false).opts).unwrap();
        assert_eq!(resumed.film.spp, 48);
        assert_eq!(resumed.film.sums(), whole.sums());
    }

    #[test]
    fn a_stopped_adaptive_job_resumed_gives_the_uninterrupted_bits() {
        // Stopped after every block of its pilot (two) and every run of tiles after it (one a
        // pass here), each time resumed from its checkpoint: in the end the counts and sums of
        // the render never stopped, for both samplers, in one pass and in a time limit's passes.
        use crate::render::adaptive;
        use crate::sampler::SamplerKind;
        let scene = Scene::cornell_box();
        let (bvh, _) = accel::build(&scene, &BuildOptions::new(Backend::Bvh)).unwrap();
        for sampler in [SamplerKind::Sobol, SamplerKind::Independent] {
            for time_limit in [None, Some(1e9)] {
                let dir = tempfile::tempdir().unwrap();
                let mut j = job(dir.path(), 3, true);
                j.opts = RenderOptions { spp: 128, adaptive: true, sampler, time_limit, ..j.opts };
                j.metadata = metadata(&scene, &j.opts, "bvh");
                let whole = super::super::render(&scene, bvh.as_ref(), &j.opts).unwrap();
                let mut stops = 0;
                let last = loop {
                    let r = run(&scene, bvh.as_ref(), &j, &AtomicBool::new(true), |_| {}).unwrap();
                    if !r.interrupted {
                        break r;
                    }
                    stops += 1;
                    assert!(stops < 20, "{sampler:?} {time_limit:?}: does not finish");
                    // Its checkpoint is no part of a split render: `merge` says so.
                    let e = image_io::read_part(&r.checkpoint, LAYERS).err().expect("refused as a part");
                    assert!(format!("{e:#}").contains("a checkpoint of an adaptive render"), "{e:#}");
                };
                let passes = adaptive::passes(&j.opts);
                assert_eq!(stops, 2 + passes - 1, "{sampler:?} {time_limit:?}");
                assert_eq!(last.film.counts(), whole.counts(), "{sampler:?} {time_limit:?}");
                assert!(last.film.sums() == whole.sums(), "{sampler:?} {time_limit:?}: the sums differ");
                // The pilot's moments, its first half's sums among them, survive the checkpoints.
                assert_eq!(last.film.estimated_relmse, whole.estimated_relmse, "{sampler:?} {time_limit:?}");
                assert!(whole.estimated_relmse.is_some_and(|e| e > 0.0));
                assert!(!last.checkpoint.exists());
            }
        }
    }

    #[test]
    fn a_checkpoint_of_another_render_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let scene = Scene::cornell_box();
        let (bvh, _) = accel::build(&scene, &BuildOptions::new(Backend::Bvh)).unwrap();
        run(&scene, bvh.as_ref(), &job(dir.path(), 7, false), &AtomicBool::new(true), |_| {}).unwrap();
        let e = run(&scene, bvh.as_ref(), &job(dir.path(), 8, true), &AtomicBool::new(false), |_| {}).err().unwrap();
        let m = e.downcast_ref::<CheckpointError>().expect("a CheckpointError").0.clone();
        assert!(
            m.ends_with("made with seed = 7, this render has 8; refusing to mix (delete it or drop --resume)"),
            "{m}"
        );
        // An adaptive render's checkpoint is refused by a uniform render, and the other way.
        let with = |dir: &Path, resume, adaptive| {
            let mut j = job(dir, 7, resume);
            (j.opts.adaptive, j.opts.spp) = (adaptive, 128);
            j.metadata = metadata(&scene, &j.opts, "bvh");
            j
        };
        let (a, u) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        run(&scene, bvh.as_ref(), &with(a.path(), false, true), &AtomicBool::new(true), |_| {}).unwrap();
        run(&scene, bvh.as_ref(), &with(u.path(), false, false), &AtomicBool::new(true), |_| {}).unwrap();
        let cases = [
            (with(a.path(), true, false), "adaptive = on, this render has nothing"),
            (with(u.path(), true, true), "adaptive = nothing, this render has on"),
        ];
        for (j, want) in cases {
            let e = run(&scene, bvh.as_ref(), &j, &AtomicBool::new(false), |_| {}).err().unwrap();
            let m = e.downcast_ref::<CheckpointError>().expect("a CheckpointError").0.clone();
            assert!(m.contains(want), "{m}");
        }
    }
}
