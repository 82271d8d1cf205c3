//! EXR and PNG writing (atomically: a temporary file renamed into place, so a failed write
//! never leaves a partial image at the final path), EXR reading, and image comparison.

use crate::film::merge::Part;
use crate::film::{Film, Window, LAYERS, MOMENTS};
use crate::Color;
use anyhow::{bail, Context, Result};
use exr::block::reader::ChunksReader;
use exr::math::RoundingMode;
use exr::meta::attribute::LevelMode;
use exr::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Writes through a temporary file beside `path`, then renames it over `path`.
fn atomically(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let name = path.file_name().with_context(|| format!("{}: not a file path", path.display()))?;
    let tmp: PathBuf = path.with_file_name(format!(".{}.{}.tmp", name.to_string_lossy(), std::process::id()));
    let result = write(&tmp).and_then(|_| {
        std::fs::File::open(&tmp)?.sync_all()?;
        std::fs::rename(&tmp, path)?;
        // The rename itself is durable only once the folder is synced.
        let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        std::fs::File::open(dir)?.sync_all()?;
        Ok(())
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("{}: cannot write", path.display()))
}

/// Writes `bytes` to `path` atomically (a model file, say).
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    atomically(path, |tmp| Ok(std::fs::write(tmp, bytes)?))
}

/// String attributes for the EXR header, stored as `radiant:<key>`.
pub type Metadata = BTreeMap<String, String>;

/// Channel name of 32-bit word `w` of the exact sum of film channel `k`.
fn sum_channel(k: usize, w: usize) -> String {
    format!("radiant.sum.{k}.{w}")
}

/// 32-bit word `w` (0 = lowest) of an exact sum, as its channel stores it.
fn word(x: i128, w: usize) -> u32 {
    (x as u128 >> (32 * w)) as u32
}

/// `x` with word `w` of `word` set (its bits there zero before): the channels read back.
fn with_word(x: i128, word: u32, w: usize) -> i128 {
    (x as u128 | (word as u128) << (32 * w)) as i128
}

/// Channel of each pixel's sample count in a checkpoint of an adaptive render.
const COUNT_CHANNEL: &str = "radiant.count";

/// Channel name of 32-bit word `w` of pilot moment `k` (an i128, like the sums) of an adaptive
/// render.
fn moment_channel(k: usize, w: usize) -> String {
    format!("radiant.moment.{k}.{w}")
}

/// What one channel of a film's EXR holds.
#[derive(Clone, Copy, Debug)]
enum Source {
    /// Channel c of the beauty (`R`, `G`, `B`).
    Beauty(usize),
    /// Channel c of layer k.
    Layer(usize, usize),
    /// An adaptive render's count a pixel, as a float (`samples.count`).
    SamplesCount,
    /// Word w of exact sum k.
    Sum(usize, usize),
    /// The count, exactly (`radiant.count`).
    Count,
    /// Word w of pilot moment k.
    Moment(usize, usize),
}

/// One channel of a film's EXR, computed line by line as the writer asks for it: no
/// image-sized buffer is made (a checkpoint of a 2048×2048 adaptive film would otherwise
/// hold about as much again as the film).
#[derive(Clone, Copy)]
struct FilmChannel<'a> {
    film: &'a Film,
    source: Source,
}

impl<'s, 'a: 's> exr::image::write::samples::WritableSamples<'s> for FilmChannel<'a> {
    fn sample_type(&self) -> SampleType {
        match self.source {
            Source::Beauty(_) | Source::Layer(..) | Source::SamplesCount => SampleType::F32,
            Source::Sum(..) | Source::Count | Source::Moment(..) => SampleType::U32,
        }
    }

    fn infer_level_modes(&self) -> (LevelMode, RoundingMode) {
        (LevelMode::Singular, RoundingMode::Down)
    }

    type Writer = FilmChannel<'a>;

    fn create_samples_writer(&'s self, _: &exr::meta::header::Header) -> FilmChannel<'a> {
        *self
    }
}

