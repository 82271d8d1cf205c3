//! The `radiant` command line: argument definitions and the commands behind them.

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use glam::Vec3A;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use radiant::accel::embree::{self, QuadMode, TriangleMode};
use radiant::accel::{self, Backend, BuildOptions};
use radiant::film::Window;
use radiant::image_io;
use radiant::integrator::{Estimator, LAYERS};
use radiant::light::Lights;
use radiant::render::job::{self, CheckpointError, Job};
use radiant::render::{self, RenderOptions};
use radiant::rrf;
use radiant::sampler::SamplerKind;
use radiant::scene::{Scene, SceneError, CORNELL_BOX_NAME};
use std::io::Write;

/// println! that returns the error instead of panicking (a closed pipe: `radiant info | head`).
macro_rules! out {
    ($($t:tt)*) => {
        writeln!(std::io::stdout(), $($t)*)?
    };
}
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

#[derive(Parser)]
#[command(
    name = "radiant",
    version,
    about = "A Monte Carlo path tracer: physically based global illumination on the CPU"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    /// List every loading problem (each non-planar quad, ...) instead of one line per file
    /// and kind.
    #[arg(short, long, global = true)]
    pub verbose: bool,
}

/// `--verbose`, set once from the parsed arguments before any command runs.
pub static VERBOSE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

#[derive(Subcommand)]
pub enum Command {
    /// Render a scene to a multi-layer EXR and a PNG preview.
    Render(RenderArgs),
    /// Compare two EXR images layer by layer (B is the reference).
    Compare(CompareArgs),
    /// Print a scene's primitive counts, bounds and the available backends.
    Info(InfoArgs),
    /// Error against time: render at several sample counts and compare with a reference.
    Converge(ConvergeArgs),
    /// Merge the parts of a render split with `render --samples A..B` into one image.
    Merge(MergeArgs),
    /// Radiance regression functions: learn a scene's indirect light, render it fast.
    #[command(subcommand)]
    Rrf(RrfCommand),
}

#[derive(Subcommand)]
pub enum RrfCommand {
    /// Sample light positions and surface points, estimate their indirect light by path
    /// tracing, partition and train networks; write the model.
    Train(RrfTrainArgs),
    /// Render with direct light by shadow rays and indirect light from a model.
    Render(RrfRenderArgs),
}

#[derive(Args)]
pub struct RrfTrainArgs {
    /// Scene file (TOML) with one point light and an [rrf] light box [default: the built-in
    /// point-lit Cornell box, scenes/cornell_point.toml].
    pub scene: Option<PathBuf>,
    /// Light positions (a Latin hypercube in the light box) [default: the scene's
    /// `[rrf] lights`, else 64].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub lights: Option<u32>,
    /// Surface points per light position (camera rays through random image points).
    #[arg(long, value_name = "K", default_value_t = 1000, value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub points: u32,
    /// Paths per point for its indirect radiance.
    #[arg(long, value_name = "M", default_value_t = 512, value_parser = clap::value_parser!(u32).range(2..=1_000_000))]
    pub paths: u32,
    /// Relative RMS validation error a leaf must reach before splitting stops.
    #[arg(long, value_name = "E", default_value_t = 0.05)]
    pub target: f64,
    /// Deepest kd-tree split per object.
    #[arg(long, value_name = "D", default_value_t = 6)]
    pub max_split_depth: u32,
    /// Seed of the light positions, points, paths and initial weights.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// Worker threads; 0 = one per core.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub threads: usize,
    #[arg(long, value_enum)]
    pub backend: Option<Backend>,
    /// Output model file.
    #[arg(short = 'o', long = "output", value_name = "scene.rrf")]
    pub output: PathBuf,
}

