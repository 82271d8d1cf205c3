//! A walkthrough: one row per frame of a CSV file, the camera's eye and look-at point and,
//! optionally, where the scene's one point light is. `radiant render --frames` and
//! `radiant rrf render --frames` render one image per row.
//!
//! ```text
//! eye_x,eye_y,eye_z,target_x,target_y,target_z,light_x,light_y,light_z
//! 278,273,-800,278,273,0,278,450,280
//! ```
//!
//! The header names the columns (the light's three are optional, all or none); `#` starts a
//! comment line. Read through the `csv` crate (quoting, line endings, positions).

use super::{Scene, SceneError};
use glam::Vec3A;
use std::path::Path;

/// Column names, in the order a file must give them.
pub const COLUMNS: [&str; 9] =
    ["eye_x", "eye_y", "eye_z", "target_x", "target_y", "target_z", "light_x", "light_y", "light_z"];

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// The frame's line in its file (for messages).
    pub line: u64,
    pub eye: Vec3A,
    pub target: Vec3A,
    pub light: Option<Vec3A>,
}

impl Frame {
    /// `scene` seen from this frame's camera (up and field of view unchanged), its point light
    /// moved where the frame says.
    pub fn apply(&self, scene: &Scene) -> Scene {
        let mut s = scene.clone();
        s.camera.position = self.eye;
        s.camera.look_at = self.target;
        if let (Some(p), Some(l)) = (self.light, s.point_lights.first_mut()) {
            l.position = p;
        }
        s
    }
}

/// Reads a frames file for a scene whose camera's up vector is `up`.
pub fn read_frames(path: &Path, up: Vec3A) -> Result<Vec<Frame>, SceneError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io { path: shown.clone(), source })?;
    parse_frames(&text, &shown, up)
}

/// Frames from CSV text. Every row is checked: a number that does not parse or is not finite,
/// a row with a wrong count, an eye on its own look-at point, or a view along `up` (the scene
/// camera's: no image plane) is refused with its line; `shown` names the file in messages.
pub fn parse_frames(text: &str, shown: &str, up: Vec3A) -> Result<Vec<Frame>, SceneError> {
    let invalid = |line: u64, message: String| SceneError::Invalid {
        path: shown.to_string(),
        item: format!("line {line}"),
        message,
    };
    // Comment lines are dropped here rather than by the csv reader, whose line numbers would
    // then skip them; `lines[k]` is the file line of the kept text's line k + 1.
    let (mut kept, mut lines) = (String::new(), Vec::new());
    for (i, l) in text.lines().enumerate() {
        if !l.trim_start().starts_with('#') {
            kept.push_str(l);
            kept.push('\n');
            lines.push(i as u64 + 1);
        }
    }
    let mut reader = csv::ReaderBuilder::new().trim(csv::Trim::All).flexible(true).from_reader(kept.as_bytes());
    let header: Vec<String> = reader
        .headers()
        .map_err(|e| invalid(1, format!("cannot read the header: {e}")))?
        .iter()
        .map(str::to_string)
        .collect();
    let line_of = |pos: Option<&csv::Position>| {
        let k = pos.map_or(1, |p| p.line()) as usize;
        lines.get(k.saturating_sub(1)).copied().unwrap_or(1)
    };
    let want6 = &COLUMNS[..6];
    let with_light = match header.len() {
        6 if header == want6 => false,
        9 if header == COLUMNS => true,
        _ => {
            return Err(invalid(
                lines.first().copied().unwrap_or(1),
                format!(
                    "the header is '{}'; it must be '{}' (the last three optional)",
                    header.join(","),
                    COLUMNS.join(",")
                ),
            ))
        }
    };
    let mut frames = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| invalid(line_of(e.position()), e.to_string()))?;
        let line = line_of(record.position());
        if record.len() != header.len() {
            return Err(invalid(line, format!("{} values; the header names {}", record.len(), header.len())));
        }
        let mut v = [0.0f32; 9];
        for (k, field) in record.iter().enumerate() {
            v[k] = field
                .parse::<f32>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| invalid(line, format!("{}: '{field}' is not a finite number", header[k])))?;
        }
        let eye = Vec3A::new(v[0], v[1], v[2]);
        let target = Vec3A::new(v[3], v[4], v[5]);
        if (target - eye).length_squared() == 0.0 {
            return Err(invalid(line, format!("the eye {eye} is its own target: the camera has no direction")));
        }
        if (target - eye).normalize().cross(up.normalize()).length() < 1e-6 {
            return Err(invalid(line, format!("the camera looks along its up vector {up}: it has no image plane")));
        }
        let light = with_light.then(|| Vec3A::new(v[6], v[7], v[8]));
        frames.push(Frame { line, eye, target, light });
    }
    if frames.is_empty() {
        return Err(invalid(1, "no frames: the file has a header and no rows".into()));
    }
    Ok(frames)
}