impl exr::image::write::samples::SamplesWriter for FilmChannel<'_> {
    fn extract_line(&self, line: exr::block::lines::LineRefMut<'_>) {
        let f = self.film;
        // Lines are within the layer (the film's window), whose pixels the film holds row by row.
        let at = line.location.position.y() * f.window.width() as usize + line.location.position.x();
        let count = |i: usize| f.counts().map_or(f.spp, |c| c[i]);
        let written = match self.source {
            Source::Beauty(c) => line.write_samples(|i| f.beauty_channel(at + i, c)),
            Source::Layer(k, c) => line.write_samples(|i| f.layer_channel(k, at + i, c)),
            Source::SamplesCount => line.write_samples(|i| count(at + i) as f32),
            Source::Sum(k, w) => line.write_samples(|i| word(f.sums()[at + i][k], w)),
            Source::Count => line.write_samples(|i| count(at + i)),
            Source::Moment(k, w) => line.write_samples(|i| word(f.moments[at + i][k], w)),
        };
        // Only a line whose byte length is not its samples' fails, which exr never hands out.
        written.expect("exr hands out lines of their samples' length");
    }
}

/// Writes the film as one EXR part: beauty as `R,G,B` and each layer as `<layer>.R` etc.,
/// with `metadata` (sample count, seed, scene) as string attributes in the header. With
/// `exact_sums`, also the film's exact fixed-point sums as 4 u32 channels each (a part of a
/// split render, which `merge` adds bit for bit). The channels are computed block by block
/// as the file is compressed, from the film itself.
pub fn write_exr(path: &Path, film: &Film, metadata: &Metadata, exact_sums: bool) -> Result<()> {
    let mut channels: SmallVec<[AnyChannel<FilmChannel>; 4]> = SmallVec::new();
    let mut push =
        |name: String, source: Source| channels.push(AnyChannel::new(name.as_str(), FilmChannel { film, source }));
    for (c, rgb) in ["R", "G", "B"].into_iter().enumerate() {
        push(rgb.to_string(), Source::Beauty(c));
        for (k, layer) in film.layer_names().iter().enumerate() {
            push(format!("{layer}.{rgb}"), Source::Layer(k, c));
        }
    }
    if film.counts().is_some() {
        // An adaptive render's samples per pixel (exact in f32 below 2^24).
        push("samples.count".into(), Source::SamplesCount);
    }
    if exact_sums {
        for k in 0..crate::film::CHANNELS {
            for w in 0..4 {
                push(sum_channel(k, w), Source::Sum(k, w));
            }
        }
        // An adaptive render's state, exactly: each pixel's count and its pilot's moments.
        if film.counts().is_some() {
            push(COUNT_CHANNEL.into(), Source::Count);
        }
        if !film.moments.is_empty() {
            for k in 0..MOMENTS {
                for w in 0..4 {
                    push(moment_channel(k, w), Source::Moment(k, w));
                }
            }
        }
    }
    let mut attrs = LayerAttributes { software_name: Some(Text::from("radiant")), ..LayerAttributes::default() };
    for (k, v) in metadata {
        attrs.other.insert(Text::from(format!("radiant:{k}").as_str()), AttributeValue::Text(Text::from(v.as_str())));
    }
    // A crop is the EXR data window inside the full image's display window.
    let w = film.window;
    attrs.layer_position = Vec2(w.x0 as i32, w.y0 as i32);
    let layer = Layer::new(
        (w.width() as usize, w.height() as usize),
        attrs,
        Encoding::FAST_LOSSLESS,
        AnyChannels::sort(channels),
    );
    let display = ImageAttributes::with_size((film.width as usize, film.height as usize));
    atomically(path, |tmp| Ok(Image::new(display, layer).write().to_file(tmp)?))
}

