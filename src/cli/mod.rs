//! The `radiant` command line: the commands, one file each with its arguments, and what they
//! share (argument parsers, scene loading, output paths, exit codes). Commands parse, call the
//! library and print; the rules they apply live in the library.

use anyhow::Result;
use clap::{Parser, Subcommand};
use glam::Vec3A;
use radiant::film::Window;
use radiant::render::job::CheckpointError;
use radiant::scene::frames::{frame_path, read_frames, Frame};
use radiant::scene::{Scene, SceneError};
use std::path::{Path, PathBuf};

/// println! that returns the error instead of panicking (a closed pipe: `radiant info | head`).
macro_rules! out {
    ($($t:tt)*) => {
        writeln!(std::io::stdout(), $($t)*)?
    };
}

mod compare;
mod converge;
mod info;
mod merge;
mod render;
mod rrf;

pub use compare::CompareArgs;
pub use converge::ConvergeArgs;
pub use info::InfoArgs;
pub use merge::MergeArgs;
pub use render::RenderArgs;
pub use rrf::RrfCommand;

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

/// The most worker threads a command takes: as many as Blender allows, past any machine's
/// cores; a mistyped count (100000) would otherwise spawn that many threads before rendering.
const MOST_THREADS: usize = 1024;

fn parse_threads(s: &str) -> Result<usize, String> {
    let n: u64 = s.trim().parse().map_err(|_| format!("'{s}' is not a whole number of threads"))?;
    if n > MOST_THREADS as u64 {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        return Err(format!(
            "{n} exceeds the limit of {MOST_THREADS} threads (this machine has {cores} cores; 0 takes one per core)"
        ));
    }
    Ok(n as usize)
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
        _ if s == "auto" => Ok(radiant::accel::embree::AUTO_PACKET),
        _ => Err(format!("'{s}' is not a packet width: auto, 1, 4, 8 or 16")),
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

/// What a command renders: the scene as given, or one frame per row of a `--frames` file (the
/// camera, and the light where the file says), each to its numbered outputs.
pub struct Frames {
    rows: Option<(String, Vec<Frame>)>,
    exr: PathBuf,
    png: PathBuf,
}

/// One frame of `Frames`.
pub struct FrameRef<'a> {
    index: usize,
    row: Option<&'a Frame>,
    of: &'a Frames,
}

impl Frames {
    pub fn new(scene: &Scene, file: Option<&Path>, exr: &Path, png: &Path) -> Result<Frames> {
        let rows = match file {
            None => None,
            Some(f) => {
                let rows = read_frames(f, scene.camera.up)?;
                if let Some(r) = rows.iter().find(|r| r.light.is_some()) {
                    if scene.point_lights.len() != 1 {
                        return Err(InputError(format!(
                            "{}: line {}: moves the point light, but {} has {} point lights (it needs one)",
                            f.display(),
                            r.line,
                            scene.source,
                            scene.point_lights.len()
                        ))
                        .into());
                    }
                }
                Some((f.display().to_string(), rows))
            }
        };
        Ok(Frames { rows, exr: exr.to_path_buf(), png: png.to_path_buf() })
    }

    pub fn iter(&self) -> impl Iterator<Item = FrameRef<'_>> {
        let rows: Vec<Option<&Frame>> = match &self.rows {
            None => vec![None],
            Some((_, r)) => r.iter().map(Some).collect(),
        };
        rows.into_iter().enumerate().map(move |(index, row)| FrameRef { index, row, of: self })
    }

    /// After the frames: their times (a walkthrough's frame rate is what a user asked for).
    pub fn summary(&self, seconds: &[f64]) {
        if self.rows.is_none() || seconds.is_empty() {
            return;
        }
        let mut t = seconds.to_vec();
        t.sort_by(f64::total_cmp);
        eprintln!(
            "{} frames in {:.2} s: {:.3} s per frame (median; fastest {:.3}, slowest {:.3})",
            t.len(),
            t.iter().sum::<f64>(),
            t[t.len() / 2],
            t[0],
            t[t.len() - 1]
        );
    }
}

impl FrameRef<'_> {
    /// The scene of this frame.
    pub fn apply<'s>(&self, scene: &'s Scene) -> std::borrow::Cow<'s, Scene> {
        match self.row {
            None => std::borrow::Cow::Borrowed(scene),
            Some(r) => std::borrow::Cow::Owned(r.apply(scene)),
        }
    }
    pub fn exr(&self) -> PathBuf {
        self.numbered(&self.of.exr)
    }
    pub fn png(&self) -> PathBuf {
        self.numbered(&self.of.png)
    }
    fn numbered(&self, p: &Path) -> PathBuf {
        if self.row.is_some() {
            frame_path(p, self.index)
        } else {
            p.to_path_buf()
        }
    }
    /// "frame 3 of 10 (walk.csv line 5): " for messages, or nothing for a single image.
    pub fn label(&self) -> String {
        match (self.row, &self.of.rows) {
            (Some(r), Some((file, rows))) => {
                format!("frame {} of {} ({file} line {}): ", self.index, rows.len(), r.line)
            }
            _ => String::new(),
        }
    }
}

/// Runs one command.
pub fn run(command: Command) -> Result<()> {
    match command {
        Command::Render(a) => render::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Info(a) => info::run(a),
        Command::Converge(a) => converge::run(a),
        Command::Merge(a) => merge::run(a),
        Command::Rrf(c) => rrf::run(c),
    }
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
