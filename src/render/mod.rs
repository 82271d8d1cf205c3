//! The tile scheduler: rayon over 16×16 tiles, in blocks of `BLOCK` samples per pixel (a
//! parallel pass takes one block, or several on images of few tiles). Each (tile, block) draws
//! from its own MT19937 stream seeded from (image seed, tile, block), and the film adds the
//! blocks in order, so the image is bit-identical for any thread count.

use crate::accel::Intersector;
use crate::camera::{Camera, CameraDesc};
use crate::film::{Film, TileSums, Window};
use crate::geometry::{Hit, Ray};
use crate::integrator::Layers;
use crate::integrator::{Estimator, Integrator, PathTracer};
use crate::light::Lights;
use crate::rng::Rng;
use crate::sampler::{self, Lanes, PixelSeeds, Sampler, SamplerKind, Sobol};
use crate::scene::Scene;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;

pub mod job;

pub const TILE: u32 = 16;
/// Samples per pixel in one block: the unit of the random streams, of checkpoints and of
/// time limits.
pub const BLOCK: u32 = 16;
/// The most sample blocks one parallel pass traces (on images of few tiles).
const MAX_GROUP: usize = 16;

#[derive(Clone, Copy, Debug)]
pub struct RenderOptions {
    pub width: u32,
    pub height: u32,
    /// Samples per pixel to render: sample indices `first_sample .. first_sample + spp`.
    pub spp: u32,
    /// The first sample index (a part of a render split across machines starts past 0).
    pub first_sample: u32,
    pub seed: u64,
    pub max_depth: u32,
    /// Worker threads; 0 = one per core.
    pub threads: usize,
    /// Show a progress bar on stderr (hidden anyway when stderr is not a terminal).
    pub progress: bool,
    /// Which numbers the samples draw: stratified (Sobol) or independent.
    pub sampler: SamplerKind,
    /// How the direct light at each vertex is estimated.
    pub estimator: Estimator,
    /// Russian roulette from this many scattering events on; `None` turns it off (then
    /// `max_depth` must bound the paths).
    pub rr_depth: Option<u32>,
    /// Bounces also aim at point lights' mirror images in glossy quads.
    pub mirror_sampling: bool,
    /// Stop after the first pass of sample blocks that ends past this many seconds (`spp` is
    /// then the most it renders; a pass is one block, or a few on images of few tiles). Whole
    /// blocks only, so the image equals `--spp` at the same count.
    pub time_limit: Option<f64>,
    /// Render only this window of the image (a crop, or a part of a render split by region).
    pub crop: Option<Window>,
    /// How paths are scheduled: one at a time, or a tile's paths stage by stage.
    pub integrator: Integrator,
}

impl RenderOptions {
    /// The pixels this render covers: the crop window, else the whole image.
    pub fn window(&self) -> Window {
        self.crop.unwrap_or(Window::full(self.width, self.height))
    }
}

/// Bytes of film per pixel: 3 layers × RGB as i128 sums.
pub const FILM_BYTES_PER_PIXEL: u64 = (crate::film::CHANNELS * std::mem::size_of::<i128>()) as u64;

/// Refuses requests that cannot be served before anything is allocated: a film larger than
/// half the available memory.
pub fn check_limits(opts: &RenderOptions) -> Result<(), String> {
    let pixels = opts.window().area();
    let need = pixels.saturating_mul(FILM_BYTES_PER_PIXEL);
    let avail = crate::system::available_memory();
    if need > avail / 2 {
        let gb = |b: u64| b as f64 / 1e9;
        return Err(format!(
            "{}x{} needs {:.1} GB for the film ({FILM_BYTES_PER_PIXEL} bytes a pixel: three layers of RGB as exact 128-bit sums), more than half of the {:.1} GB this machine has available",
            opts.width,
            opts.height,
            gb(need),
            gb(avail)
        ));
    }
    Ok(())
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            width: 512,
            height: 512,
            spp: 64,
            first_sample: 0,
            seed: 0,
            max_depth: 0,
            threads: 0,
            progress: false,
            sampler: SamplerKind::Sobol,
            estimator: Estimator::Mis,
            rr_depth: Some(5),
            mirror_sampling: true,
            time_limit: None,
            crop: None,
            integrator: Integrator::default(),
        }
    }
}

pub fn render(scene: &Scene, accel: &dyn Intersector, opts: &RenderOptions) -> anyhow::Result<Film> {
    render_from(
        scene,
        accel,
        opts,
        Film::cropped(opts.width, opts.height, opts.window(), crate::integrator::LAYERS),
        |_| true,
    )
}

