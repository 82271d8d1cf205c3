//! `radiant compare`: two EXR images layer by layer.

use super::InputError;
use anyhow::Result;
use clap::Args;
use radiant::image_io;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct CompareArgs {
    pub a: PathBuf,
    /// The reference.
    pub b: PathBuf,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: CompareArgs) -> Result<()> {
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
