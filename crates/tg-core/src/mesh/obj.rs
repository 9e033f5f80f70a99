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
use super::{Location, ParseError, PolygonSoup, TriMesh};

/// The mesh as Wavefront OBJ text (`v` and 1-based `f` lines), which every mesh tool reads.
pub fn write_obj(tri: &TriMesh) -> String {
    use std::fmt::Write as _;
    let mut s = String::with_capacity(tri.vertices.len() * 64 + tri.triangles.len() * 24);
    // Writing into a String cannot fail, so the fmt::Results carry nothing.
    for v in &tri.vertices {
        let _ = writeln!(s, "v {} {} {}", v.x, v.y, v.z);
    }
    for t in &tri.triangles {
        let _ = writeln!(s, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    s
}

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
        for (_, next) in lines.by_ref() {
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

#[cfg(test)]
mod tests {
    use std::fmt::Write as _;

    use proptest::prelude::*;

    use super::*;
    use crate::mesh::off::tests::{soup_strategy, tokenish};

    fn faces(s: &PolygonSoup) -> Vec<Vec<u32>> {
        s.faces().map(<[u32]>::to_vec).collect()
    }

    fn err_at(text: &str) -> ParseError {
        parse(text.as_bytes()).expect_err("should be rejected")
    }

    #[test]
    fn all_corner_forms_and_statements() {
        let text = "# exported\nmtllib box.mtl\no box\ng side\ns 1\nusemtl red\n\
            v 0 0 0\nv 1 0 0 1.0\nv 1 1 0 0.5 0.5 0.5\nv 0 1 0 1 0.2 0.3 0.4\n\
            vt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\nvp 0.5\n\
            f 1 2 3\nf 1/1 3/3 4/2\nf 1//1 2//1 3//1 4//1\nf 4/3/1 3/2/1 1/1/1\n\
            l 1 2\np 3\ns off\n";
        let s = parse(text.as_bytes()).unwrap();
        assert_eq!(s.positions.len(), 4);
        assert_eq!(s.positions[2], [1.0, 1.0, 0.0]);
        assert_eq!(
            faces(&s),
            vec![
                vec![0, 1, 2],
                vec![0, 2, 3],
                vec![0, 1, 2, 3],
                vec![3, 2, 0]
            ]
        );
    }

    #[test]
    fn negative_indices_are_relative_to_the_vertices_so_far() {
        let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 0 0 1\nf -4/-1 -1 -2//-1\n";
        let s = parse(text.as_bytes()).unwrap();
        assert_eq!(faces(&s), vec![vec![0, 1, 2], vec![0, 3, 2]]);
    }

    #[test]
    fn forward_references_resolve_at_the_end() {
        let s = parse(b"f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n").unwrap();
        assert_eq!(faces(&s), vec![vec![0, 1, 2]]);
        let e = err_at("v 0 0 0\nv 1 0 0\nf 1 2 9\nv 0 1 0\nf 1 2 3\n");
        assert_eq!(e.location, Location::Line(3), "{e}");
        assert!(e.message.contains("vertex 9"), "{e}");
    }

    #[test]
    fn written_obj_parses_back_to_the_same_mesh() {
        let tri = crate::objects::uv_sphere(nalgebra::Point3::new(0.1, -0.2, 0.3), 0.05, 12, 6);
        let soup = parse(write_obj(&tri).as_bytes()).unwrap();
        assert_eq!(soup.positions.len(), tri.vertices.len());
        for (a, b) in soup.positions.iter().zip(&tri.vertices) {
            assert_eq!(*a, [b.x, b.y, b.z]);
        }
        let faces = faces(&soup);
        assert_eq!(faces.len(), tri.triangles.len());
        for (f, t) in faces.iter().zip(&tri.triangles) {
            assert_eq!(f.as_slice(), t.as_slice());
        }
    }

    #[test]
    fn continuation_lines_and_crlf() {
        let text = "v 0 0 0\r\nv 1 \\\r\n 0 0\r\nv 0 1 0\r\nf 1 \\\n2 \\\n3\r\nf 3 2 1 # back\r\n";
        let s = parse(text.as_bytes()).unwrap();
        assert_eq!(s.positions[1], [1.0, 0.0, 0.0]);
        assert_eq!(faces(&s), vec![vec![0, 1, 2], vec![2, 1, 0]]);
        // An error in a continued statement names the line it starts on.
        let e = err_at("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 \\\n2 \\\n7\n");
        assert_eq!(e.location, Location::Line(4), "{e}");
    }

    #[test]
    fn non_finite_or_missing_coordinates_name_their_line() {
        for bad in ["nan", "inf", "-1e999"] {
            let e = err_at(&format!("v 0 0 0\nv 1 0 0\nv 0 {bad} 0\nf 1 2 3\n"));
            assert_eq!(e.location, Location::Line(3), "{bad}: {e}");
        }
        let e = err_at("v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n");
        assert_eq!(e.location, Location::Line(2), "{e}");
        assert!(e.message.contains("2 coordinates"), "{e}");
    }

    #[test]
    fn bad_indices_name_their_line() {
        let base = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
        for (face, needle) in [
            ("f 1 2 0\n", "index 0"),
            ("f 1 2 -4\n", "before the first vertex"),
            ("f 1 2 x\n", "'x'"),
            ("f 1 2 /3\n", "'/3'"),
            ("f 1 2 99999999999\n", "99999999999"),
            ("f 1 2 -9223372036854775808\n", "before the first vertex"),
        ] {
            let e = err_at(&format!("{base}{face}"));
            assert_eq!(e.location, Location::Line(4), "{face}: {e}");
            assert!(e.message.contains(needle), "{face}: {e}");
        }
    }

    #[test]
    fn faces_need_three_corners_but_lines_and_points_are_skipped() {
        let e = err_at("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2\n");
        assert_eq!(e.location, Location::Line(5), "{e}");
        let s = parse(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\np 1\nf 1 2 3\n").unwrap();
        assert_eq!(s.face_count(), 1);
    }

    #[test]
    fn empty_faceless_and_non_utf8_files() {
        assert_eq!(err_at("").location, Location::File);
        assert_eq!(err_at("\n  \n").location, Location::File);
        let e = err_at("# points only\nv 0 0 0\nv 1 0 0\n");
        assert_eq!(e.location, Location::File);
        assert!(e.message.contains("no faces"), "{e}");
        let e = parse(b"v 0 0 0\nv 1 0 0\ng \xc3\x28\nf 1 2 3\n").unwrap_err();
        assert_eq!(e.location, Location::Line(3), "{e}");
    }

    /// A test-only OBJ writer using every corner form and negative indices.
    fn write_soup(s: &PolygonSoup, choices: &[u8]) -> String {
        let mut out = String::from("# test\no t\n");
        // Interleave faces with vertices: each face comes once its corners exist,
        // so relative indices can be used for it.
        let mut written = 0usize;
        let mut pick = choices.iter().cycle();
        for f in s.faces() {
            let need = f.iter().map(|&i| i as usize + 1).max().unwrap_or(0);
            while written < need {
                let p = s.positions[written];
                let _ = writeln!(out, "v {:?} {:?} {:?}", p[0], p[1], p[2]);
                out.push_str("vt 0.5 0.5\nvn 0 0 1\n");
                written += 1;
            }
            out.push_str(if pick.next().unwrap().is_multiple_of(2) {
                "f"
            } else {
                "fo"
            });
            for &i in f {
                let v = if pick.next().unwrap().is_multiple_of(3) {
                    i as i64 - written as i64
                } else {
                    i as i64 + 1
                };
                let _ = match pick.next().unwrap() % 4 {
                    0 => write!(out, " {v}"),
                    1 => write!(out, " {v}/1"),
                    2 => write!(out, " {v}//-1"),
                    _ => write!(out, " {v}/-1/1"),
                };
            }
            out.push('\n');
        }
        for p in &s.positions[written..] {
            let _ = writeln!(out, "v {:?} {:?} {:?}", p[0], p[1], p[2]);
        }
        out
    }

    proptest! {
        #[test]
        fn soups_round_trip(s in soup_strategy(), choices in prop::collection::vec(any::<u8>(), 1..16)) {
            let text = write_soup(&s, &choices);
            let back = parse(text.as_bytes()).map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
            prop_assert_eq!(back, s);
        }

        #[test]
        fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
            let _ = parse(&bytes);
        }

        #[test]
        fn obj_like_text_never_panics(text in tokenish(&["v", "f", "fo", "vt", "l", "g", "\nv", "\nf", "-9223372036854775808"])) {
            if let Ok(s) = parse(text.as_bytes()) {
                let n = s.positions.len() as u32;
                prop_assert!(s.indices.iter().all(|&i| i < n));
                prop_assert!(s.positions.iter().flatten().all(|v| v.is_finite()));
            }
        }
    }
}