/// Writes the beauty image (of the film's window) as 8-bit sRGB: clamped to [0, 1], then the
/// sRGB transfer curve.
pub fn write_png(path: &Path, film: &Film) -> Result<()> {
    let mut buf = image::RgbImage::new(film.window.width(), film.window.height());
    for (i, px) in buf.pixels_mut().enumerate() {
        let c = film.beauty_at(i);
        *px = image::Rgb([0, 1, 2].map(|i| (srgb_encode(c[i]) * 255.0 + 0.5) as u8));
    }
    atomically(path, |tmp| Ok(buf.save_with_format(tmp, image::ImageFormat::Png)?))
}

/// The sRGB transfer function of a linear value, after clamping to [0, 1].
pub fn srgb_encode(x: f32) -> f32 {
    let x = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) };
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// An EXR read back: channels by name, row by row from the top, and its string attributes.
/// `width` × `height` is the data window; a crop sits at `position` in a `display` image.
pub struct ExrImage {
    pub width: usize,
    pub height: usize,
    pub position: (usize, usize),
    pub display: (usize, usize),
    pub channels: BTreeMap<String, Vec<f32>>,
    /// The names of its integer channels (the exact sums of a part, an adaptive render's
    /// counts and moments), which `read_film` reads; their pixels are not read here.
    pub integer_channels: Vec<String>,
    pub attributes: BTreeMap<String, String>,
}

/// What an integer channel of a part or checkpoint holds.
#[derive(Clone, Copy)]
enum Exact {
    Sum(usize, usize),
    Count,
    Moment(usize, usize),
}