#[derive(Args)]
pub struct RrfRenderArgs {
    /// Scene file (TOML) the model was trained on [default: the built-in point-lit Cornell box].
    pub scene: Option<PathBuf>,
    /// The model from `radiant rrf train`.
    #[arg(long, value_name = "scene.rrf")]
    pub model: PathBuf,
    /// Where the point light is.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_point)]
    pub light: Vec3A,
    /// Samples per pixel (camera rays; each costs one shadow ray and one network).
    #[arg(long, value_name = "N", default_value_t = 4, value_parser = parse_spp)]
    pub spp: u32,
    #[arg(long, value_name = "WxH", value_parser = parse_resolution)]
    pub resolution: Option<(u32, u32)>,
    #[arg(long, value_name = "S", default_value_t = 0)]
    pub seed: u64,
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub threads: usize,
    #[arg(long, value_enum)]
    pub backend: Option<Backend>,
    /// Output EXR [default: <scene name>_rrf.exr].
    #[arg(short = 'o', long = "output", value_name = "OUT.exr")]
    pub output: Option<PathBuf>,
    #[arg(long, value_name = "OUT.png")]
    pub png: Option<PathBuf>,
}

#[derive(Args)]
pub struct MergeArgs {
    /// Part images from `radiant render --samples A..B`, in any order.
    #[arg(required = true)]
    pub parts: Vec<PathBuf>,
    /// Output EXR.
    #[arg(short = 'o', long = "output", value_name = "OUT.exr")]
    pub output: PathBuf,
    /// Output PNG preview [default: the EXR path with .png].
    #[arg(long, value_name = "OUT.png")]
    pub png: Option<PathBuf>,
}

#[derive(Args)]
pub struct RenderArgs {
    /// Scene file (TOML); without one, the built-in Cornell box.
    pub scene: Option<PathBuf>,
    /// Samples per pixel [default: the scene's, else 64; with --time-limit, the most].
    #[arg(long, value_name = "N", value_parser = parse_spp)]
    pub spp: Option<u32>,
    /// Render only sample indices A..B of every pixel (a part of a split render; see merge).
    #[arg(long, value_name = "A..B", value_parser = parse_range, conflicts_with_all = ["spp", "time_limit"])]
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
    /// Render whole passes of 16 samples per pixel until this many seconds have passed.
    #[arg(long, value_name = "SECS", value_parser = parse_seconds)]
    pub time_limit: Option<f64>,
    /// Seed of the image's random streams [default: the scene's, else 0].
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Worker threads; 0 = one per core. The image does not depend on it.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub threads: usize,
    /// Maximum scattering events per path; 0 = unbounded (Russian roulette ends paths).
    #[arg(long, value_name = "D")]
    pub max_depth: Option<u32>,
    /// Image size, e.g. 512x512 [default: the scene's].
    #[arg(long, value_name = "WxH", value_parser = parse_resolution)]
    pub resolution: Option<(u32, u32)>,
    /// Ray intersection backend [default: embree where this build has it, else bvh].
    #[arg(long, value_enum)]
    pub backend: Option<Backend>,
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
    /// Embree packet width for camera rays: 1 (single rays), 4, 8 or 16.
    #[arg(long, value_name = "W", default_value_t = 16, value_parser = parse_packet)]
    pub packet: usize,
    /// How the embree backend represents quads (native and triangles are for comparison).
    #[arg(long, value_enum, default_value_t = QuadMode::User)]
    pub quads: QuadMode,
    /// How the embree backend represents triangles: Embree's own (fast) or radiant's
    /// watertight test in a user geometry (no ray escapes a closed mesh).
    #[arg(long, value_enum, default_value_t = TriangleMode::Native)]
    pub triangles: TriangleMode,
    /// Move the scene's point light here (a scene with one point light).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_point)]
    pub light: Option<Vec3A>,
    /// Output EXR [default: <scene name>.exr in the current folder].
    #[arg(short = 'o', long = "output", value_name = "OUT.exr")]
    pub output: Option<PathBuf>,
    /// Output PNG preview [default: the EXR path with .png].
    #[arg(long, value_name = "OUT.png")]
    pub png: Option<PathBuf>,
}

