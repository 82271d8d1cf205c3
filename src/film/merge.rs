//! Joining the parts of a split render: parts of one window split by samples add their exact
//! sums; windows with the same samples then tile the image. The result has the bits one render
//! of all the samples gives, wherever the splits fall.

use super::{Film, Window};
use std::collections::BTreeMap;

/// Header attributes that must agree between the parts of one render: the same scene and
/// settings; only the sample range, the window and the counts differ.
pub const SAME_RENDER: [&str; 10] = [
    "radiant:scene_hash",
    "radiant:seed",
    "radiant:max_depth",
    "radiant:estimator",
    "radiant:sampler",
    "radiant:rr_depth",
    "radiant:mirror_sampling",
    "radiant:version",
    // A part of an adaptive render: the mean its shares split, and how its pilot was taken.
    "radiant:adaptive",
    "radiant:adaptive_spp",
];

/// What a part of an adaptive render past its pilot records of the pilot it was allocated
/// from (`Film::moments_hash`): parts allocated from different pilots do not merge.
pub const PILOT_HASH: &str = "radiant:pilot_hash";

/// `PILOT_HASH`'s value for the pilot `film`.
pub fn pilot_hash(film: &Film) -> String {
    format!("{:016x}", film.moments_hash())
}

/// One part: the sample indices `range.0..range.1` it holds, the header attributes that say
/// how it was made (as in its file: `radiant:seed`, ...), a name for messages (its file), the
/// image's size and the part's window, and its film (exact sums), read only when the merge
/// adds it: a farm's parts by samples are each a whole image's film, and the merge holds one of
/// them at a time besides the image it builds.
pub struct Part {
    pub name: String,
    pub range: (u32, u32),
    pub header: BTreeMap<String, String>,
    pub size: (u32, u32),
    pub window: Window,
    pub film: Box<dyn FnOnce() -> Result<Film, MergeError>>,
}

impl Part {
    /// A part whose film is already in memory.
    pub fn of_film(name: &str, range: (u32, u32), header: BTreeMap<String, String>, film: Film) -> Part {
        let (size, window) = ((film.width, film.height), film.window);
        Part { name: name.into(), range, header, size, window, film: Box::new(move || Ok(film)) }
    }

    /// Reads the film, which must be of the image and window the header gave.
    fn load(self) -> Result<Film, MergeError> {
        let (name, size, window) = (self.name, self.size, self.window);
        let film = (self.film)()?;
        if ((film.width, film.height), film.window) != (size, window) {
            return Err(MergeError(format!("{name}: its pixels are not of the image and window its header gives")));
        }
        Ok(film)
    }
}

/// The joined image: the film, its sample range, the first part's header, and how many windows
/// it was joined from.
pub struct Merged {
    pub film: Film,
    pub range: (u32, u32),
    pub header: BTreeMap<String, String>,
    pub windows: usize,
}

impl Merged {
    /// Refuses a merge that holds other samples than `want` (a farm's last part missing, say:
    /// a range that merely ends early is otherwise a valid image of fewer samples).
    pub fn check_samples(&self, want: (u32, u32)) -> Result<(), MergeError> {
        let (a, b) = self.range;
        let missing =
            |x: u32, y: u32| Err(MergeError(format!("samples {x}..{y} are missing: the parts hold {a}..{b}")));
        if want.0 < a {
            return missing(want.0, a.min(want.1));
        }
        if b < want.1 {
            return missing(b.max(want.0), want.1);
        }
        if (a, b) != want {
            return Err(MergeError(format!(
                "the parts hold samples {a}..{b}, more than the {}..{} asked for",
                want.0, want.1
            )));
        }
        Ok(())
    }
}

/// Why parts do not join into one image (always the user's files, never a failure of radiant).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct MergeError(pub String);

