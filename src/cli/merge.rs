//! `radiant merge`: the parts of a split render joined into one image.

use super::{parse_range, InputError};
use anyhow::Result;
use clap::Args;
use radiant::image_io;
use radiant::integrator::LAYERS;
use std::path::PathBuf;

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
    /// The sample range the merged image must hold: refuses parts that leave samples out at
    /// either end (a farm's last task missing), not only between parts.
    #[arg(long, value_name = "A..B", value_parser = parse_range)]
    pub samples: Option<(u32, u32)>,
}

pub fn run(args: MergeArgs) -> Result<()> {
    let parts = args
        .parts
        .iter()
        .map(|p| image_io::read_part(p, LAYERS).map_err(|e| InputError(format!("{e:#}"))))
        .collect::<Result<Vec<_>, _>>()?;
    let m = radiant::film::merge::merge(parts).map_err(|e| InputError(e.0))?;
    if let Some(want) = args.samples {
        m.check_samples(want).map_err(|e| InputError(e.0))?;
    }
    let (start, end) = m.range;
    let mut meta: image_io::Metadata =
        m.header.iter().filter_map(|(k, v)| Some((k.strip_prefix("radiant:")?.to_string(), v.clone()))).collect();
    meta.insert("spp".into(), m.film.spp.to_string());
    meta.insert("samples".into(), format!("{start}..{end}"));
    if meta.contains_key("adaptive_part") {
        // The share of an adaptive render's mean these parts hold together.
        meta.insert("adaptive_part".into(), format!("{start}..{end}"));
    }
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