#[derive(Args)]
pub struct CompareArgs {
    pub a: PathBuf,
    /// The reference.
    pub b: PathBuf,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct ConvergeArgs {
    /// Scene file (TOML); without one, the built-in Cornell box.
    pub scene: Option<PathBuf>,
    /// The converged reference image (its size is the render size).
    #[arg(long, value_name = "REF.exr")]
    pub reference: PathBuf,
    /// Sample counts to render, e.g. 1,2,4,8,16.
    #[arg(long, value_name = "N,N,...", value_delimiter = ',', required = true, value_parser = clap::value_parser!(u32).range(1..))]
    pub spp: Vec<u32>,
    /// Backends to compare (repeat or comma-separate) [default: embree where built, else bvh].
    #[arg(long, value_enum, value_delimiter = ',')]
    pub backend: Vec<Backend>,
    /// Direct-light estimators to compare (repeat or comma-separate).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "mis")]
    pub estimator: Vec<Estimator>,
    /// Samplers to compare (repeat or comma-separate) [default: the scene's, else sobol].
    #[arg(long, value_enum, value_delimiter = ',')]
    pub sampler: Vec<SamplerKind>,
    /// Embree packet widths for camera rays to compare: 1 (single rays), 4, 8, 16.
    #[arg(long, value_name = "W,W,...", value_delimiter = ',', default_value = "16", value_parser = parse_packet)]
    pub packet: Vec<usize>,
    /// Independent runs (seeds) per sample count.
    #[arg(long, value_name = "K", default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..))]
    pub runs: u32,
    /// Worker threads; 0 = one per core.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub threads: usize,
    /// Maximum scattering events per path; 0 = unbounded.
    #[arg(long, value_name = "D", default_value_t = 0)]
    pub max_depth: u32,
    /// Output CSV: one row per render and layer.
    #[arg(short = 'o', long = "output", value_name = "conv.csv", default_value = "converge.csv")]
    pub output: PathBuf,
    /// Output chart (log-log relMSE against seconds).
    #[arg(long, value_name = "conv.png")]
    pub plot: Option<PathBuf>,
    /// Move the scene's point light here (a scene with one point light).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_point)]
    pub light: Option<Vec3A>,
}

#[derive(Args)]
pub struct InfoArgs {
    /// Scene file (TOML); without one, the built-in Cornell box.
    pub scene: Option<PathBuf>,
}

/// The render was interrupted (SIGINT/SIGTERM) and wrote its partial image: exit code 130.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Interrupted(pub String);

/// An error in what the user gave us (exit code 2), as opposed to a failure while working.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

fn parse_spp(s: &str) -> Result<u32, String> {
    let n: u64 = s.trim().parse().map_err(|_| format!("'{s}' is not a whole number of samples"))?;
    match n {
        0 => Err("must be at least 1".into()),
        n if n > u32::MAX as u64 => Err(format!(
            "{n} exceeds the limit of {} samples per pixel (sample counts are 32-bit, and at 10 M samples/s one pixel alone would take {:.0} hours)",
            u32::MAX,
            n as f64 / 1e7 / 3600.0
        )),
        n => Ok(n as u32),
    }
}

fn parse_range(s: &str) -> Result<(u32, u32), String> {
    let (a, b) = s.split_once("..").ok_or_else(|| format!("'{s}' is not a sample range A..B"))?;
    let num = |v: &str| v.trim().parse::<u32>().map_err(|_| format!("'{s}' is not a sample range A..B"));
    let (a, b) = (num(a)?, num(b)?);
    if a >= b {
        return Err(format!("the range {a}..{b} is empty"));
    }
    Ok((a, b))
}

fn parse_crop(s: &str) -> Result<Window, String> {
    let v: Vec<u32> = s
        .split(',')
        .map(|v| v.trim().parse::<u32>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("'{s}' is not a pixel window X0,Y0,X1,Y1 (four whole numbers)"))?;
    let [x0, y0, x1, y1] = v[..] else { return Err(format!("'{s}' is not a pixel window X0,Y0,X1,Y1")) };
    if x0 >= x1 || y0 >= y1 {
        return Err(format!("the window {s} is empty: it needs X0 < X1 and Y0 < Y1"));
    }
    Ok(Window { x0, y0, x1, y1 })
}

fn parse_point(s: &str) -> Result<Vec3A, String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|v| v.trim().parse::<f32>().ok().filter(|x| x.is_finite()))
        .collect::<Option<_>>()
        .ok_or_else(|| format!("'{s}' is not a point X,Y,Z (three finite numbers)"))?;
    match v[..] {
        [x, y, z] => Ok(Vec3A::new(x, y, z)),
        _ => Err(format!("'{s}' is not a point X,Y,Z (three numbers)")),
    }
}

