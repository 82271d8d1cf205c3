//! `radiant rrf train|render`: radiance regression functions.

use super::{
    check_folder, load_scene, move_light, output_paths, parse_point, parse_resolution, parse_spp, parse_threads,
    scene_stem, Frames, InputError,
};
use anyhow::Result;
use clap::{Args, Subcommand};
use glam::Vec3A;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use radiant::accel::{self, Backend, BuildOptions};
use radiant::image_io;
use radiant::render::{self, RenderOptions};
use radiant::rrf;
use radiant::scene::Scene;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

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
    /// Deepest kd-tree split per object (at most 30: each split halves a leaf's samples, and
    /// no training set holds 2^30 points of one object).
    #[arg(long, value_name = "D", default_value_t = 6, value_parser = clap::value_parser!(u32).range(0..=30))]
    pub max_split_depth: u32,
    /// Seed of the light positions, points, paths and initial weights.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// Worker threads (at most 1024); 0 = one per core.
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = parse_threads)]
    pub threads: usize,
    /// Ray intersection backend [default: render's default for the scene].
    #[arg(long, value_enum)]
    pub backend: Option<Backend>,
    /// Train through the scene's camera alone, ignoring its `[rrf]` camera region: a model for
    /// a moving light seen from one viewpoint (more accurate there for the same samples).
    #[arg(long)]
    pub fixed_camera: bool,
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
    /// Where the point light is [default: where the scene puts it].
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_point)]
    pub light: Option<Vec3A>,
    /// A walkthrough: one frame per row of FILE.csv (eye, target and optionally the light;
    /// README, "Walkthroughs"), written as OUT_0000.exr, OUT_0001.exr, ...
    #[arg(long, value_name = "FILE.csv", conflicts_with = "light")]
    pub frames: Option<PathBuf>,
    /// Samples per pixel (camera rays; each costs one shadow ray and one network).
    #[arg(long, value_name = "N", default_value_t = 4, value_parser = parse_spp)]
    pub spp: u32,
    #[arg(long, value_name = "WxH", value_parser = parse_resolution)]
    pub resolution: Option<(u32, u32)>,
    #[arg(long, value_name = "S", default_value_t = 0)]
    pub seed: u64,
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = parse_threads)]
    pub threads: usize,
    /// Ray intersection backend [default: render's default for the scene].
    #[arg(long, value_enum)]
    pub backend: Option<Backend>,
    /// Output EXR [default: <scene name>_rrf.exr].
    #[arg(short = 'o', long = "output", value_name = "OUT.exr")]
    pub output: Option<PathBuf>,
    #[arg(long, value_name = "OUT.png")]
    pub png: Option<PathBuf>,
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
const RRF_DEFAULT_TOML: &str = include_str!("../../scenes/cornell_point.toml");

pub fn run(cmd: RrfCommand) -> Result<()> {
    match cmd {
        RrfCommand::Train(a) => rrf_train(a),
        RrfCommand::Render(a) => rrf_render(a),
    }
}

fn rrf_train(args: RrfTrainArgs) -> Result<()> {
    let mut scene = load_rrf_scene(args.scene.as_deref())?;
    if args.fixed_camera {
        scene.camera_region = None;
    }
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
    let (accel, _) =
        accel::build(&scene, &BuildOptions::new(args.backend.unwrap_or_else(|| Backend::default_for(&scene))))?;
    let draw =
        || if std::io::stderr().is_terminal() { ProgressDrawTarget::stderr() } else { ProgressDrawTarget::hidden() };
    let style =
        ProgressStyle::with_template("{msg:10} {bar:30} {pos}/{len} {elapsed} elapsed, {eta} left").expect("valid");
    eprintln!(
        "rrf train: {}: {} light positions × {} points × {} paths, target {:.1}%, {}",
        scene.source,
        cfg.lights,
        cfg.points,
        cfg.paths,
        cfg.target * 100.0,
        if scene.camera_region.is_some() { "a camera per light position in the region" } else { "the scene's camera" }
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

fn read_model(path: &Path) -> Result<rrf::Model> {
    let bytes = std::fs::read(path).map_err(|e| InputError(format!("{}: cannot read: {e}", path.display())))?;
    serde_json::from_slice(&bytes)
        .map_err(|e| InputError(format!("{}: not a radiant rrf model: {e}", path.display())).into())
}

fn rrf_render(args: RrfRenderArgs) -> Result<()> {
    let scene = move_light(load_rrf_scene(args.scene.as_deref())?, args.light)?;
    let model = read_model(&args.model)?;
    model.check(&scene).map_err(|m| InputError(format!("{}: {m}", args.model.display())))?;
    let s = scene.settings;
    let (width, height) = args.resolution.unwrap_or((s.width, s.height));
    let opts = RenderOptions {
        width,
        height,
        spp: args.spp,
        seed: args.seed,
        threads: args.threads,
        progress: std::io::stderr().is_terminal() && args.frames.is_none(),
        ..RenderOptions::default()
    };
    render::check_limits(&opts).map_err(|m| InputError(format!("--resolution {m}")))?;
    let (exr, png) = output_paths(args.output, args.png, &format!("{}_rrf", scene_stem(args.scene.as_deref())))?;
    let frames = Frames::new(&scene, args.frames.as_deref(), &exr, &png)?;
    let (accel, _) =
        accel::build(&scene, &BuildOptions::new(args.backend.unwrap_or_else(|| Backend::default_for(&scene))))?;
    let (lo, hi) = (Vec3A::from(model.light_min), Vec3A::from(model.light_max));
    let mut times = Vec::new();
    for f in frames.iter() {
        let (scene, exr, png) = (f.apply(&scene), f.exr(), f.png());
        let light = scene.point_lights[0].position;
        if light.cmplt(lo).any() || light.cmpgt(hi).any() {
            eprintln!(
                "warning: {}the light {light} is outside the box the model was trained in ({lo} to {hi}): expect large errors",
                f.label()
            );
        }
        if let Some(w) = model.camera_warning(&scene.camera) {
            eprintln!("warning: {}{w}", f.label());
        }
        let t0 = Instant::now();
        // Checked above: a frame moves only the camera and the light, which the check ignores.
        let film = rrf::render_checked(&scene, accel.as_ref(), &model, &opts)?;
        let secs = t0.elapsed().as_secs_f64();
        let mut meta = image_io::Metadata::new();
        meta.insert("renderer".into(), "rrf".into());
        meta.insert("model".into(), args.model.display().to_string());
        meta.insert("light".into(), format!("{},{},{}", light.x, light.y, light.z));
        let (e, t) = (scene.camera.position, scene.camera.look_at);
        meta.insert("camera".into(), format!("{},{},{},{},{},{}", e.x, e.y, e.z, t.x, t.y, t.z));
        meta.insert("spp".into(), film.spp.to_string());
        meta.insert("seconds".into(), format!("{secs:.6}"));
        meta.insert("scene".into(), scene.source.clone());
        image_io::write_exr(&exr, &film, &meta, false)?;
        image_io::write_png(&png, &film)?;
        eprintln!(
            "{}rrf rendered {} at {width}x{height}, {} spp in {secs:.3} s ({} networks): {}, {}",
            f.label(),
            scene.source,
            film.spp,
            model.networks(),
            exr.display(),
            png.display()
        );
        times.push(secs);
    }
    frames.summary(&times);
    Ok(())
}
