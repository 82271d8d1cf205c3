//! `radiant converge`: error against time. Renders a scene at a list of sample counts, for
//! each configuration (backend × estimator) and several independent seeds, and measures wall
//! time and the error of every layer against a reference image. Monte Carlo error falls as
//! relMSE ∝ 1/time; a log-log slope flatter than −1 means bias.

use crate::accel::{self, Backend, BuildOptions};
use crate::image_io::{compare, ExrImage, LayerDiff};
use crate::integrator::Estimator;
use crate::render::{render, RenderOptions};
use crate::sampler::SamplerKind;
use crate::scene::Scene;
use anyhow::{Context, Result};
use std::io::Write;
use std::path::Path;
use std::time::Instant;

#[derive(Clone, Debug)]
pub struct Config {
    pub backend: Backend,
    pub estimator: Estimator,
    pub sampler: SamplerKind,
    /// Embree's packet width for camera rays (1 = single rays); the BVH ignores it.
    pub packet: usize,
    /// Adaptive sampling (`render --adaptive`): the sample count is then each image's mean.
    pub adaptive: bool,
}

impl Config {
    pub fn label(&self) -> String {
        let packet = if self.backend == Backend::Embree { format!("/x{}", self.packet_name()) } else { String::new() };
        let adaptive = if self.adaptive { "/adaptive" } else { "" };
        format!("{:?}/{:?}/{}{packet}{adaptive}", self.backend, self.estimator, self.sampler.name()).to_lowercase()
    }

    /// The packet width as `--packet` spells it.
    pub fn packet_name(&self) -> String {
        match self.packet {
            crate::accel::embree::AUTO_PACKET => "auto".into(),
            w => w.to_string(),
        }
    }
}

/// One render: its configuration, sample count, run (seed), time and errors per layer.
#[derive(Clone, Debug)]
pub struct Point {
    pub config: usize,
    pub spp: u32,
    pub run: u32,
    pub seconds: f64,
    pub samples_per_s: f64,
    pub layers: Vec<LayerDiff>,
    /// An adaptive render's own prediction of its beauty's relMSE (`Film::estimated_relmse`).
    pub estimated_relmse: Option<f64>,
}

impl Point {
    pub fn rel_mse(&self, layer: &str) -> f64 {
        self.layers.iter().find(|l| l.layer == layer).map_or(f64::NAN, |l| l.rel_mse)
    }
}

/// Seeds of the measured runs start here, far from the seeds references are usually made with.
pub const RUN_SEED: u64 = 1_000_000;

/// Renders every (config, spp, run); `base` gives the image size, threads and depth.
pub fn measure(
    scene: &Scene,
    reference: &ExrImage,
    configs: &[Config],
    spps: &[u32],
    runs: u32,
    base: &RenderOptions,
    mut progress: impl FnMut(&Point, &Config),
) -> Result<Vec<Point>> {
    let mut points = Vec::new();
    for (ci, c) in configs.iter().enumerate() {
        let mut build = BuildOptions::new(c.backend);
        build.embree.packet = c.packet;
        let (acc, note) = accel::build(scene, &build)?;
        if let Some(n) = note {
            eprintln!("note: {n}");
        }
        for &spp in spps {
            for run in 0..runs {
                let opts = RenderOptions {
                    spp,
                    seed: RUN_SEED + run as u64,
                    estimator: c.estimator,
                    sampler: c.sampler,
                    adaptive: c.adaptive,
                    ..*base
                };
                let t = Instant::now();
                let film = render(scene, acc.as_ref(), &opts)?;
                let seconds = t.elapsed().as_secs_f64();
                let layers = compare(&ExrImage::from_film(&film), reference)?;
                let samples = opts.width as f64 * opts.height as f64 * spp as f64;
                let estimated_relmse = film.estimated_relmse;
                let p =
                    Point { config: ci, spp, run, seconds, samples_per_s: samples / seconds, layers, estimated_relmse };
                progress(&p, c);
                points.push(p);
            }
        }
    }
    Ok(points)
}

/// Per configuration and spp: mean time, mean relMSE of `layer` and mean samples/s over the
/// runs.
pub fn means(points: &[Point], config: usize, layer: &str) -> Vec<(u32, f64, f64, f64)> {
    let mut spps: Vec<u32> = points.iter().filter(|p| p.config == config).map(|p| p.spp).collect();
    spps.dedup();
    spps.iter()
        .map(|&spp| {
            let ps: Vec<&Point> = points.iter().filter(|p| p.config == config && p.spp == spp).collect();
            let n = ps.len() as f64;
            let t = ps.iter().map(|p| p.seconds).sum::<f64>() / n;
            let e = ps.iter().map(|p| p.rel_mse(layer)).sum::<f64>() / n;
            let r = ps.iter().map(|p| p.samples_per_s).sum::<f64>() / n;
            (spp, t, e, r)
        })
        .collect()
}