/// Moves the scene's one point light to `p` (`--light`).
fn move_light(mut scene: Scene, p: Option<Vec3A>) -> Result<Scene> {
    if let Some(p) = p {
        if scene.point_lights.len() != 1 {
            return Err(InputError(format!(
                "--light moves a scene's one point light; {} has {}",
                scene.source,
                scene.point_lights.len()
            ))
            .into());
        }
        scene.point_lights[0].position = p;
    }
    Ok(scene)
}

fn parse_seconds(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(t) if t.is_finite() && t > 0.0 => Ok(t),
        _ => Err(format!("'{s}' is not a positive number of seconds")),
    }
}

fn parse_packet(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(w @ (1 | 4 | 8 | 16)) => Ok(w),
        _ => Err(format!("'{s}' is not a packet width: 1, 4, 8 or 16")),
    }
}

fn parse_resolution(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("'{s}' is not WxH (e.g. 512x512)"))?;
    let parse = |v: &str| v.trim().parse::<u32>().map_err(|_| format!("'{s}' is not WxH (e.g. 512x512)"));
    let (w, h) = (parse(w)?, parse(h)?);
    if w == 0 || h == 0 {
        return Err(format!("{w}x{h} has a zero side"));
    }
    Ok((w, h))
}

fn load_scene(path: Option<&Path>) -> Result<Scene> {
    let scene = match path {
        None => Scene::cornell_box(),
        Some(p) => Scene::load(p)?,
    };
    for w in scene.warnings.lines(VERBOSE.load(std::sync::atomic::Ordering::Relaxed)) {
        eprintln!("warning: {w}");
    }
    Ok(scene)
}

fn scene_stem(path: Option<&Path>) -> String {
    path.and_then(|p| p.file_stem()).map_or("cornell_box".into(), |s| s.to_string_lossy().into_owned())
}

/// Refuses an output path whose folder does not exist, before any work is done for it.
fn check_folder(out: &Path) -> Result<()> {
    let dir = out.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(InputError(format!("{}: the folder {} does not exist", out.display(), dir.display())).into());
    }
    Ok(())
}

/// The EXR (default `<stem>.exr`) and PNG (default: the EXR's path with .png) outputs, checked.
fn output_paths(exr: Option<PathBuf>, png: Option<PathBuf>, stem: &str) -> Result<(PathBuf, PathBuf)> {
    let exr = exr.unwrap_or_else(|| PathBuf::from(format!("{stem}.exr")));
    let png = png.unwrap_or_else(|| exr.with_extension("png"));
    check_folder(&exr)?;
    check_folder(&png)?;
    Ok((exr, png))
}