/// Renders `opts`'s samples on top of `film` (empty, or a checkpoint's samples), calling
/// `after_block` with the film after every whole block; returning false stops the render
/// there (an interrupt). Checkpoints and interrupts only ever see whole blocks.
pub fn render_from(
    scene: &Scene,
    accel: &dyn Intersector,
    opts: &RenderOptions,
    film: Film,
    after_block: impl FnMut(&Film) -> bool + Send,
) -> anyhow::Result<Film> {
    anyhow::ensure!(
        opts.rr_depth.is_some() || opts.max_depth > 0,
        "without Russian roulette paths need a bound: give --max-depth D > 0"
    );
    let lights = Lights::new(scene);
    let mut tracer = PathTracer::new(scene, opts.max_depth);
    tracer.estimator = opts.estimator;
    tracer.rr_depth = opts.rr_depth;
    tracer.mirror_sampling = opts.mirror_sampling;
    match opts.integrator {
        Integrator::Scalar => {
            let shade = per_sample(|ray, hit, rng: &mut Sampler| tracer.li(scene, &lights, accel, ray, hit, rng));
            render_shaded(&scene.camera, accel, opts, film, after_block, &shade)
        }
        Integrator::Wavefront => {
            let shade = |rays: &[Ray], hits: &[Option<Hit>], rng: &mut Lanes, out: &mut [Layers]| {
                tracer.li_batch(scene, &lights, accel, rays, hits, rng, out)
            };
            render_shaded(&scene.camera, accel, opts, film, after_block, &shade)
        }
    }
}

/// Samples per second as a person reads them: "3.18 M samples/s".
pub fn rate_text(per_sec: f64) -> String {
    match per_sec {
        r if !r.is_finite() || r <= 0.0 => "- samples/s".into(),
        r if r >= 1e6 => format!("{:.2} M samples/s", r / 1e6),
        // As the closing line prints it: "0.553 M samples/s".
        r if r >= 1e3 => format!("{:.3} M samples/s", r / 1e6),
        r => format!("{r:.0} samples/s"),
    }
}

/// What the samples of a batch are worth (one sample index over a tile's pixels): the layers
/// of radiance along each camera ray, given its closest hit, drawing each lane's numbers from
/// `rng` (the path tracer, scalar or wavefront, or the radiance regression renderer).
pub type Shader<'a> = dyn Fn(&[Ray], &[Option<Hit>], &mut Lanes, &mut [Layers]) + Sync + 'a;

/// A batch shader from one that shades a sample at a time, lane after lane.
pub fn per_sample<'a>(
    f: impl Fn(Ray, Option<Hit>, &mut Sampler) -> Layers + Sync + 'a,
) -> impl Fn(&[Ray], &[Option<Hit>], &mut Lanes, &mut [Layers]) + Sync + 'a {
    move |rays, hits, rng, out| {
        for (i, (r, h)) in rays.iter().zip(hits).enumerate() {
            out[i] = rng.with(i, |s| f(*r, *h, s));
        }
    }
}

