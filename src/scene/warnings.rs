//! Loading notes a person can read: one line per file and kind of problem (how many faces,
//! the worst case, the first one, what radiant did about it), each case in full on request.
//! A real model can have tens of thousands of non-planar quads; one line each would drown
//! the warning that matters.

use std::collections::BTreeMap;

/// What went wrong with a face, and how badly (the number `worst` compares).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Problem {
    /// A quad off its plane by `deviation` of its diagonal.
    NonPlanarQuad { deviation: f64 },
    /// A quad whose corner `reflex` (0-based) points inward.
    ConcaveQuad { reflex: usize },
    /// A face with a zero or non-finite vertex normal.
    BadNormals,
}

impl Problem {
    /// Where problems of one kind group, in the order their lines print.
    fn kind(&self) -> u8 {
        match self {
            Problem::NonPlanarQuad { .. } => 0,
            Problem::ConcaveQuad { .. } => 1,
            Problem::BadNormals => 2,
        }
    }
}

/// One face's problem: the file, the face (e.g. "face 12 (object 'body')") and what it was.
#[derive(Clone, Debug, PartialEq)]
pub struct Warning {
    pub path: String,
    pub item: String,
    pub problem: Problem,
}

impl Warning {
    /// The case alone, as `--verbose` lists it.
    pub fn line(&self) -> String {
        let (path, item) = (&self.path, &self.item);
        match self.problem {
            Problem::NonPlanarQuad { deviation } => format!(
                "{path}: {item}: quad is not planar (off its plane by {deviation:.1e} of its diagonal); split into two triangles"
            ),
            Problem::ConcaveQuad { reflex } => {
                format!("{path}: {item}: quad is concave at vertex {reflex}; split into two triangles")
            }
            Problem::BadNormals => {
                format!("{path}: {item}: a vertex normal is zero or not finite; the face is shaded flat")
            }
        }
    }
}

/// Every problem found while loading a scene, with how many quads each file offered (the
/// "of N" in a summary).
#[derive(Clone, Debug, Default)]
pub struct Warnings {
    cases: Vec<Warning>,
    quads: BTreeMap<String, usize>,
}

impl Warnings {
    pub fn push(&mut self, path: &str, item: &str, problem: Problem) {
        self.cases.push(Warning { path: path.to_string(), item: item.to_string(), problem });
    }

    /// Counts a four-vertex face of `path`, kept or not.
    pub fn count_quad(&mut self, path: &str) {
        *self.quads.entry(path.to_string()).or_default() += 1;
    }

    pub fn is_empty(&self) -> bool {
        self.cases.is_empty()
    }

    pub fn len(&self) -> usize {
        self.cases.len()
    }

    /// Every case, in the order found.
    pub fn cases(&self) -> &[Warning] {
        &self.cases
    }

    /// One line per file and kind of problem, in the order each first occurs.
    pub fn summary(&self) -> Vec<String> {
        let mut groups: Vec<((&str, u8), Vec<&Warning>)> = Vec::new();
        for w in &self.cases {
            let key = (w.path.as_str(), w.problem.kind());
            match groups.iter_mut().find(|(k, _)| *k == key) {
                Some((_, g)) => g.push(w),
                None => groups.push((key, vec![w])),
            }
        }
        groups.into_iter().map(|((path, _), g)| self.group_line(path, &g)).collect()
    }

    /// The lines to show: the summary, or with `verbose` every case.
    pub fn lines(&self, verbose: bool) -> Vec<String> {
        if verbose {
            self.cases.iter().map(Warning::line).collect()
        } else {
            self.summary()
        }
    }

    fn group_line(&self, path: &str, g: &[&Warning]) -> String {
        let quads = self.quads.get(path).copied().unwrap_or(g.len()).max(g.len());
        let (n, of) = (thousands(g.len()), thousands(quads));
        let (verb, each) = if g.len() == 1 { ("is", "it is") } else { ("are", "each is") };
        let first = &g[0].item;
        match g[0].problem {
            Problem::NonPlanarQuad { .. } => {
                let worst = g
                    .iter()
                    .filter_map(|w| match w.problem {
                        Problem::NonPlanarQuad { deviation } => Some(deviation),
                        _ => None,
                    })
                    .fold(0.0f64, f64::max);
                format!(
                    "{path}: {n} of {of} quads {verb} not planar (up to {worst:.1e} of their diagonal, first: {first}); {each} split into two triangles"
                )
            }
            Problem::ConcaveQuad { .. } => {
                format!("{path}: {n} of {of} quads {verb} concave (first: {first}); {each} split into two triangles")
            }
            Problem::BadNormals => {
                let (faces, they) = if g.len() == 1 { ("face has", "it is") } else { ("faces have", "they are") };
                format!("{path}: {n} {faces} a zero or non-finite vertex normal (first: {first}); {they} shaded flat")
            }
        }
    }
}

/// 32207 → "32,207" (indicatif's grouping, as the progress bar counts).
fn thousands(n: usize) -> String {
    indicatif::HumanCount(n as u64).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thousands_groups_digits_in_threes() {
        assert_eq!(thousands(0), "0");
        assert_eq!(thousands(999), "999");
        assert_eq!(thousands(1000), "1,000");
        assert_eq!(thousands(32207), "32,207");
        assert_eq!(thousands(1234567), "1,234,567");
    }

    #[test]
    fn summary_has_one_line_per_file_and_kind_with_count_worst_and_first() {
        let mut w = Warnings::default();
        for i in 0..10 {
            w.count_quad("a.obj");
            w.push(
                "a.obj",
                &format!("face {}", i + 1),
                Problem::NonPlanarQuad { deviation: 0.01 * (i % 4) as f64 + 0.01 },
            );
        }
        w.count_quad("a.obj");
        w.push("a.obj", "face 11", Problem::ConcaveQuad { reflex: 2 });
        w.count_quad("a.obj");
        w.count_quad("b.obj");
        w.push("b.obj", "face 3", Problem::NonPlanarQuad { deviation: 0.5 });
        let s = w.summary();
        assert_eq!(s.len(), 3, "{s:?}");
        assert_eq!(
            s[0],
            "a.obj: 10 of 12 quads are not planar (up to 4.0e-2 of their diagonal, first: face 1); each is split into two triangles"
        );
        assert_eq!(s[1], "a.obj: 1 of 12 quads is concave (first: face 11); it is split into two triangles");
        assert!(s[2].starts_with("b.obj: 1 of 1 quads is not planar (up to 5.0e-1"), "{}", s[2]);
        assert_eq!(w.lines(true).len(), 12);
        assert!(w.lines(true)[10].contains("face 11: quad is concave at vertex 2"));
    }
}