pub fn render(args: RenderArgs) -> Result<()> {
    let scene = move_light(load_scene(args.scene.as_deref())?, args.light)?;
    let s = scene.settings;
    let (width, height) = args.resolution.unwrap_or((s.width, s.height));
    let mut opts = RenderOptions {
        width,
        height,
        spp: args.samples.map_or(args.spp.unwrap_or(s.spp), |(a, b)| b - a),
        first_sample: args.samples.map_or(0, |(a, _)| a),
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
    };
    if let Some(c) = args.crop {
        if c.x1 > width || c.y1 > height {
            return Err(InputError(format!("--crop {c} leaves the {width}x{height} image")).into());
        }
    }
    if args.time_limit.is_some() && args.spp.is_none() {
        // The time decides; no sample count caps it.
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

    let t0 = Instant::now();
    let mut build = BuildOptions::new(args.backend.unwrap_or_else(Backend::default_available));
    build.embree.quads = args.quads;
    build.embree.triangles = args.triangles;
    build.embree.packet = args.packet;
    if !embree::AVAILABLE {
        eprintln!("note: {}", embree::MISSING);
    }
    let (accel, _) = accel::build(&scene, &build)?;
    let build_s = t0.elapsed().as_secs_f64();
    let job = Job {
        opts,
        exr: exr.clone(),
        png: png.clone(),
        checkpoint_every: (args.checkpoint > 0.0 && args.samples.is_none()).then_some(args.checkpoint),
        resume: args.resume,
        part: args.samples.is_some() || args.crop.is_some(),
        metadata: job::metadata(&scene, &opts, accel.name()),
    };
    // Ctrl-C or SIGTERM: finish the current pass, write the image so far and a checkpoint.
    // A second one exits at once (the last checkpoint on disk stays intact: it is replaced
    // only by an atomic rename).
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 130, stop.clone())?;
        signal_hook::flag::register(sig, stop.clone())?;
    }
    let report = job::run(&scene, accel.as_ref(), &job, &stop, |n| eprintln!("note: {n}"))?;
    let (film, secs, done) = (&report.film, report.seconds, report.resumed);
    if report.interrupted {
        return Err(Interrupted(format!(
            "interrupted at {} of {} spp: wrote the partial image {} and the checkpoint {} (continue with --resume)",
            film.spp,
            opts.spp,
            exr.display(),
            report.checkpoint.display()
        ))
        .into());
    }
    // Only this run's samples count toward its speed.
    let samples = film.window.area() as f64 * (film.spp - done) as f64;
    let crop = args.crop.map_or(String::new(), |c| format!(" (crop {c})"));
    eprintln!(
        "rendered {} at {width}x{height}{crop}, {} spp in {secs:.2} s ({:.3} M samples/s, {} backend, build {:.1} ms): {}, {}",
        scene.source,
        film.spp,
        samples / secs / 1e6,
        accel.name(),
        build_s * 1e3,
        exr.display(),
        png.display()
    );
    if film.discarded > 0 {
        eprintln!("warning: {} samples were NaN or infinite and were dropped (counted as black)", film.discarded);
    }
    Ok(())
}

pub fn compare(args: CompareArgs) -> Result<()> {
    let read = |p: &Path| image_io::read_exr(p).map_err(|e| InputError(format!("{e:#}")));
    let (a, b) = (read(&args.a)?, read(&args.b)?);
    let diffs = image_io::compare(&a, &b)
        .map_err(|e| InputError(format!("{} vs {}: {e:#}", args.a.display(), args.b.display())))?;
    if args.json {
        out!("{}", serde_json::to_string_pretty(&diffs)?);
    } else {
        out!("{:<10} {:>12} {:>12}  {:<30}  {:<30}", "layer", "rmse", "relmse", "mean A (rgb)", "mean B (rgb)");
        for d in &diffs {
            let m = |v: [f64; 3]| format!("{:.5} {:.5} {:.5}", v[0], v[1], v[2]);
            out!("{:<10} {:>12.5e} {:>12.5e}  {:<30}  {:<30}", d.layer, d.rmse, d.rel_mse, m(d.mean_a), m(d.mean_b));
        }
    }
    Ok(())
}

pub fn info(args: InfoArgs) -> Result<()> {
    let scene = load_scene(args.scene.as_deref())?;
    let lights = Lights::new(&scene);
    let b = scene.bounds();
    let name = if args.scene.is_none() { CORNELL_BOX_NAME.to_string() } else { scene.source.clone() };
    out!("scene:      {name}");
    out!("quads:      {}", scene.quads.len());
    out!("triangles:  {}", scene.triangles.len());
    out!("lights:     {} emitting primitives, {} point lights", lights.emitters().len(), lights.points().len());
    if !lights.mirrors().is_empty() {
        out!(
            "mirrors:    {} images of point lights in glossy faces (Phong exponent >= {}): bounces aim at them",
            lights.mirrors().len(),
            radiant::light::mirror::MIN_EXPONENT
        );
    }
    if let Some(lb) = scene.light_box {
        out!("rrf box:    {}", box_text(&lb));
    }
    out!("materials:  {}", scene.materials.len());
    out!("bounds:     {}", box_text(&b));
    let s = scene.settings;
    out!(
        "render:     {}x{}, {} spp, max depth {}, seed {}, sampler {}, roulette from {}",
        s.width,
        s.height,
        s.spp,
        s.max_depth,
        s.seed,
        s.sampler.name(),
        s.rr_depth
    );
    out!("backends:   {}bvh (radiant's own BVH, pure Rust)", if embree::AVAILABLE { "embree (default), " } else { "" });
    print_embree()
}