/// Joins `parts` (in any order) into one image, refusing parts of different renders, samples
/// that overlap or are missing, windows that overlap, leave pixels out or differ in samples.
pub fn merge(parts: Vec<Part>) -> Result<Merged, MergeError> {
    let err = |m: String| Err(MergeError(m));
    let Some(first) = parts.first() else { return err("no parts to merge".into()) };
    for p in &parts[1..] {
        for key in SAME_RENDER {
            let (a, b) = (first.header.get(key), p.header.get(key));
            if a != b {
                return err(format!(
                    "{} and {} differ in {key} ({} vs {}): they are not parts of one render",
                    first.name,
                    p.name,
                    a.map_or("none", |v| v.as_str()),
                    b.map_or("none", |v| v.as_str())
                ));
            }
        }
        if p.size != first.size {
            return err(format!("{} and {} differ in image size", first.name, p.name));
        }
    }
    let allocated: Vec<(&str, &str)> =
        parts.iter().filter_map(|p| Some((p.name.as_str(), p.header.get(PILOT_HASH)?.as_str()))).collect();
    if let Some(&(a, hash)) = allocated.first() {
        if let Some((b, other)) = allocated.iter().find(|(_, h)| *h != hash) {
            return err(format!(
                "{a} and {b} were allocated from different pilots ({PILOT_HASH} {hash} vs {other}): they are not parts of one render"
            ));
        }
    }
    let allocated = allocated.first().map(|&(a, h)| (a.to_string(), h.to_string()));
    let header = first.header.clone();
    let size = first.size;
    let mut by_window: BTreeMap<Window, Vec<Part>> = BTreeMap::new();
    for p in parts {
        by_window.entry(p.window).or_default().push(p);
    }
    // Each window: its parts' sample ranges must follow one another exactly. Everything is
    // checked from the headers before any film is read.
    let mut windows = Vec::new();
    for (window, mut group) in by_window {
        group.sort_by_key(|p| p.range);
        for w in group.windows(2) {
            let ((_, a_end), (b_start, _)) = (w[0].range, w[1].range);
            let (a, b) = (&w[0].name, &w[1].name);
            if b_start < a_end {
                return err(format!("{a} and {b} overlap in samples {b_start}..{a_end}"));
            }
            if b_start > a_end {
                return err(format!("samples {a_end}..{b_start} are missing between {a} and {b}"));
            }
        }
        let range = (group[0].range.0, group[group.len() - 1].range.1);
        windows.push((window, range, group[0].name.clone(), group));
    }
    // The windows: the same samples each, no pixel twice, no pixel missing.
    let (w0, r0, n0, _) = &windows[0];
    for (w, r, n, _) in &windows[1..] {
        if r != r0 {
            return err(format!(
                "window {w0} ({n0}...) has samples {}..{} but window {w} ({n}...) has {}..{}: every window needs the same samples",
                r0.0, r0.1, r.0, r.1
            ));
        }
    }
    for (i, (a, _, na, _)) in windows.iter().enumerate() {
        for (b, _, nb, _) in &windows[i + 1..] {
            if a.overlaps(b) {
                return err(format!("{na} (window {a}) and {nb} (window {b}) overlap in pixels {}", a.intersect(b)));
            }
        }
    }
    let bounds = windows.iter().fold(*w0, |u, (w, ..)| u.union(w));
    let covered: u64 = windows.iter().map(|(w, ..)| w.area()).sum();
    if covered != bounds.area() {
        return err(format!(
            "the parts' windows cover {covered} of the {} pixels of {bounds}: pixels are missing",
            bounds.area()
        ));
    }
    let (range, count) = (*r0, windows.len());
    // Each window's parts read one at a time and added up, then put in place.
    let mut film: Option<Film> = None;
    for (_, _, _, group) in windows {
        let mut group = group.into_iter();
        let mut sum = group.next().expect("a window has a part").load()?;
        for p in group {
            sum.add_film(&p.load()?);
        }
        // One window (parts by samples alone): its sum is the image.
        if count == 1 {
            film = Some(sum);
            break;
        }
        let image = film.get_or_insert_with(|| {
            let zero = vec![[0; super::CHANNELS]; bounds.area() as usize];
            Film::from_sums(size.0, size.1, bounds, sum.spp, 0, sum.layer_names().clone(), zero)
                .expect("the union of windows inside the image lies inside it")
        });
        image.paste(&sum);
    }
    let film = film.expect("a merge has a window");
    // The whole pilot merged with parts past it must be the pilot they were allocated from.
    if let (Some((a, want)), true) = (&allocated, film.window == Window::full(film.width, film.height)) {
        let hash = pilot_hash(&film);
        if !film.moments.is_empty() && *want != hash {
            return err(format!(
                "{a} was allocated from another pilot ({PILOT_HASH} {want}) than the one merged with it ({hash})"
            ));
        }
    }
    Ok(Merged { film, range, header, windows: count })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::film::{TileSums, LAYERS};
    use crate::Color;

    const NAMES: [&str; LAYERS] = ["a", "b", "c"];

    /// A part of a 4×3 image: pixel values that depend on the pixel and the sample index, so
    /// any sample counted twice, lost or put in the wrong pixel changes the sums.
    fn part(name: &str, range: (u32, u32), window: Window) -> Part {
        let header =
            [("radiant:seed", "1"), ("radiant:version", "x")].map(|(k, v)| (k.to_string(), v.to_string())).into();
        Part::of_film(name, range, header, film(range, window))
    }

    fn film(range: (u32, u32), window: Window) -> Film {
        let mut film = Film::cropped(4, 3, window, NAMES);
        let mut t = TileSums::new(0, 0, 4, 3);
        for s in range.0..range.1 {
            for i in 0..12 {
                let v = (i as f32 + 1.0) * 0.37 + s as f32 * 0.011;
                t.add(i, &[Color::splat(v), Color::splat(v * 0.5), Color::splat(1.0 / (v + s as f32))]);
            }
        }
        film.merge(&t);
        film.spp = range.1 - range.0;
        film
    }

    fn full() -> Window {
        Window::full(4, 3)
    }

    #[test]
    fn parts_by_samples_and_by_window_join_to_one_render_bit_for_bit() {
        let whole = film((0, 9), full());
        let left = Window { x0: 0, y0: 0, x1: 1, y1: 3 };
        let right = Window { x0: 1, y0: 0, x1: 4, y1: 3 };
        // Left window split in samples 0..2, 2..9; right window one part; given out of order.
        let parts = vec![part("l2", (2, 9), left), part("r", (0, 9), right), part("l1", (0, 2), left)];
        let m = merge(parts).unwrap();
        assert_eq!((m.range, m.windows, m.film.spp), ((0, 9), 2, 9));
        assert_eq!(m.film.window, full());
        assert_eq!(m.film.sums(), whole.sums());
    }

    #[test]
    fn missing_and_overlapping_samples_are_refused_with_the_range() {
        let e = merge(vec![part("a.exr", (0, 4), full()), part("b.exr", (6, 9), full())]).err().unwrap();
        assert_eq!(e.0, "samples 4..6 are missing between a.exr and b.exr");
        let e = merge(vec![part("a.exr", (0, 5), full()), part("b.exr", (4, 9), full())]).err().unwrap();
        assert_eq!(e.0, "a.exr and b.exr overlap in samples 4..5");
    }

    #[test]
    fn windows_that_leave_pixels_out_or_overlap_are_refused() {
        let a = Window { x0: 0, y0: 0, x1: 2, y1: 3 };
        let gap = Window { x0: 3, y0: 0, x1: 4, y1: 3 };
        let e = merge(vec![part("a", (0, 3), a), part("b", (0, 3), gap)]).err().unwrap();
        assert!(e.0.contains("pixels are missing"), "{}", e.0);
        let over = Window { x0: 1, y0: 0, x1: 4, y1: 3 };
        let e = merge(vec![part("a", (0, 3), a), part("b", (0, 3), over)]).err().unwrap();
        assert!(e.0.contains("overlap in pixels 1,0,2,3"), "{}", e.0);
        let e = merge(vec![part("a", (0, 3), a), part("b", (0, 4), Window { x0: 2, ..over })]).err().unwrap();
        assert!(e.0.contains("every window needs the same samples"), "{}", e.0);
    }

    #[test]
    fn a_missing_last_part_is_caught_by_the_expected_range() {
        let m = merge(vec![part("a", (0, 3), full()), part("b", (3, 6), full())]).unwrap();
        assert!(m.check_samples((0, 6)).is_ok());
        assert_eq!(m.check_samples((0, 9)).err().unwrap().0, "samples 6..9 are missing: the parts hold 0..6");
        assert_eq!(
            m.check_samples((0, 4)).err().unwrap().0,
            "the parts hold samples 0..6, more than the 0..4 asked for"
        );
        let late = merge(vec![part("b", (3, 6), full())]).unwrap();
        assert_eq!(late.check_samples((0, 6)).err().unwrap().0, "samples 0..3 are missing: the parts hold 3..6");
    }

    #[test]
    fn parts_allocated_from_different_pilots_are_refused() {
        let (mut a, mut b) = (part("a", (4, 6), full()), part("b", (6, 9), full()));
        a.header.insert(PILOT_HASH.into(), "01".into());
        b.header.insert(PILOT_HASH.into(), "02".into());
        let e = merge(vec![a, b]).err().unwrap();
        assert!(e.0.contains("were allocated from different pilots"), "{}", e.0);
        // With the pilot itself: its moments must hash to what the parts were allocated from.
        let mut moments = film((0, 4), full());
        moments.moments = vec![[1; crate::film::MOMENTS]; 12];
        let pilot = Part::of_film("pilot", (0, 4), part("pilot", (0, 4), full()).header, moments);
        let mut c = part("c", (4, 9), full());
        c.header.insert(PILOT_HASH.into(), "01".into());
        let e = merge(vec![pilot, c]).err().unwrap();
        assert!(e.0.contains("c was allocated from another pilot"), "{}", e.0);
    }

    #[test]
    fn parts_of_another_render_are_refused() {
        let mut b = part("b", (3, 6), full());
        b.header.insert("radiant:seed".into(), "2".into());
        let e = merge(vec![part("a", (0, 3), full()), b]).err().unwrap();
        assert_eq!(e.0, "a and b differ in radiant:seed (1 vs 2): they are not parts of one render");
    }
}
