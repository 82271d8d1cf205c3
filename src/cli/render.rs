//! `radiant render`: a scene to a multi-layer EXR and a PNG preview, through a render job.

use super::{
    load_scene, move_light, output_paths, parse_crop, parse_packet, parse_point, parse_range, parse_resolution,
    parse_seconds, parse_spp, parse_threads, scene_stem, Frames, InputError, Interrupted,
};
use anyhow::Result;
use clap::Args;
use glam::Vec3A;
use radiant::accel::embree::{self, QuadMode, TriangleMode};
use radiant::accel::{self, Backend, BuildOptions};
use radiant::film::Window;
use radiant::integrator::{Estimator, Integrator};
use radiant::render::job::{self, Job};
use radiant::render::{self, RenderOptions};
use radiant::sampler::SamplerKind;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

/// Images of fewer pixels get a note that their estimated error is rough (measured in
/// docs/performance.md, "Estimates on small images").
const ROUGH_BELOW_PIXELS: u64 = 64 * 64;

#[derive(Args)]
pub struct RenderArgs {
    /// Scene file (TOML); without one, the built-in Cornell box.
    pub scene: Option<PathBuf>,
    /// Samples per pixel [default: the scene's, else 64; with --time-limit, the most].
    #[arg(long, value_name = "N", value_parser = parse_spp)]
    pub spp: Option<u32>,
    /// Render only sample indices A..B of every pixel (a part of a split render; see merge).
    /// With --adaptive, the part's share A..B of the mean --spp: inside the pilot (its first
    /// quarter) or past it, with --pilot.
    #[arg(long, value_name = "A..B", value_parser = parse_range, conflicts_with_all = ["time_limit"])]
    pub samples: Option<(u32, u32)>,
    /// Render only the pixels x0..x1 × y0..y1 (x0,y0 inclusive, x1,y1 exclusive, from the
    /// top left): an EXR data window in the full image, and a part that `merge` can join.
    #[arg(long, value_name = "X0,Y0,X1,Y1", value_parser = parse_crop)]
    pub crop: Option<Window>,
    /// Write the accumulated samples to OUT.exr.checkpoint every SECS seconds (atomically);
    /// 0 turns it off.
    #[arg(long, value_name = "SECS", default_value_t = 60.0)]
    pub checkpoint: f64,
    /// Continue from OUT.exr.checkpoint (same scene, seed, spp and settings) to the same
    /// bits an uninterrupted render gives.
    #[arg(long, conflicts_with = "samples")]
    pub resume: bool,
    /// Render whole blocks of 16 samples per pixel until this many seconds have passed
    /// (with --adaptive: whole runs of tiles of its passes, each pixel toward its own count;
    /// without --spp, toward the mean the first block's speed affords).
    #[arg(long, value_name = "SECS", value_parser = parse_seconds)]
    pub time_limit: Option<f64>,
    /// Adaptive sampling: --spp is the mean; a quarter of it goes to every pixel, the rest
    /// where it lowers the image's relative error most (README, Command line, `--adaptive`).
    #[arg(long)]
    pub adaptive: bool,
    /// Choose the mean sample count to reach this relative MSE (as `radiant compare` reports
    /// it), predicted from the render's own samples: an adaptive render (implies --adaptive),
    /// for which --spp is then the most it takes (README, Command line, `--target-relmse`).
    #[arg(long, value_name = "E", value_parser = parse_relmse, conflicts_with_all = ["samples", "resume", "crop"])]
    pub target_relmse: Option<f64>,
    /// The merged pilot of an adaptive render split across machines (README, "Adaptive
    /// renders on a farm"), from which a part past the pilot (--samples) takes its counts.
    #[arg(long, value_name = "PILOT.exr", requires_all = ["adaptive", "samples"])]
    pub pilot: Option<PathBuf>,
    /// Seed of the image's random streams [default: the scene's, else 0].
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Worker threads (at most 1024); 0 = one per core. The image does not depend on it.
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = parse_threads)]
    pub threads: usize,
    /// Maximum scattering events per path; 0 = unbounded (Russian roulette ends paths).
    #[arg(long, value_name = "D")]
    pub max_depth: Option<u32>,
    /// Image size, e.g. 512x512 [default: the scene's].
    #[arg(long, value_name = "WxH", value_parser = parse_resolution)]
    pub resolution: Option<(u32, u32)>,
    /// Ray intersection backend [default: flat for a scene of at most 64 flat pieces on a CPU
    /// with AVX2, else embree where this build has it, else bvh; embree where --quads or
    /// --triangles is given].
    #[arg(long, value_enum)]
    pub backend: Option<Backend>,
    /// How paths are scheduled: a tile's paths stage by stage (wavefront) or one at a time
    /// (scalar, the reference). With the sobol sampler both give the same bits.
    #[arg(long, value_enum, default_value_t = Integrator::Wavefront)]
    pub integrator: Integrator,
    /// Direct-light estimator: light sampling, BRDF sampling, or both with MIS.
    #[arg(long, value_enum, default_value_t = Estimator::Mis)]
    pub estimator: Estimator,
    /// Sample numbers: Owen-scrambled Sobol points (stratified) or independent MT19937
    /// streams [default: the scene's, else sobol].
    #[arg(long, value_enum)]
    pub sampler: Option<SamplerKind>,
    /// Russian roulette from this many scattering events on [default: the scene's, else 5].
    #[arg(long, value_name = "N")]
    pub rr_depth: Option<u32>,
    /// Turn Russian roulette off (needs --max-depth D > 0).
    #[arg(long)]
    pub no_roulette: bool,
    /// Draw bounces from the BRDF alone, not also toward point lights' mirror images in
    /// glossy faces (the same image in expectation; for validation).
    #[arg(long)]
    pub no_mirror_sampling: bool,
    /// Embree packet width for camera rays and first shadow rays, and where no geometry calls
    /// back into radiant (`--no-robust`'s quads, Embree's own) for bounce and shadow rays too:
    /// 1 (single rays), 4, 8, 16, or auto, the widest this CPU runs natively (16 with
    /// AVX-512, 8 with AVX2, else 4)
    #[arg(long, value_name = "W", default_value = "auto", value_parser = parse_packet)]
    pub packet: usize,
    /// How the embree backend represents quads [default: flat (outside Embree, 16 rays at a
    /// time) beside triangles where the quads are at most 64 pieces and the CPU has AVX2,
    /// else user; with --no-robust native where Embree runs AVX-512 kernels, else triangles:
    /// the faster exact one for each]
    #[arg(long, value_enum)]
    pub quads: Option<QuadMode>,
    /// How the embree backend represents triangles: Embree's own, two that share an edge
    /// as one of its quads or one each, or radiant's watertight test in a user geometry (no
    /// ray escapes a closed mesh) [default: native; with --no-robust, pairs where Embree runs
    /// AVX-512 kernels: the faster for each]
    #[arg(long, value_enum)]
    pub triangles: Option<TriangleMode>,
    /// Build the embree scene without RTC_SCENE_FLAG_ROBUST, as Mitsuba 3 does by default,
    /// with quads as Embree's own (AVX-512) or as its triangles unless --quads says
    /// otherwise: faster (1.13–1.20× on Mitsuba's box, docs/performance.md), but rays aimed
    /// at shared edges, of triangles and of quads, can slip through (docs/stability.md).
    #[arg(long)]
    pub no_robust: bool,
    /// Move the scene's point light here (a scene with one point light).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_point)]
    pub light: Option<Vec3A>,
    /// A walkthrough: one image per row of FILE.csv (eye, target and optionally the light;
    /// README, "Walkthroughs"), written as OUT_0000.exr, OUT_0001.exr, ...
    #[arg(long, value_name = "FILE.csv", conflicts_with_all = ["light", "resume"])]
    pub frames: Option<PathBuf>,
    /// Output EXR [default: <scene name>.exr in the current folder].
    #[arg(short = 'o', long = "output", value_name = "OUT.exr")]
    pub output: Option<PathBuf>,
    /// Output PNG preview [default: the EXR path with .png].
    #[arg(long, value_name = "OUT.png")]
    pub png: Option<PathBuf>,
}