fn box_text(b: &radiant::geometry::Aabb) -> String {
    let (lo, hi) = (b.min, b.max);
    format!("[{:.6}, {:.6}, {:.6}] to [{:.6}, {:.6}, {:.6}]", lo.x, lo.y, lo.z, hi.x, hi.y, hi.z)
}

#[cfg(has_embree)]
fn print_embree() -> Result<()> {
    match embree::Device::new() {
        Ok(d) => {
            let [p4, p8, p16] = d.native_packets();
            out!(
                "embree:     {} (ISA {}; native packets 4/8/16: {p4}/{p8}/{p16})",
                d.version(),
                embree::selected_isa()
            );
        }
        Err(e) => out!("embree:     unavailable: {e}"),
    }
    Ok(())
}

#[cfg(not(has_embree))]
fn print_embree() -> Result<()> {
    out!("embree:     {}", embree::MISSING);
    Ok(())
}

pub fn converge(args: ConvergeArgs) -> Result<()> {
    use radiant::converge::{self, Config};
    let scene = move_light(load_scene(args.scene.as_deref())?, args.light)?;
    let reference = image_io::read_exr(&args.reference).map_err(|e| InputError(format!("{e:#}")))?;
    let backends = if args.backend.is_empty() { vec![Backend::default_available()] } else { args.backend.clone() };
    let mut configs = Vec::new();
    for &backend in &backends {
        // The packet width only means something for Embree.
        let packets = if backend == Backend::Embree { args.packet.clone() } else { vec![1] };
        let samplers = if args.sampler.is_empty() { vec![scene.settings.sampler] } else { args.sampler.clone() };
        for &estimator in &args.estimator {
            for &sampler in &samplers {
                for &packet in &packets {
                    configs.push(Config { backend, estimator, sampler, packet });
                }
            }
        }
    }
    let base = RenderOptions {
        width: reference.width as u32,
        height: reference.height as u32,
        max_depth: args.max_depth,
        threads: args.threads,
        ..RenderOptions::default()
    };
    eprintln!(
        "converge: {} at {}x{}, {} configuration(s), spp {:?}, {} run(s) each",
        scene.source,
        base.width,
        base.height,
        configs.len(),
        args.spp,
        args.runs
    );
    let points = converge::measure(&scene, &reference, &configs, &args.spp, args.runs, &base, |p, c| {
        eprintln!(
            "  {:<16} spp {:>6} run {}: {:>8.3} s, {:.3} M samples/s, relMSE {:.4e}",
            c.label(),
            p.spp,
            p.run,
            p.seconds,
            p.samples_per_s / 1e6,
            p.rel_mse("beauty")
        );
    })?;
    converge::write_csv(&args.output, &points, &configs)?;
    out!("{:<16} {:>12} {:>16} {:>14}", "config", "slope", "s to relMSE 1e-3", "M samples/s");
    for (ci, c) in configs.iter().enumerate() {
        let m = converge::means(&points, ci, "beauty");
        let fit = converge::log_log_fit(&m.iter().map(|&(_, t, e, _)| (t, e)).collect::<Vec<_>>());
        let rate = m.iter().map(|x| x.3).sum::<f64>() / m.len() as f64;
        out!("{:<16} {:>12.3} {:>16.3} {:>14.3}", c.label(), fit.0, converge::time_to(1e-3, fit), rate / 1e6);
    }
    if let Some(png) = &args.plot {
        converge::plot(png, &points, &configs, &format!("radiant converge: {}", scene.source))?;
    }
    eprintln!(
        "wrote {}{}",
        args.output.display(),
        args.plot.as_ref().map_or(String::new(), |p| format!(", {}", p.display()))
    );
    Ok(())
}