/// Decodes `path`'s first layer block by block and hands each line to `line_of` with its
/// channel (an index into `head.channels`) and the index of its first pixel in the data
/// window (row by row): nothing image-sized is read at once.
fn read_lines(
    path: &Path,
    head: &ExrHeader,
    mut line_of: impl FnMut(usize, usize, exr::block::lines::LineRef<'_>) -> exr::error::UnitResult,
) -> Result<()> {
    let read = |e: exr::error::Error| anyhow::anyhow!("{}: cannot read EXR: {e}", path.display());
    let file = std::fs::File::open(path).map_err(|e| read(e.into()))?;
    let reader = exr::block::read(std::io::BufReader::new(file), false).map_err(read)?;
    // The full-resolution level alone (a mip-mapped file's smaller levels are not the image).
    let chunks = reader
        .filter_chunks(false, |_, _, block| block.layer == 0 && block.level == exr::math::Vec2(0, 0))
        .map_err(read)?;
    chunks
        .decompress_sequential(false, |meta, block| {
            for line in block.lines(&meta.headers[0].channels) {
                let at = line.location.position.y() * head.width + line.location.position.x();
                line_of(line.location.channel, at, line)?;
            }
            Ok(())
        })
        .map_err(read)
}

/// What a part or checkpoint lacks of the channels `read_film` needs: one of the `names`
/// layers (R, G and B), or a word of the exact sums.
fn missing_part_channels(head: &ExrHeader, names: [&str; LAYERS]) -> Option<String> {
    let has = |name: &str| head.channels.iter().any(|c| c == name);
    if let Some(missing) = names.iter().find(|n| ["R", "G", "B"].iter().any(|c| !has(&format!("{n}.{c}")))) {
        let layers: Vec<&str> = head.channels.iter().filter_map(|c| c.strip_suffix(".R")).collect();
        return Some(format!("has no layer {missing} (layers: {})", layers.join(", ")));
    }
    let sums = (0..crate::film::CHANNELS).all(|k| (0..4).all(|w| has(&sum_channel(k, w))));
    (!sums).then(|| "has no exact sums (render it with --samples A..B)".to_string())
}

/// The film behind a part EXR or a checkpoint, from its exact sums (and an adaptive render's
/// counts and pilot moments) and header; `names` are the layers the reader expects, in
/// storage order (the renderer's), and the image must hold each of them. Read block by block
/// into the film: no channel is held whole beside it.
pub fn read_film(path: &Path, names: [&str; LAYERS]) -> Result<Film> {
    let fail = |m: String| anyhow::anyhow!("{}: {m}", path.display());
    let head = read_header(path)?;
    missing_part_channels(&head, names).map_or(Ok(()), |m| Err(fail(m)))?;
    let index = |name: &str| head.channels.iter().position(|c| c == name);
    let mut exact: Vec<Option<Exact>> = vec![None; head.channels.len()];
    for k in 0..crate::film::CHANNELS {
        for w in 0..4 {
            // Every word is there (`missing_part_channels`).
            if let Some(i) = index(&sum_channel(k, w)) {
                exact[i] = Some(Exact::Sum(k, w));
            }
        }
    }
    if let Some(i) = index(COUNT_CHANNEL) {
        exact[i] = Some(Exact::Count);
    }
    let has_moments = index(&moment_channel(0, 0)).is_some();
    if has_moments {
        for k in 0..MOMENTS {
            // A pilot from a radiant before the sums of its first half (k ≥ 6) reads as having
            // none: its error estimate is then not scaled (`adaptive::stratification`).
            if k >= 6 && index(&moment_channel(k, 0)).is_none() {
                continue;
            }
            for w in 0..4 {
                let i = index(&moment_channel(k, w)).ok_or_else(|| fail(format!("has no {}", moment_channel(k, w))))?;
                exact[i] = Some(Exact::Moment(k, w));
            }
        }
    }
    let num = |key: &str| {
        head.attributes
            .get(key)
            .and_then(|v| v.parse::<u64>().ok())
            .ok_or_else(|| fail(format!("no {key} in the header")))
    };
    let spp = num("radiant:spp")? as u32;
    let discarded = num("radiant:discarded_samples")?;
    let (x0, y0) = (head.position.0 as u32, head.position.1 as u32);
    let window = Window { x0, y0, x1: x0 + head.width as u32, y1: y0 + head.height as u32 };
    let n = head.width * head.height;
    let mut sums = vec![[0i128; crate::film::CHANNELS]; n];
    let mut counts = index(COUNT_CHANNEL).map(|_| vec![0u32; n]);
    let mut moments = if has_moments { vec![[0i128; MOMENTS]; n] } else { Vec::new() };
    let types = &head.types;
    if let Some(i) = (0..types.len()).find(|&i| exact[i].is_some() && types[i] != SampleType::U32) {
        return Err(fail(format!("its {} channel is not of 32-bit integers", head.channels[i])));
    }
    read_lines(path, &head, |channel, at, line| {
        let Some(what) = exact[channel] else { return Ok(()) };
        for (i, v) in line.read_samples::<u32>().enumerate() {
            let (p, v) = (at + i, v?);
            match what {
                Exact::Sum(k, w) => sums[p][k] = with_word(sums[p][k], v, w),
                Exact::Count => counts.as_mut().expect("a count channel has counts")[p] = v,
                Exact::Moment(k, w) => moments[p][k] = with_word(moments[p][k], v, w),
            }
        }
        Ok(())
    })?;
    let names = names.map(str::to_string);
    let mut film = Film::from_sums(head.display.0 as u32, head.display.1 as u32, window, spp, discarded, names, sums)
        .ok_or_else(|| {
        fail(format!("its data window {window} does not fit its {}x{} image", head.display.0, head.display.1))
    })?;
    // An adaptive render's checkpoint: its counts and pilot moments, whole or not at all.
    if let Some(c) = counts {
        if !film.set_counts(c) {
            return Err(fail(format!("its {COUNT_CHANNEL} channel does not give every pixel a count")));
        }
    }
    film.moments = moments;
    Ok(film)
}

/// A part of a split render read back for `film::merge::merge`: its sample range, its header
/// attributes, and a reader of its exact sums for when the merge adds them. Everything the
/// merge checks comes from the header, so a bad set of parts is refused before any is read.
pub fn read_part(path: &Path, names: [&str; LAYERS]) -> Result<Part> {
    let head = read_header(path)?;
    let has = |name: &str| head.channels.iter().any(|c| c == name);
    // What `read_film` refuses, said before the merge reads anything.
    missing_part_channels(&head, names).map_or(Ok(()), |m| Err(anyhow::anyhow!("{}: {m}", path.display())))?;
    let header = head.attributes;
    let adaptive_part = header.contains_key("radiant:adaptive_part");
    if (has(COUNT_CHANNEL) || has(&moment_channel(0, 0))) && !adaptive_part {
        bail!(
            "{}: a checkpoint of an adaptive render (its pixels have their own counts), not a part of a split render",
            path.display()
        );
    }
    if adaptive_part && header.contains_key("radiant:partial") {
        bail!(
            "{}: an interrupted part of an adaptive render (its pixels stopped short of their shares): render it again",
            path.display()
        );
    }
    let range = header
        .get("radiant:samples")
        .and_then(|r| r.split_once(".."))
        .and_then(|(a, b)| Some((a.parse::<u32>().ok()?, b.parse::<u32>().ok()?)))
        .filter(|(a, b)| a < b)
        .with_context(|| format!("{}: no radiant:samples range in the header", path.display()))?;
    let ((x0, y0), (w, h)) =
        ((head.position.0 as u32, head.position.1 as u32), (head.width as u32, head.height as u32));
    let window = Window { x0, y0, x1: x0 + w, y1: y0 + h };
    let size = (head.display.0 as u32, head.display.1 as u32);
    if window.x1 > size.0 || window.y1 > size.1 {
        bail!("{}: its data window {window} does not fit its {}x{} image", path.display(), size.0, size.1);
    }
    let name = path.display().to_string();
    let (file, names) = (path.to_path_buf(), names.map(str::to_string));
    let film = Box::new(move || {
        read_film(&file, names.each_ref().map(String::as_str))
            .map_err(|e| crate::film::merge::MergeError(format!("{e:#}")))
    });
    Ok(Part { name, range, header, size, window, film })
}

/// What an EXR's header says of it, without its pixels: the data window's size and place in
/// the display window, the channel names, and the string attributes.
pub struct ExrHeader {
    pub width: usize,
    pub height: usize,
    pub position: (usize, usize),
    pub display: (usize, usize),
    pub channels: Vec<String>,
    /// Each channel's sample type.
    pub types: Vec<SampleType>,
    pub attributes: BTreeMap<String, String>,
}

pub fn read_header(path: &Path) -> Result<ExrHeader> {
    let meta = exr::meta::MetaData::read_from_file(path, false)
        .map_err(|e| anyhow::anyhow!("{}: cannot read EXR: {e}", path.display()))?;
    let Some(h) = meta.headers.first() else { bail!("{}: EXR has no image data", path.display()) };
    if let Some(c) = h.channels.list.iter().find(|c| c.sampling != exr::math::Vec2(1, 1)) {
        bail!("{}: its {} channel is subsampled; radiant reads channels of every pixel", path.display(), c.name);
    }
    if h.deep {
        bail!("{}: deep data; radiant reads flat images", path.display());
    }
    let mut attributes = BTreeMap::new();
    for (k, v) in h.own_attributes.other.iter().chain(h.shared_attributes.other.iter()) {
        if let AttributeValue::Text(t) = v {
            attributes.insert(k.to_string(), t.to_string());
        }
    }
    // Positions are relative to the display window (a crop of it, or all of it).
    let disp = h.shared_attributes.display_window;
    let pos = h.own_attributes.layer_position - disp.position;
    if pos.x() < 0 || pos.y() < 0 {
        bail!("{}: the data window starts outside the display window", path.display());
    }
    Ok(ExrHeader {
        width: h.layer_size.width(),
        height: h.layer_size.height(),
        position: (pos.x() as usize, pos.y() as usize),
        display: (disp.size.width(), disp.size.height()),
        channels: h.channels.list.iter().map(|c| c.name.to_string()).collect(),
        types: h.channels.list.iter().map(|c| c.sample_type).collect(),
        attributes,
    })
}

impl ExrImage {
    /// The channels the EXR of `film` holds, in memory (for comparisons without a file).
    pub fn from_film(film: &Film) -> ExrImage {
        let mut channels = BTreeMap::new();
        let mut push = |prefix: &str, pixels: Vec<Color>| {
            for (c, name) in ["R", "G", "B"].iter().enumerate() {
                channels.insert(format!("{prefix}{name}"), pixels.iter().map(|p| p[c]).collect());
            }
        };
        push("", film.beauty());
        for (k, name) in film.layer_names().iter().enumerate() {
            push(&format!("{name}."), film.layer(k));
        }
        if let Some(counts) = film.counts() {
            // An adaptive render's samples per pixel (exact in f32 below 2^24).
            channels.insert("samples.count".into(), counts.iter().map(|&c| c as f32).collect());
        }
        let w = film.window;
        ExrImage {
            width: w.width() as usize,
            height: w.height() as usize,
            position: (w.x0 as usize, w.y0 as usize),
            display: (film.width as usize, film.height as usize),
            channels,
            integer_channels: Vec::new(),
            attributes: BTreeMap::new(),
        }
    }

    /// The RGB layers present: "" for the beauty (`R,G,B`), else the prefix before `.R`.
    pub fn layers(&self) -> Vec<String> {
        self.channels
            .keys()
            .filter_map(|k| k.strip_suffix('R'))
            .filter(|p| p.is_empty() || p.ends_with('.'))
            .map(|p| p.trim_end_matches('.').to_string())
            .collect()
    }

    /// The R, G and B channels of `layer` ("" for the beauty), where the image has all three.
    pub fn rgb(&self, layer: &str) -> Option<[&Vec<f32>; 3]> {
        let prefix = if layer.is_empty() { String::new() } else { format!("{layer}.") };
        let get = |c: &str| self.channels.get(&format!("{prefix}{c}"));
        Some([get("R")?, get("G")?, get("B")?])
    }
}

pub fn read_exr(path: &Path) -> Result<ExrImage> {
    let head = read_header(path)?;
    let n = head.width * head.height;
    let float = |t: SampleType| t != SampleType::U32;
    let mut planes: Vec<Option<Vec<f32>>> = head.types.iter().map(|&t| float(t).then(|| vec![0.0; n])).collect();
    read_lines(path, &head, |channel, at, line| {
        let Some(plane) = planes[channel].as_mut() else { return Ok(()) };
        let out = &mut plane[at..at + line.location.sample_count];
        if head.types[channel] == SampleType::F16 {
            for (o, v) in out.iter_mut().zip(line.read_samples::<f16>()) {
                *o = v?.to_f32();
            }
            Ok(())
        } else {
            line.read_samples_into_slice(out)
        }
    })?;
    let mut channels = BTreeMap::new();
    let mut integer_channels = Vec::new();
    for (name, plane) in head.channels.iter().zip(planes) {
        match plane {
            Some(p) => {
                channels.insert(name.clone(), p);
            }
            None => integer_channels.push(name.clone()),
        }
    }
    Ok(ExrImage {
        width: head.width,
        height: head.height,
        position: head.position,
        display: head.display,
        channels,
        integer_channels,
        attributes: head.attributes,
    })
}

/// Differences of one RGB layer between two images.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LayerDiff {
    pub layer: String,
    pub rmse: f64,
    /// mean((a − b)² / (b² + 0.01)) over pixels and channels, b the reference.
    pub rel_mse: f64,
    pub mean_a: [f64; 3],
    pub mean_b: [f64; 3],
    /// Fireflies in A: the 99.99th-percentile pixel luminance over the mean luminance.
    pub p9999_over_mean_a: f64,
}

