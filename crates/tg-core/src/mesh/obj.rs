//! Wavefront OBJ: the geometry statements (`v`, `f`), everything else accepted.
//!
//! Our own parser rather than `tobj`: `tobj::LoadError` is a bare enum with no line
//! number, so it cannot say where a file is wrong, and it builds per-material
//! models with texture and normal arrays we do not need. Here: `v x y z [w]`
//! (trailing colours ignored), `f`/`fo` with `i`, `i/j`, `i//k`, `i/j/k` corners,
//! negative (relative) indices, polygons of any size >= 3; `vt`, `vn`, `vp`, `g`,
//! `o`, `s`, `usemtl`, `mtllib`, `l`, `p` and any other statement are skipped
//! (lines and points carry no surface). `#` comments and `\` line continuations
//! are handled. A positive index may refer to a vertex defined later in the file;
//! it is checked once the whole file is read.

use super::off::{Lines, push_face, push_position, strip_comment, utf8_text};
use super::{Location, ParseError, PolygonSoup};

pub(crate) fn parse(bytes: &[u8]) -> Result<PolygonSoup, ParseError> {
    let text = utf8_text(bytes, 0)?;
    if text.trim_ascii().is_empty() {
        return Err(ParseError::new(Location::File, "file is empty"));
    }
    let mut state = State::default();
    let mut lines = Lines::new(text, 0);
    // Holds a statement continued over several lines with `\`; empty otherwise.
    let mut joined = String::new();
    while let Some((no, raw)) = lines.next() {
        let line = strip_comment(raw);
        let Some(head) = line.trim_ascii_end().strip_suffix('\\') else {
            state.statement(line, no)?;
            continue;
        };
        joined.clear();
        joined.push_str(head);
        loop {
            let Some((_, next)) = lines.next() else { break };
            let next = strip_comment(next);
            joined.push(' ');
            match next.trim_ascii_end().strip_suffix('\\') {
                Some(more) => joined.push_str(more),
                None => {
                    joined.push_str(next);
                    break;
                }
            }
        }
        // Errors name the line the statement starts on.
        state.statement(&joined, no)?;
    }
    state.finish()
}

#[derive(Default)]
struct State {
    soup: PolygonSoup,
    corners: Vec<u32>,
    /// The largest 0-based index seen that was not yet defined, and its line.
    forward: Option<(u32, usize)>,
}

impl State {
    fn statement(&mut self, line: &str, no: usize) -> Result<(), ParseError> {
        let mut toks = line.split_ascii_whitespace();
        match toks.next() {
            Some("v") => {
                let p = super::off::point3(&mut toks, no)?;
                push_position(&mut self.soup, p, Location::Line(no))
            }
            Some("f" | "fo") => self.face(toks, no),
            // Texture/normal data, grouping, materials, lines, points, free-form
            // geometry: nothing of it describes the surface we need.
            _ => Ok(()),
        }
    }

    fn face<'a>(
        &mut self,
        toks: impl Iterator<Item = &'a str>,
        no: usize,
    ) -> Result<(), ParseError> {
        let defined = self.soup.positions.len() as i64;
        self.corners.clear();
        for tok in toks {
            let vertex = tok.split('/').next().unwrap_or("");
            let v: i64 = vertex.parse().map_err(|_| {
                ParseError::new(
                    Location::Line(no),
                    format!("face corner '{tok}' does not start with a vertex index"),
                )
            })?;
            let index = match v {
                0 => {
                    return Err(ParseError::new(
                        Location::Line(no),
                        "face corner index 0: OBJ indices start at 1 (or are negative)",
                    ));
                }
                // Relative to the vertices defined so far: -1 is the last one.
                v if v < 0 => defined.checked_add(v).filter(|&i| i >= 0).ok_or_else(|| {
                    ParseError::new(
                        Location::Line(no),
                        format!(
                            "relative index {v} reaches before the first vertex \
                             (only {defined} defined so far)"
                        ),
                    )
                })?,
                v => v - 1,
            };
            let index = u32::try_from(index).map_err(|_| {
                ParseError::new(
                    Location::Line(no),
                    format!("vertex index {v} is larger than any mesh can have"),
                )
            })?;
            if i64::from(index) >= defined && self.forward.is_none_or(|(m, _)| index > m) {
                self.forward = Some((index, no));
            }
            self.corners.push(index);
        }
        if self.corners.len() < 3 {
            return Err(ParseError::new(
                Location::Line(no),
                format!(
                    "face has {} corners; a face needs at least 3 (use 'l' for lines)",
                    self.corners.len()
                ),
            ));
        }
        push_face(&mut self.soup, &self.corners, Location::Line(no))
    }

    fn finish(self) -> Result<PolygonSoup, ParseError> {
        let n = self.soup.positions.len();
        if let Some((index, no)) = self.forward
            && index as usize >= n
        {
            return Err(ParseError::new(
                Location::Line(no),
                format!(
                    "face refers to vertex {}, but the file defines only {n} vertices",
                    u64::from(index) + 1
                ),
            ));
        }
        if self.soup.face_count() == 0 {
            return Err(ParseError::new(
                Location::File,
                format!("no faces ('f' lines) in the file ({n} vertices)"),
            ));
        }
        Ok(self.soup)
    }
}