pub fn merge(args: MergeArgs) -> Result<()> {
    let parts = args
        .parts
        .iter()
        .map(|p| image_io::read_part(p, LAYERS).map_err(|e| InputError(format!("{e:#}"))))
        .collect::<Result<Vec<_>, _>>()?;
    let m = radiant::film::merge::merge(parts).map_err(|e| InputError(e.0))?;
    let (start, end) = m.range;
    let mut meta: image_io::Metadata =
        m.header.iter().filter_map(|(k, v)| Some((k.strip_prefix("radiant:")?.to_string(), v.clone()))).collect();
    meta.insert("spp".into(), m.film.spp.to_string());
    meta.insert("samples".into(), format!("{start}..{end}"));
    meta.insert("window".into(), m.film.window.to_string());
    meta.insert("discarded_samples".into(), m.film.discarded.to_string());
    image_io::write_exr(&args.output, &m.film, &meta, true)?;
    let png = args.png.unwrap_or_else(|| args.output.with_extension("png"));
    image_io::write_png(&png, &m.film)?;
    eprintln!(
        "merged {} parts ({} windows), samples {start}..{end}, pixels {}: {}, {}",
        args.parts.len(),
        m.windows,
        m.film.window,
        args.output.display(),
        png.display()
    );
    Ok(())
}

fn load_rrf_scene(path: Option<&Path>) -> Result<Scene> {
    let scene = match path {
        None => Scene::from_toml_in(RRF_DEFAULT_TOML, "built-in point-lit Cornell box", Path::new("."))?,
        Some(p) => load_scene(Some(p))?,
    };
    rrf::check_scene(&scene).map_err(|m| InputError(format!("{}: {m}", scene.source)))?;
    Ok(scene)
}

/// The default scene of `rrf`: the Cornell box with a point light.
const RRF_DEFAULT_TOML: &str = include_str!("../scenes/cornell_point.toml");

pub fn rrf(cmd: RrfCommand) -> Result<()> {
    match cmd {
        RrfCommand::Train(a) => rrf_train(a),
        RrfCommand::Render(a) => rrf_render(a),
    }
}

fn rrf_train(args: RrfTrainArgs) -> Result<()> {
    let scene = load_rrf_scene(args.scene.as_deref())?;
    if !(args.target > 0.0 && args.target < 1.0) {
        return Err(InputError(format!("--target {} must lie between 0 and 1", args.target)).into());
    }
    let cfg = rrf::TrainConfig {
        lights: args.lights.or(scene.rrf_lights).unwrap_or(64) as usize,
        points: args.points as usize,
        paths: args.paths,
        target: args.target,
        max_depth: args.max_split_depth,
        seed: args.seed,
        ..rrf::TrainConfig::default()
    };
    check_folder(&args.output)?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(args.threads).build()?;
    let (accel, _) = accel::build(&scene, &BuildOptions::new(args.backend.unwrap_or_else(Backend::default_available)))?;
    let draw =
        || if std::io::stderr().is_terminal() { ProgressDrawTarget::stderr() } else { ProgressDrawTarget::hidden() };
    let style =
        ProgressStyle::with_template("{msg:10} {bar:30} {pos}/{len} {elapsed} elapsed, {eta} left").expect("valid");
    eprintln!(
        "rrf train: {}: {} light positions × {} points × {} paths, target {:.1}%",
        scene.source,
        cfg.lights,
        cfg.points,
        cfg.paths,
        cfg.target * 100.0
    );
    let bar = ProgressBar::with_draw_target(Some(cfg.lights as u64), draw()).with_style(style.clone());
    bar.set_message("sampling");
    let trees = ProgressBar::with_draw_target(None, draw()).with_style(style);
    trees.set_message("training");
    let model = pool
        .install(|| {
            rrf::fit(&scene, accel.as_ref(), &cfg, &|| bar.inc(1), &|_| {
                bar.finish_and_clear();
                trees.inc(1)
            })
        })
        .map_err(|m| InputError(format!("{}: {m}", scene.source)))?;
    trees.finish_and_clear();
    let st = &model.training;
    eprintln!(
        "  {} samples in {:.1} s; their noise is {:.2}% of the signal (RMS)",
        st.samples,
        st.sampling_seconds,
        100.0 * st.noise_to_signal.sqrt()
    );
    for t in &model.trees {
        for n in &t.nodes {
            if let rrf::Node::Leaf(leaf) = n {
                let size = leaf.net.as_ref().map_or("zero".to_string(), |n| {
                    n.sizes.iter().map(|s| s.to_string()).collect::<Vec<_>>().join("-")
                });
                eprintln!(
                    "  {:<22} {:>6} samples  net {:<10} error {:>5.1}% (with noise {:.1}%){}",
                    t.object,
                    leaf.samples,
                    size,
                    leaf.rel_error * 100.0,
                    leaf.rel_error_raw * 100.0,
                    if leaf.rel_error > cfg.target { "  (target missed)" } else { "" }
                );
            }
        }
    }
    let json = serde_json::to_vec(&model)?;
    image_io::write_atomically(&args.output, &json)?;
    eprintln!(
        "trained {} networks ({} weights, {:.1} KB) in {:.1} s sampling + {:.1} s training: {}",
        model.networks(),
        model.weights(),
        json.len() as f64 / 1e3,
        st.sampling_seconds,
        st.training_seconds,
        args.output.display()
    );
    Ok(())
}