/// Compares every RGB layer present in both images (b is the reference).
pub fn compare(a: &ExrImage, b: &ExrImage) -> Result<Vec<LayerDiff>> {
    if (a.width, a.height) != (b.width, b.height) {
        bail!("images differ in size: {}x{} against {}x{}", a.width, a.height, b.width, b.height);
    }
    if a.position != b.position {
        bail!("images are crops at different places: {:?} against {:?}", a.position, b.position);
    }
    let mut out = Vec::new();
    for layer in a.layers() {
        let (Some(ca), Some(cb)) = (a.rgb(&layer), b.rgb(&layer)) else { continue };
        let (mut se, mut rel) = (0.0f64, 0.0f64);
        let (mut ma, mut mb) = ([0.0f64; 3], [0.0f64; 3]);
        let n = a.width * a.height;
        for c in 0..3 {
            for i in 0..n {
                let (x, y) = (ca[c][i] as f64, cb[c][i] as f64);
                se += (x - y) * (x - y);
                rel += (x - y) * (x - y) / (y * y + 0.01);
                ma[c] += x;
                mb[c] += y;
            }
            ma[c] /= n as f64;
            mb[c] /= n as f64;
        }
        let m = (3 * n) as f64;
        let mut lum: Vec<f64> =
            (0..n).map(|i| crate::luminance(Color::new(ca[0][i], ca[1][i], ca[2][i])) as f64).collect();
        let mean_lum = lum.iter().sum::<f64>() / n as f64;
        lum.sort_by(f64::total_cmp);
        let p = lum[((0.9999 * n as f64).ceil() as usize).clamp(1, n) - 1];
        out.push(LayerDiff {
            layer: if layer.is_empty() { "beauty".into() } else { layer },
            rmse: (se / m).sqrt(),
            rel_mse: rel / m,
            mean_a: ma,
            mean_b: mb,
            p9999_over_mean_a: if mean_lum > 0.0 { p / mean_lum } else { 0.0 },
        });
    }
    if out.is_empty() {
        bail!("the images share no RGB layer");
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::film::TileSums;

    const NAMES: [&str; LAYERS] = crate::integrator::LAYERS;

    /// A crop of an 80×6 image, wider than exr's 64-pixel tiles (so lines start inside it),
    /// with counts that differ, sums across the range of the fixed point (negative and dropped
    /// samples too) and pilot moments with every bit in use.
    fn film_with_every_channel() -> Film {
        let window = Window { x0: 2, y0: 1, x1: 72, y1: 5 };
        let mut film = Film::cropped(80, 6, window, NAMES);
        let mut t = TileSums::new(2, 1, 70, 4).with_counts();
        let mut rng = crate::rng::Rng::for_stream(3, 0, 0);
        for i in 0..280 {
            for s in 0..(1 + i % 7) {
                let v = |r: f32| Color::new(r * 1e4 - 10.0, r, (s as f32 + r).powi(3));
                t.add(i, &[v(rng.next_f32()), v(rng.next_f32()), v(rng.next_f32())]);
            }
        }
        t.add(3, &[Color::splat(f32::NAN), Color::ZERO, Color::ZERO]);
        film.merge(&t);
        film.moments = (0..280).map(|i| std::array::from_fn(|k| (i as i128 - 99) << (7 * k + i % 64))).collect();
        film
    }

    #[test]
    fn an_exr_computed_line_by_line_holds_the_films_values_and_exact_state() {
        let film = film_with_every_channel();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("part.exr");
        let meta: Metadata = [("spp", film.spp.to_string()), ("discarded_samples", film.discarded.to_string())]
            .map(|(k, v)| (k.to_string(), v))
            .into();
        write_exr(&path, &film, &meta, true).unwrap();
        // The float layers are what the film's own means give, bit for bit, at the crop's place.
        let img = read_exr(&path).unwrap();
        let want = ExrImage::from_film(&film);
        assert_eq!((img.width, img.height, img.position, img.display), (70, 4, (2, 1), (80, 6)));
        for (name, values) in &want.channels {
            let got = &img.channels[name];
            assert!(got.iter().zip(values).all(|(a, b)| a.to_bits() == b.to_bits()), "{name}");
        }
        // The exact channels give back the sums, counts and moments.
        let back = read_film(&path, NAMES).unwrap();
        assert_eq!((back.spp, back.discarded, back.window), (film.spp, 1, film.window));
        assert!(back.sums() == film.sums(), "sums");
        assert_eq!(back.counts(), film.counts(), "counts");
        assert!(back.moments == film.moments, "moments");
    }
}