/// The scheduler itself: tiles × sample blocks, camera rays traced row by row, `shade` per
/// sample. Everything in `render_from` but what a sample computes.
pub fn render_shaded(
    camera: &CameraDesc,
    accel: &dyn Intersector,
    opts: &RenderOptions,
    mut film: Film,
    mut after_block: impl FnMut(&Film) -> bool + Send,
    shade: &Shader,
) -> anyhow::Result<Film> {
    anyhow::ensure!((film.width, film.height) == (opts.width, opts.height), "the film is not the image's size");
    let window = opts.window();
    anyhow::ensure!(
        window.x0 < window.x1 && window.y0 < window.y1 && window.x1 <= opts.width && window.y1 <= opts.height,
        "the crop window {window} is empty or leaves the {}x{} image",
        opts.width,
        opts.height
    );
    anyhow::ensure!(film.window == window, "the film holds window {}, the render {window}", film.window);
    check_limits(opts).map_err(anyhow::Error::msg)?;
    let start = std::time::Instant::now();
    // FTZ/DAZ on every rendering thread, as Embree recommends (and for the BVH too, so both
    // backends shade with the same arithmetic).
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads)
        .start_handler(|_| crate::accel::embree::enable_ftz_daz())
        .build()?;
    let camera = Camera::new(camera, opts.width, opts.height);
    // A tile's stream is numbered by its place in the whole image, and a crop traces every tile
    // it touches in full, so each pixel of a crop gets the bits it gets in the whole image.
    let tiles: Vec<(u32, u32, u32)> = (0..opts.height.div_ceil(TILE))
        .flat_map(|ty| (0..opts.width.div_ceil(TILE)).map(move |tx| (tx * TILE, ty * TILE)))
        .enumerate()
        .map(|(i, (x, y))| (i as u32, x, y))
        .filter(|&(_, x, y)| window.overlaps(&Window { x0: x, y0: y, x1: x + TILE, y1: y + TILE }))
        .collect();
    let total = window.area() * opts.spp as u64;
    let bar = if opts.progress {
        // A time-limited render does not know its sample count in advance.
        let len = if opts.time_limit.is_some() { None } else { Some(total) };
        ProgressBar::with_draw_target(len, ProgressDrawTarget::stderr())
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {percent:>3}% {human_pos}/{human_len} samples, {rate}, {elapsed} elapsed, {eta} left",
        )
        .expect("valid template")
        // indicatif's {per_sec} prints e.g. "3,178,966.253/s": a rate reads as 3.18 M samples/s.
        .with_key("rate", |s: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
            let _ = write!(w, "{}", rate_text(s.per_sec()));
        }),
    );

    // Independent: sample s of every pixel lives in block s / BLOCK, whose stream is drawn
    // sample by sample (all rows of the tile for sample 0, then sample 1, ...), so the random
    // numbers of a sample do not depend on how many samples of its block are rendered; a range
    // that starts inside a block replays the block's earlier samples and keeps only its own.
    // Sobol: a sample's numbers depend on its pixel and index alone, so nothing is replayed.
    let (first, end) = (opts.first_sample as u64, opts.first_sample as u64 + opts.spp as u64);
    let replay = opts.sampler == SamplerKind::Independent;
    // A block's tiles run in parallel, then the film adds them in order. Where an image has
    // fewer than 8 tiles a thread, several blocks share one parallel pass, so threads do not
    // idle at the end of every block waiting for its last tile; the film still adds them
    // block by block, tile by tile, so the bits do not change.
    let blocks: Vec<u64> = (first / BLOCK as u64..end.div_ceil(BLOCK as u64)).collect();
    let group = (8 * pool.current_num_threads()).div_ceil(tiles.len().max(1)).clamp(1, MAX_GROUP);
    // Tile `(ti, x0, y0)`'s sums for block `block`: its samples lo..hi (of the block's BLOCK).
    let range = |block: u64| {
        let b0 = block * BLOCK as u64;
        ((first.max(b0) - b0) as u32, (end.min(b0 + BLOCK as u64) - b0) as u32)
    };
    let trace_tile = |block: u64, (ti, x0, y0): (u32, u32, u32)| -> TileSums {
        let b0 = block * BLOCK as u64;
        let (lo, hi) = range(block);
        let (w, h) = (TILE.min(opts.width - x0), TILE.min(opts.height - y0));
        let mut sums = TileSums::new(x0, y0, w, h);
        let mut stream = Rng::for_stream(opts.seed, ti, block as u32);
        // A Sobol pixel's scrambles, hashed once per tile and block (a block never
        // straddles a 2^16-sample run: BLOCK divides it).
        let seeds: Vec<PixelSeeds> = match opts.sampler {
            SamplerKind::Sobol => {
                (0..w * h).map(|i| PixelSeeds::new(opts.seed, x0 + i % w, y0 + i / w, b0 / sampler::SEQUENCE)).collect()
            }
            SamplerKind::Independent => Vec::new(),
        };
        let n = (w * h) as usize;
        let mut rays = Vec::with_capacity(n);
        let mut hits = vec![None; n];
        let mut layers = vec![[crate::Color::ZERO; 3]; n];
        // One batch per sample index: the tile's camera rays, traced row by row
        // (Embree traces a row as coherent packets), then shaded together.
        for s in if replay { 0 } else { lo }..hi {
            let index = b0 + s as u64;
            let mut lanes = match opts.sampler {
                SamplerKind::Sobol => Lanes::Sobol(seeds.iter().map(|p| Sobol::new(p, index)).collect()),
                SamplerKind::Independent => Lanes::Independent(&mut stream),
            };
            rays.clear();
            for i in 0..n {
                let (jx, jy) = lanes.with(i, |r| r.pixel());
                let (x, y) = (i as u32 % w, i as u32 / w);
                rays.push(camera.ray((x0 + x) as f32 + jx, (y0 + y) as f32 + jy));
            }
            for (r, h) in rays.chunks(w as usize).zip(hits.chunks_mut(w as usize)) {
                accel.intersect_coherent(r, h);
            }
            shade(&rays, &hits, &mut lanes, &mut layers);
            if s >= lo {
                for (i, l) in layers.iter().enumerate() {
                    sums.add(i, l);
                }
            }
        }
        let tile = Window { x0, y0, x1: x0 + w, y1: y0 + h };
        bar.inc(tile.intersect(&window).area() * (hi - lo) as u64);
        sums
    };
    pool.install(|| {
        let mut done = 0;
        'passes: while done < blocks.len() {
            if done > 0 && opts.time_limit.is_some_and(|t| start.elapsed().as_secs_f64() >= t) {
                break;
            }
            let pass = &blocks[done..(done + group).min(blocks.len())];
            let work: Vec<(u64, (u32, u32, u32))> =
                pass.iter().flat_map(|&b| tiles.iter().map(move |&t| (b, t))).collect();
            let parts: Vec<TileSums> = work.par_iter().map(|&(b, t)| trace_tile(b, t)).collect();
            for (&block, sums) in pass.iter().zip(parts.chunks(tiles.len().max(1))) {
                for p in sums {
                    film.merge(p);
                }
                let (lo, hi) = range(block);
                film.spp += hi - lo;
                if !after_block(&film) {
                    break 'passes;
                }
            }
            done += pass.len();
        }
    });
    bar.finish_and_clear();
    Ok(film)
}

#[cfg(test)]
mod tests {
    #[test]
    fn rates_read_in_millions_or_ones() {
        assert_eq!(super::rate_text(3_178_966.253), "3.18 M samples/s");
        assert_eq!(super::rate_text(548_912.0), "0.549 M samples/s");
        assert_eq!(super::rate_text(12.4), "12 samples/s");
        assert_eq!(super::rate_text(f64::NAN), "- samples/s");
    }
}