pub fn read_model(path: &Path) -> Result<rrf::Model> {
    let bytes = std::fs::read(path).map_err(|e| InputError(format!("{}: cannot read: {e}", path.display())))?;
    serde_json::from_slice(&bytes)
        .map_err(|e| InputError(format!("{}: not a radiant rrf model: {e}", path.display())).into())
}

fn rrf_render(args: RrfRenderArgs) -> Result<()> {
    let scene = move_light(load_rrf_scene(args.scene.as_deref())?, Some(args.light))?;
    let model = read_model(&args.model)?;
    model.check(&scene).map_err(|m| InputError(format!("{}: {m}", args.model.display())))?;
    let (lo, hi) = (Vec3A::from(model.light_min), Vec3A::from(model.light_max));
    if args.light.cmplt(lo).any() || args.light.cmpgt(hi).any() {
        eprintln!(
            "warning: the light {} is outside the box the model was trained in ({lo} to {hi}): expect large errors",
            args.light
        );
    }
    let s = scene.settings;
    let (width, height) = args.resolution.unwrap_or((s.width, s.height));
    let opts = RenderOptions {
        width,
        height,
        spp: args.spp,
        seed: args.seed,
        threads: args.threads,
        progress: std::io::stderr().is_terminal(),
        ..RenderOptions::default()
    };
    render::check_limits(&opts).map_err(|m| InputError(format!("--resolution {m}")))?;
    let (exr, png) = output_paths(args.output, args.png, &format!("{}_rrf", scene_stem(args.scene.as_deref())))?;
    let (accel, _) = accel::build(&scene, &BuildOptions::new(args.backend.unwrap_or_else(Backend::default_available)))?;
    let t0 = Instant::now();
    let film = rrf::render(&scene, accel.as_ref(), &model, &opts)?;
    let secs = t0.elapsed().as_secs_f64();
    let mut meta = image_io::Metadata::new();
    meta.insert("renderer".into(), "rrf".into());
    meta.insert("model".into(), args.model.display().to_string());
    meta.insert("light".into(), format!("{},{},{}", args.light.x, args.light.y, args.light.z));
    meta.insert("spp".into(), film.spp.to_string());
    meta.insert("seconds".into(), format!("{secs:.6}"));
    meta.insert("scene".into(), scene.source.clone());
    image_io::write_exr(&exr, &film, &meta, false)?;
    image_io::write_png(&png, &film)?;
    eprintln!(
        "rrf rendered {} at {width}x{height}, {} spp in {secs:.3} s ({} networks): {}, {}",
        scene.source,
        film.spp,
        model.networks(),
        exr.display(),
        png.display()
    );
    Ok(())
}

/// Exit code for an error: 2 for bad input, 1 for failures while working.
pub fn exit_code(e: &anyhow::Error) -> i32 {
    if e.chain().any(|c| c.is::<Interrupted>()) {
        130
    } else if e.chain().any(|c| c.is::<SceneError>() || c.is::<InputError>() || c.is::<CheckpointError>()) {
        2
    } else {
        1
    }
}
