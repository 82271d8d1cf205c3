//! `radiant converge`: error against time over sample counts and configurations.

use super::{load_scene, move_light, parse_packet, parse_point, parse_threads, InputError};
use anyhow::Result;
use clap::Args;
use glam::Vec3A;
use radiant::accel::Backend;
use radiant::image_io;
use radiant::integrator::Estimator;
use radiant::render::RenderOptions;
use radiant::sampler::SamplerKind;
use std::io::Write;
use std::path::PathBuf;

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
    /// Backends to compare (repeat or comma-separate) [default: render's default for the scene].
    #[arg(long, value_enum, value_delimiter = ',')]
    pub backend: Vec<Backend>,
    /// Direct-light estimators to compare (repeat or comma-separate).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "mis")]
    pub estimator: Vec<Estimator>,
    /// Samplers to compare (repeat or comma-separate) [default: the scene's, else sobol].
    #[arg(long, value_enum, value_delimiter = ',')]
    pub sampler: Vec<SamplerKind>,
    /// Embree packet widths for camera rays to compare: 1 (single rays), 4, 8, 16, auto.
    #[arg(long, value_name = "W,W,...", value_delimiter = ',', default_value = "auto", value_parser = parse_packet)]
    pub packet: Vec<usize>,
    /// Uniform or adaptive sampling to compare: off, on, or off,on (`render --adaptive`; the
    /// sample count is then the mean).
    #[arg(long, value_name = "off,on", value_delimiter = ',', default_value = "off", hide_possible_values = true, value_parser = clap::builder::BoolishValueParser::new())]
    pub adaptive: Vec<bool>,
    /// Independent runs (seeds) per sample count.
    #[arg(long, value_name = "K", default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..))]
    pub runs: u32,
    /// Worker threads (at most 1024); 0 = one per core.
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = parse_threads)]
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

pub fn run(args: ConvergeArgs) -> Result<()> {
    use radiant::converge::{self, Config};
    let scene = move_light(load_scene(args.scene.as_deref())?, args.light)?;
    let reference = image_io::read_exr(&args.reference).map_err(|e| InputError(format!("{e:#}")))?;
    let backends = if args.backend.is_empty() { vec![Backend::default_for(&scene)] } else { args.backend.clone() };
    let mut configs = Vec::new();
    for &backend in &backends {
        // The packet width only means something for Embree.
        let packets = if backend == Backend::Embree { args.packet.clone() } else { vec![1] };
        let samplers = if args.sampler.is_empty() { vec![scene.settings.sampler] } else { args.sampler.clone() };
        for &estimator in &args.estimator {
            for &sampler in &samplers {
                for &packet in &packets {
                    for &adaptive in &args.adaptive {
                        configs.push(Config { backend, estimator, sampler, packet, adaptive });
                    }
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
    let w = configs.iter().map(|c| c.label().len()).max().unwrap_or(0).max(16);
    let points = converge::measure(&scene, &reference, &configs, &args.spp, args.runs, &base, |p, c| {
        eprintln!(
            "  {:<w$} spp {:>6} run {}: {:>8.3} s, {:.3} M samples/s, relMSE {:.4e}",
            c.label(),
            p.spp,
            p.run,
            p.seconds,
            p.samples_per_s / 1e6,
            p.rel_mse("beauty")
        );
    })?;
    converge::write_csv(&args.output, &points, &configs)?;
    out!("{:<w$} {:>12} {:>16} {:>14}", "config", "slope", "s to relMSE 1e-3", "M samples/s");
    for (ci, c) in configs.iter().enumerate() {
        let m = converge::means(&points, ci, "beauty");
        let fit = converge::log_log_fit(&m.iter().map(|&(_, t, e, _)| (t, e)).collect::<Vec<_>>());
        let rate = m.iter().map(|x| x.3).sum::<f64>() / m.len() as f64;
        out!("{:<w$} {:>12.3} {:>16.3} {:>14.3}", c.label(), fit.0, converge::time_to(1e-3, fit), rate / 1e6);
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