/// A part of an adaptive render (`--adaptive --samples A..B`): its share of the mean (checked
/// against the pilot's end, with the sampler, by `adaptive::check_share`).
fn adaptive_part(args: &RenderArgs) -> Result<Option<(u32, u32)>, InputError> {
    let fail = |m: String| Err(InputError(m));
    match (args.adaptive, args.samples, args.spp) {
        (false, Some(_), Some(_)) => {
            fail("--samples A..B renders B - A samples: without --adaptive it takes no --spp".into())
        }
        (true, Some(_), None) => fail(
            "--adaptive --samples A..B needs --spp N: the mean whose samples 0..N the parts share (README, \"Adaptive renders on a farm\")"
                .into(),
        ),
        (true, None, _) if args.crop.is_some() => fail(
            "--adaptive --crop needs --samples A..B: the counts come from the whole image's pilot, so a crop is a part of a split render (README, \"Adaptive renders on a farm\")"
                .into(),
        ),
        (true, Some(share), Some(_)) => Ok(Some(share)),
        _ => Ok(None),
    }
}

fn parse_relmse(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(e) if e.is_finite() && e > 0.0 => Ok(e),
        _ => Err(format!("'{s}' is not a positive relative MSE (e.g. 1e-3)")),
    }
}

pub fn run(mut args: RenderArgs) -> Result<()> {
    // A target error is met by choosing where the samples go, as well as how many.
    args.adaptive |= args.target_relmse.is_some();
    let scene = move_light(load_scene(args.scene.as_deref())?, args.light)?;
    let s = scene.settings;
    let (width, height) = args.resolution.unwrap_or((s.width, s.height));
    let adaptive_part = adaptive_part(&args)?;
    let mut opts = RenderOptions {
        width,
        height,
        spp: match (args.samples, adaptive_part) {
            (Some((a, b)), None) => b - a,
            _ => args.spp.unwrap_or(s.spp),
        },
        first_sample: if adaptive_part.is_some() { 0 } else { args.samples.map_or(0, |(a, _)| a) },
        seed: args.seed.unwrap_or(s.seed),
        max_depth: args.max_depth.unwrap_or(s.max_depth),
        threads: args.threads,
        progress: std::io::stderr().is_terminal(),
        sampler: args.sampler.unwrap_or(s.sampler),
        estimator: args.estimator,
        rr_depth: (!args.no_roulette).then_some(args.rr_depth.unwrap_or(s.rr_depth)),
        mirror_sampling: !args.no_mirror_sampling,
        time_limit: args.time_limit,
        crop: args.crop,
        integrator: args.integrator,
        adaptive: args.adaptive,
        adaptive_part,
        target_relmse: args.target_relmse,
    };
    if args.target_relmse.is_some() {
        // The target chooses the count; --spp (not the scene's) caps it.
        opts.spp = args.spp.unwrap_or(u32::MAX);
    }
    if let Some(share) = adaptive_part {
        render::adaptive::check_share(opts.spp, share, opts.sampler, args.pilot.is_some()).map_err(InputError)?;
    }
    if let Some(c) = args.crop {
        if c.x1 > width || c.y1 > height {
            return Err(InputError(format!("--crop {c} leaves the {width}x{height} image")).into());
        }
    }
    if args.time_limit.is_some() && args.spp.is_none() {
        // The time decides; no sample count caps it (an adaptive render aims at the mean its
        // first block's speed affords).
        if args.adaptive && args.resume {
            return Err(InputError(
                "--adaptive --time-limit --resume needs --spp N: without it the count is chosen from the speed of the first block, which a resumed render cannot repeat".into(),
            )
            .into());
        }
        opts.spp = u32::MAX;
    }
    render::check_limits(&opts).map_err(|m| InputError(format!("--resolution {m}")))?;
    if opts.rr_depth.is_none() && opts.max_depth == 0 {
        return Err(InputError(
            "--no-roulette needs --max-depth D > 0: without roulette or a depth bound paths never end".into(),
        )
        .into());
    }
    let (exr, png) = output_paths(args.output, args.png, &scene_stem(args.scene.as_deref()))?;
    let frames = Frames::new(&scene, args.frames.as_deref(), &exr, &png)?;

    let t0 = Instant::now();
    // Asking for one of Embree's representations asks for Embree.
    let embree_asked = args.quads.is_some() || args.triangles.is_some();
    let default = if embree_asked { Backend::default_available() } else { Backend::default_for(&scene) };
    let mut build = BuildOptions::new(args.backend.unwrap_or(default));
    build.embree.quads = args.quads;
    build.embree.triangles = args.triangles;
    build.embree.packet = args.packet;
    build.embree.robust = !args.no_robust;
    if !embree::AVAILABLE {
        eprintln!("note: {}", embree::MISSING);
    }
    let (accel, _) = accel::build(&scene, &build)?;
    let build_s = t0.elapsed().as_secs_f64();
    // Ctrl-C or SIGTERM: finish the current pass, write the image so far and a checkpoint.
    // A second one exits at once (the last checkpoint on disk stays intact: it is replaced
    // only by an atomic rename).
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 130, stop.clone())?;
        signal_hook::flag::register(sig, stop.clone())?;
    }
    let mut times = Vec::new();
    for f in frames.iter() {
        let scene = f.apply(&scene);
        let (exr, png) = (f.exr(), f.png());
        let metadata = job::metadata(&scene, &opts, &accel.settings());
        let pilot = args.pilot.as_deref().map(|p| job::read_pilot(p, &metadata, &opts)).transpose()?;
        let job = Job {
            opts,
            exr: exr.clone(),
            png: png.clone(),
            // A render with a target chooses its count from its first samples, which a
            // checkpoint does not keep apart: it is not resumed, so it writes none.
            checkpoint_every: (args.checkpoint > 0.0 && args.samples.is_none() && args.target_relmse.is_none())
                .then_some(args.checkpoint),
            resume: args.resume,
            part: args.samples.is_some() || args.crop.is_some(),
            metadata,
            pilot,
        };
        let report = job::run(&scene, accel.as_ref(), &job, &stop, |n| eprintln!("note: {n}"))?;
        let (film, secs, done) = (&report.film, report.seconds, report.resumed);
        if report.interrupted {
            // Without a count (a time limit or a target chose it) there is no "of N".
            let of = if opts.spp == u32::MAX { String::new() } else { format!(" of {}", opts.spp) };
            let then = match args.target_relmse {
                Some(_) => "; a render with --target-relmse is not resumed: render it again".to_string(),
                None => format!(" and the checkpoint {} (continue with --resume)", report.checkpoint.display()),
            };
            return Err(Interrupted(format!(
                "{}interrupted at {}{of} spp{}: wrote the partial image {}{then}",
                f.label(),
                film.spp,
                if args.adaptive { " (the mean)" } else { "" },
                exr.display(),
            ))
            .into());
        }
        if args.adaptive
            && args.spp.is_some()
            && args.target_relmse.is_none()
            && film.counts().is_none()
            && film.spp < opts.spp
        {
            let pilot = render::adaptive::pilot_spp(opts.spp, render::BLOCK);
            eprintln!(
                "note: {}the time limit ended the pilot at {} of its {pilot} spp: the image is uniform; a smaller --spp (the pilot is a quarter of it) leaves time to adapt",
                f.label(),
                film.spp
            );
        }
        // Only this run's samples count toward its speed.
        let samples = film.window.area() as f64 * (film.spp - done) as f64;
        let crop = args.crop.map_or(String::new(), |c| format!(" (crop {c})"));
        eprintln!(
            "{}rendered {} at {width}x{height}{crop}, {} spp in {secs:.2} s ({:.3} M samples/s, {} backend, build {:.1} ms): {}, {}",
            f.label(),
            scene.source,
            film.spp,
            samples / secs / 1e6,
            accel.name(),
            build_s * 1e3,
            exr.display(),
            png.display()
        );
        if let Some(c) = film.counts() {
            let (lo, hi) = (c.iter().min().copied().unwrap_or(0), c.iter().max().copied().unwrap_or(0));
            // A target's line below carries the estimate.
            let est = match film.estimated_relmse {
                Some(e) if args.target_relmse.is_none() => format!("; estimated relMSE {e:.3e}"),
                _ => String::new(),
            };
            eprintln!("{}adaptive: {lo} to {hi} samples a pixel, {} on average{est}", f.label(), film.spp);
        } else if (args.adaptive || args.target_relmse.is_some()) && args.samples.is_none() {
            // Every pixel has the mean: a mean of at most one block is all pilot, or the split
            // came out even (one pixel, or a noiseless image).
            let est = match film.estimated_relmse {
                Some(e) if args.target_relmse.is_none() => format!("; estimated relMSE {e:.3e}"),
                _ => String::new(),
            };
            let n = film.spp;
            let why = if render::adaptive::pilot_spp(n, render::BLOCK) >= n {
                format!("a mean of {n} is all pilot (the counts differ only past one block of {})", render::BLOCK)
            } else {
                "the pilot's noise called for no other split".to_string()
            };
            eprintln!("{}adaptive: {n} samples every pixel, {why}{est}", f.label());
        }
        // The estimate averages the pixels' errors; on few pixels one pixel's rare bright path
        // moves the image's error by more than its samples' spread shows.
        let px = film.window.area();
        if film.estimated_relmse.is_some() && px < ROUGH_BELOW_PIXELS {
            eprintln!(
                "note: {}an estimate over {px} pixels is rough: one pixel's rare bright path moves so small an image's error more than its samples show (on the built-in box at targets of 1e-2 and 3e-2, 16x16 reached 0.4-2.9x the target, 32x32 1.2-1.3x, 64x64 0.8-0.9x)",
                f.label()
            );
        }
        if let (Some(target), Some(est)) = (args.target_relmse, film.estimated_relmse) {
            eprintln!("{}target relMSE {target:.3e}: estimated {est:.3e} at a mean of {} spp", f.label(), film.spp);
            // Past the target only by the rounding of the counts to whole samples, nothing
            // stopped it: no note.
            let why = match (args.spp, args.time_limit) {
                (Some(n), _) if film.spp >= n => Some(format!("--spp {n} caps the mean")),
                (_, Some(t)) if secs >= t => Some(format!("the time limit of {t} s ended it")),
                _ if film.spp >= render::adaptive::MOST_SPP => {
                    Some(format!("the most a render chooses is a mean of {} spp", render::adaptive::MOST_SPP))
                }
                _ => None,
            };
            if let Some(why) = why.filter(|_| est > target) {
                eprintln!("note: {}the target needs more samples: {why}", f.label());
            }
        }
        if film.discarded > 0 {
            eprintln!(
                "warning: {}{} samples were NaN or infinite and were dropped (counted as black)",
                f.label(),
                film.discarded
            );
        }
        times.push(secs);
    }
    frames.summary(&times);
    Ok(())
}