/// The output of frame `i`: `walk.exr` → `walk_0007.exr` (four digits, more if needed).
pub fn frame_path(path: &Path, i: usize) -> std::path::PathBuf {
    let stem = path.file_stem().map_or("frame".into(), |s| s.to_string_lossy().into_owned());
    let ext = path.extension().map_or(String::new(), |e| format!(".{}", e.to_string_lossy()));
    path.with_file_name(format!("{stem}_{i:04}{ext}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_parse_with_and_without_the_light() {
        let f =
            parse_frames("eye_x,eye_y,eye_z,target_x,target_y,target_z\n# a comment\n1,2,3, 4,5,6\n", "f", Vec3A::Y)
                .unwrap();
        assert_eq!(
            f,
            vec![Frame { line: 3, eye: Vec3A::new(1.0, 2.0, 3.0), target: Vec3A::new(4.0, 5.0, 6.0), light: None }]
        );
        let f = parse_frames(&format!("{}\n0,0,0,0,0,1,7,8,9\n0,0,0,1,0,0,7,8,9\n", COLUMNS.join(",")), "f", Vec3A::Y)
            .unwrap();
        assert_eq!((f.len(), f[1].line, f[1].light), (2, 3, Some(Vec3A::new(7.0, 8.0, 9.0))));
    }

    #[test]
    fn a_bad_row_is_refused_with_its_line() {
        let head = COLUMNS.join(",");
        let msg = |text: &str| parse_frames(text, "walk.csv", Vec3A::Y).unwrap_err().to_string();
        assert_eq!(
            msg(&format!("{head}\n0,0,0,0,0,1,1,1,1\n0,0,0,0,x,1,1,1,1\n")),
            "walk.csv: line 3: target_y: 'x' is not a finite number"
        );
        assert_eq!(msg(&format!("{head}\n0,0,0,0,0,1,1,1\n")), "walk.csv: line 2: 8 values; the header names 9");
        assert_eq!(
            msg(&format!("{head}\n0,0,0,0,0,1,1,1,inf\n")),
            "walk.csv: line 2: light_z: 'inf' is not a finite number"
        );
        assert!(msg(&format!("{head}\n1,2,3,1,2,3,0,0,0\n")).starts_with("walk.csv: line 2: the eye"));
        assert!(msg(&format!("{head}\n0,0,0,0,0,1,0,0,0\n1,2,3,1,9,3,0,0,0\n"))
            .starts_with("walk.csv: line 3: the camera looks along"));
        assert!(
            msg("x,y,z\n1,2,3\n").starts_with("walk.csv: line 1: the header is 'x,y,z'"),
            "{}",
            msg("x,y,z\n1,2,3\n")
        );
        assert_eq!(msg(&format!("{head}\n")), "walk.csv: line 1: no frames: the file has a header and no rows");
    }

    #[test]
    fn frame_paths_are_numbered() {
        assert_eq!(frame_path(Path::new("out/walk.exr"), 7), Path::new("out/walk_0007.exr"));
        assert_eq!(frame_path(Path::new("walk.png"), 12345), Path::new("walk_12345.png"));
    }
}