/// Least-squares slope and intercept of ln y against ln x.
pub fn log_log_fit(xy: &[(f64, f64)]) -> (f64, f64) {
    let pts: Vec<(f64, f64)> = xy.iter().filter(|(x, y)| *x > 0.0 && *y > 0.0).map(|(x, y)| (x.ln(), y.ln())).collect();
    let n = pts.len() as f64;
    let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let slope = sxy / sxx;
    (slope, my - slope * mx)
}

/// Seconds to reach `target` relMSE on the fitted line (extrapolated beyond the data).
pub fn time_to(target: f64, fit: (f64, f64)) -> f64 {
    ((target.ln() - fit.1) / fit.0).exp()
}

pub fn write_csv(path: &Path, points: &[Point], configs: &[Config]) -> Result<()> {
    let mut out = String::from(
        "config,backend,estimator,sampler,packet,spp,run,seconds,samples_per_s,layer,rmse,relmse,adaptive,estimated_relmse\n",
    );
    for p in points {
        let c = &configs[p.config];
        for l in &p.layers {
            // The render's own estimate is of its beauty: beside the measured one, to check it.
            let est = match p.estimated_relmse {
                Some(e) if l.layer == "beauty" => format!("{e:.6e}"),
                _ => String::new(),
            };
            out += &format!(
                "{},{:?},{:?},{},{},{},{},{:.6},{:.1},{},{:.6e},{:.6e},{},{est}\n",
                c.label(),
                c.backend,
                c.estimator,
                c.sampler.name(),
                c.packet_name(),
                p.spp,
                p.run,
                p.seconds,
                p.samples_per_s,
                l.layer,
                l.rmse,
                l.rel_mse,
                if c.adaptive { "on" } else { "off" }
            )
            .to_lowercase();
        }
    }
    let tmp = path.with_extension("csv.tmp");
    std::fs::File::create(&tmp)
        .and_then(|mut f| f.write_all(out.as_bytes()))
        .and_then(|_| std::fs::rename(&tmp, path))
        .with_context(|| format!("{}: cannot write", path.display()))
}

/// A log-log chart of beauty relMSE against seconds, one curve per configuration. Text needs
/// a TrueType font: DejaVu Sans from Debian's fonts-dejavu-core, else the chart has no labels.
pub fn plot(path: &Path, points: &[Point], configs: &[Config], title: &str) -> Result<()> {
    use plotters::prelude::*;
    let font = ["/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", "/usr/share/fonts/TTF/DejaVuSans.ttf"]
        .iter()
        .find_map(|p| std::fs::read(p).ok());
    let has_text = match font {
        // plotters keeps registered fonts for the life of the process.
        Some(bytes) => {
            plotters::style::register_font("sans-serif", FontStyle::Normal, Box::leak(bytes.into_boxed_slice())).is_ok()
        }
        None => false,
    };
    if !has_text {
        eprintln!("warning: no DejaVu Sans font (apt-get install fonts-dejavu-core): the chart has no labels");
    }
    let (w, h) = (900u32, 640u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let all: Vec<(f64, f64)> =
            (0..configs.len()).flat_map(|c| means(points, c, "beauty")).map(|(_, t, e, _)| (t, e)).collect();
        let (tmin, tmax) = all.iter().fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.0), a.1.max(p.0)));
        let (emin, emax) = all.iter().fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.1), a.1.max(p.1)));
        let draw =
            |root: &DrawingArea<BitMapBackend, plotters::coord::Shift>| -> Result<(), Box<dyn std::error::Error + '_>> {
                let mut builder = ChartBuilder::on(root);
                builder.margin(20);
                if has_text {
                    builder.caption(title, ("sans-serif", 22)).x_label_area_size(45).y_label_area_size(70);
                }
                let mut chart = builder
                    .build_cartesian_2d((tmin * 0.8..tmax * 1.25).log_scale(), (emin * 0.8..emax * 1.25).log_scale())?;
                if has_text {
                    chart.configure_mesh().x_desc("seconds").y_desc("relMSE (beauty)").draw()?;
                }
                for (ci, c) in configs.iter().enumerate() {
                    let color = Palette99::pick(ci).to_rgba();
                    let m: Vec<(f64, f64)> = means(points, ci, "beauty").iter().map(|&(_, t, e, _)| (t, e)).collect();
                    let (slope, _) = log_log_fit(&m);
                    let s = chart.draw_series(LineSeries::new(m.clone(), color.stroke_width(2)))?;
                    if has_text {
                        s.label(format!("{} (slope {slope:.2})", c.label()))
                            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2)));
                    }
                    chart.draw_series(m.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
                }
                if has_text {
                    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
                }
                root.present()?;
                Ok(())
            };
        draw(&root).map_err(|e| anyhow::anyhow!("chart: {e}"))?;
    }
    let img = image::RgbImage::from_raw(w, h, buf).context("chart buffer")?;
    let tmp = path.with_extension("png.tmp");
    img.save_with_format(&tmp, image::ImageFormat::Png)
        .map_err(anyhow::Error::from)
        .and_then(|_| Ok(std::fs::rename(&tmp, path)?))
        .with_context(|| format!("{}: cannot write", path.display()))
}
