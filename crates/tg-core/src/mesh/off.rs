//! Object File Format (OFF), as the Princeton Shape Benchmark writes it, and its writer.
//!
//! No maintained crate reads OFF with the tolerance real files need, so this is our
//! own. Accepted: `#` comments anywhere (whole-line or trailing), blank lines, the
//! header keyword with the optional `ST`/`C`/`N` prefixes (their extra vertex
//! columns are ignored), on its own line, followed by the counts on the same line,
//! or fused with the first count (`OFF490 518 0`), or absent; a counts line of
//! `vertices faces [edges]`; vertex lines with extra columns (colours, normals);
//! face lines `k i1 .. ik` with trailing colour values; polygons of any size >= 3.
//! Vertex and face records are one per line, as every OFF writer we know emits them.
//!
//! This file also holds the small text helpers the other text parsers share (line
//! and token iteration with line numbers, UTF-8 checking, number parsing, capacity
//! caps), so each of them reports positions the same way.

use std::fmt::Write as _;

use super::{Location, ParseError, PolygonSoup, TriMesh};

/// Shortest possible vertex record: `0 0 0` and a line break.
const MIN_VERTEX_BYTES: u64 = 6;
/// Shortest face record worth a specific error: a count and a line break (a
/// valid face takes at least 8 bytes, but a bad one should get its own message).
const MIN_FACE_BYTES: u64 = 2;

pub(crate) fn parse(bytes: &[u8]) -> Result<PolygonSoup, ParseError> {
    let text = utf8_text(bytes, 0)?;
    let mut lines = Significant(Lines::new(text, 0));
    let Some((first_no, first)) = lines.next() else {
        return Err(ParseError::new(
            Location::File,
            "file is empty (no OFF header, counts or data)",
        ));
    };

    let mut toks = first.split_ascii_whitespace();
    let first_tok = toks.next().unwrap_or("");
    // The counts are either on the header line (after or fused with the keyword),
    // on the next significant line, or the first line itself when the keyword is absent.
    let (counts_no, counts): (usize, Vec<&str>) = match header_keyword(first_tok, first_no)? {
        Some(fused) => {
            let mut c: Vec<&str> = Vec::with_capacity(3);
            if !fused.is_empty() {
                c.push(fused);
            }
            c.extend(toks);
            if c.first() == Some(&"BINARY") {
                return Err(ParseError::new(
                    Location::Line(first_no),
                    "binary OFF is not supported; convert the file to text OFF",
                ));
            }
            if c.is_empty() {
                match lines.next() {
                    Some((n, l)) => (n, l.split_ascii_whitespace().collect()),
                    None => {
                        return Err(ParseError::new(
                            Location::Line(first_no + 1),
                            "file ends after the OFF keyword; expected the counts line \
                             'vertices faces edges'",
                        ));
                    }
                }
            } else {
                (first_no, c)
            }
        }
        None => (first_no, first.split_ascii_whitespace().collect()),
    };
    let (nv, nf) = parse_counts(&counts, counts_no)?;

    let remaining = lines.0.remaining() as u64;
    let needed = nv.checked_mul(MIN_VERTEX_BYTES).and_then(|v| {
        nf.checked_mul(MIN_FACE_BYTES)
            .and_then(|f| v.checked_add(f))
    });
    // The last record may lack its line break, hence the one byte of slack.
    if needed.is_none_or(|n| n > remaining.saturating_add(1)) {
        return Err(ParseError::new(
            Location::Line(counts_no),
            format!(
                "header declares {nv} vertices and {nf} faces, more than the {remaining} \
                 bytes after it can hold (truncated file or wrong counts)"
            ),
        ));
    }
    if nf == 0 {
        return Err(ParseError::new(
            Location::Line(counts_no),
            "header declares 0 faces; a mesh needs at least one face",
        ));
    }
    let nv32 = u32::try_from(nv).map_err(|_| {
        ParseError::new(
            Location::Line(counts_no),
            format!("{nv} vertices are more than the 4294967295 we can index"),
        )
    })?;

    let rem = lines.0.remaining();
    let mut soup = PolygonSoup {
        positions: Vec::with_capacity(capped(nv, rem, MIN_VERTEX_BYTES)),
        indices: Vec::with_capacity(capped(nf.saturating_mul(3), rem, 2)),
        face_ends: Vec::with_capacity(capped(nf, rem, MIN_FACE_BYTES)),
    };

    for read in 0..nv {
        let Some((no, line)) = lines.next() else {
            return Err(truncated(&lines.0, "vertices", read, nv));
        };
        let mut t = line.split_ascii_whitespace();
        soup.positions.push(point3(&mut t, no)?);
    }

    let mut corners: Vec<u32> = Vec::with_capacity(8);
    for read in 0..nf {
        let Some((no, line)) = lines.next() else {
            return Err(truncated(&lines.0, "faces", read, nf));
        };
        let mut t = line.split_ascii_whitespace();
        let k_tok = t.next().unwrap_or("");
        let k: usize = k_tok.parse().map_err(|_| {
            ParseError::new(
                Location::Line(no),
                format!("face should start with its corner count, found '{k_tok}'"),
            )
        })?;
        if k < 3 {
            return Err(ParseError::new(
                Location::Line(no),
                format!("face has {k} corners; a face needs at least 3"),
            ));
        }
        corners.clear();
        for listed in 0..k {
            let Some(tok) = t.next() else {
                return Err(ParseError::new(
                    Location::Line(no),
                    format!("face declares {k} corners but lists only {listed}"),
                ));
            };
            let i: u32 = tok.parse().map_err(|_| {
                ParseError::new(
                    Location::Line(no),
                    format!("face corner '{tok}' is not a vertex index (0-based, non-negative)"),
                )
            })?;
            if i >= nv32 {
                return Err(ParseError::new(
                    Location::Line(no),
                    format!(
                        "face refers to vertex {i}, but there are only {nv} vertices (0-based)"
                    ),
                ));
            }
            corners.push(i);
        }
        // Whatever follows the corners is a per-face colour, which we do not use.
        push_face(&mut soup, &corners, Location::Line(no))?;
    }
    Ok(soup)
}

/// Writes a triangle mesh as text OFF; every coordinate reads back as the same `f64`.
pub fn write_off(tri: &TriMesh) -> String {
    let mut s = String::with_capacity(32 + tri.vertices.len() * 64 + tri.triangles.len() * 24);
    // Writing into a String cannot fail, so the fmt::Results carry nothing.
    let _ = writeln!(s, "OFF\n{} {} 0", tri.vertices.len(), tri.triangles.len());
    for p in &tri.vertices {
        // `{:?}` is the shortest text that parses back to the identical f64.
        let _ = writeln!(s, "{:?} {:?} {:?}", p.x, p.y, p.z);
    }
    for [a, b, c] in &tri.triangles {
        let _ = writeln!(s, "3 {a} {b} {c}");
    }
    s
}

/// Recognises the `[ST][C][N]OFF` keyword; returns what is fused after it, or
/// `None` when the token is a number (the keyword is optional).
fn header_keyword(tok: &str, line: usize) -> Result<Option<&str>, ParseError> {
    if let Some((prefix, rest)) = tok.split_once("OFF").or_else(|| tok.split_once("off")) {
        if prefix.contains(['4', 'n']) {
            return Err(ParseError::new(
                Location::Line(line),
                format!("'{tok}' is a 4-D or n-D OFF variant; only 3-D OFF is supported"),
            ));
        }
        if prefix.chars().all(|c| matches!(c, 'S' | 'T' | 'C' | 'N')) {
            return Ok(Some(rest));
        }
    }
    if tok.starts_with(|c: char| c.is_ascii_digit()) {
        return Ok(None);
    }
    Err(ParseError::new(
        Location::Line(line),
        format!("expected the OFF header keyword or the counts line, found '{tok}'"),
    ))
}

/// Reads `vertices faces [edges]`.
fn parse_counts(counts: &[&str], line: usize) -> Result<(u64, u64), ParseError> {
    let bad = || {
        ParseError::new(
            Location::Line(line),
            format!(
                "expected the counts line 'vertices faces edges' (non-negative integers), \
                 found '{}'",
                counts.join(" ")
            ),
        )
    };
    if !(2..=3).contains(&counts.len()) {
        return Err(bad());
    }
    let mut nums = [0u64; 3];
    for (slot, tok) in nums.iter_mut().zip(counts) {
        *slot = tok.parse().map_err(|_| bad())?;
    }
    Ok((nums[0], nums[1]))
}

fn truncated(lines: &Lines<'_>, what: &str, read: u64, declared: u64) -> ParseError {
    ParseError::new(
        Location::Line(lines.line_no() + 1),
        format!("file ends after {read} of the {declared} {what} its header declares (truncated?)"),
    )
}

// ---------------------------------------------------------------------------
// Helpers shared by the text parsers (OBJ, ASCII STL, ASCII PLY).
// ---------------------------------------------------------------------------

/// Checks that `bytes` are UTF-8; the error names the line of the first bad byte
/// (`bytes` start on line `lines_before + 1`).
/// A leading byte-order mark is dropped.
pub(super) fn utf8_text(bytes: &[u8], lines_before: usize) -> Result<&str, ParseError> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let good = bytes.get(..e.valid_up_to()).unwrap_or(&[]);
        let line = lines_before + 1 + good.iter().filter(|&&b| b == b'\n').count();
        ParseError::new(
            Location::Line(line),
            "text is not valid UTF-8 (a binary file, or another text encoding?)",
        )
    })?;
    Ok(text.strip_prefix('\u{feff}').unwrap_or(text))
}

/// Lines of a text with their 1-based numbers; `\r\n` endings are accepted.
pub(super) struct Lines<'a> {
    rest: &'a str,
    line_no: usize,
}

impl<'a> Lines<'a> {
    /// Lines of `text`, numbered from `lines_before + 1`.
    pub(super) fn new(text: &'a str, lines_before: usize) -> Self {
        Self {
            rest: text,
            line_no: lines_before,
        }
    }

    /// The number of the line returned last (`lines_before` before the first).
    pub(super) fn line_no(&self) -> usize {
        self.line_no
    }

    /// Bytes not yet returned.
    pub(super) fn remaining(&self) -> usize {
        self.rest.len()
    }
}

impl<'a> Iterator for Lines<'a> {
    type Item = (usize, &'a str);

    fn next(&mut self) -> Option<Self::Item> {
        if self.rest.is_empty() {
            return None;
        }
        let (line, rest) = self.rest.split_once('\n').unwrap_or((self.rest, ""));
        self.rest = rest;
        self.line_no += 1;
        Some((self.line_no, line.strip_suffix('\r').unwrap_or(line)))
    }
}

/// Lines with `#` comments cut off, skipping those left blank.
pub(super) struct Significant<'a>(pub(super) Lines<'a>);

impl<'a> Iterator for Significant<'a> {
    type Item = (usize, &'a str);

    fn next(&mut self) -> Option<Self::Item> {
        for (no, line) in self.0.by_ref() {
            let body = strip_comment(line);
            if !body.trim_ascii().is_empty() {
                return Some((no, body));
            }
        }
        None
    }
}

/// `line` without a `#` comment.
pub(super) fn strip_comment(line: &str) -> &str {
    line.split_once('#').map_or(line, |(body, _)| body)
}

/// Whitespace-separated tokens across lines, each with its line number.
pub(super) struct Tokens<'a> {
    lines: Lines<'a>,
    current: std::str::SplitAsciiWhitespace<'a>,
}

impl<'a> Tokens<'a> {
    /// Tokens of `text`, whose first line is number `lines_before + 1`.
    pub(super) fn new(text: &'a str, lines_before: usize) -> Self {
        Self {
            lines: Lines::new(text, lines_before),
            current: "".split_ascii_whitespace(),
        }
    }

    /// The next token and its line.
    pub(super) fn next_tok(&mut self) -> Option<(usize, &'a str)> {
        loop {
            if let Some(t) = self.current.next() {
                return Some((self.lines.line_no(), t));
            }
            let (_, line) = self.lines.next()?;
            self.current = line.split_ascii_whitespace();
        }
    }

    /// Drops the rest of the current line (e.g. a solid's name).
    pub(super) fn skip_line(&mut self) {
        self.current = "".split_ascii_whitespace();
    }

    /// The line a "file ends here" error should name: the one after the last read.
    pub(super) fn end_line(&self) -> usize {
        self.lines.line_no() + 1
    }
}

/// Parses a coordinate, refusing NaN and infinities.
pub(super) fn coord(tok: &str, line: usize) -> Result<f64, ParseError> {
    match tok.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(ParseError::new(
            Location::Line(line),
            format!("coordinate '{tok}' is not finite"),
        )),
        Err(_) => Err(ParseError::new(
            Location::Line(line),
            format!("coordinate '{tok}' is not a number"),
        )),
    }
}

/// Reads three finite coordinates from `toks`.
pub(super) fn point3<'a>(
    toks: &mut impl Iterator<Item = &'a str>,
    line: usize,
) -> Result<[f64; 3], ParseError> {
    let mut p = [0.0; 3];
    for (i, slot) in p.iter_mut().enumerate() {
        let tok = toks.next().ok_or_else(|| {
            ParseError::new(
                Location::Line(line),
                format!("vertex has {i} coordinates; expected x y z"),
            )
        })?;
        *slot = coord(tok, line)?;
    }
    Ok(p)
}

/// How many of `count` records to reserve room for, when each takes at least
/// `min_bytes` and only `remaining` bytes are left: never trust the count alone.
pub(super) fn capped(count: u64, remaining: usize, min_bytes: u64) -> usize {
    let fit = remaining as u64 / min_bytes.max(1);
    usize::try_from(count.min(fit)).unwrap_or(0)
}

/// Appends a face, refusing soups whose corner count would not fit the u32 ends.
pub(super) fn push_face(
    soup: &mut PolygonSoup,
    corners: &[u32],
    at: Location,
) -> Result<(), ParseError> {
    if soup.indices.len().saturating_add(corners.len()) > u32::MAX as usize {
        return Err(ParseError::new(
            at,
            "more than 4294967295 face corners in total; the mesh is too large",
        ));
    }
    soup.push_face(corners);
    Ok(())
}

/// Appends a vertex, refusing more than u32 indices can name.
pub(super) fn push_position(
    soup: &mut PolygonSoup,
    p: [f64; 3],
    at: Location,
) -> Result<(), ParseError> {
    if soup.positions.len() >= u32::MAX as usize {
        return Err(ParseError::new(
            at,
            "more than 4294967295 vertices; the mesh is too large",
        ));
    }
    soup.positions.push(p);
    Ok(())
}

#[cfg(test)]
pub(super) mod tests {
    use std::path::{Path, PathBuf};

    use nalgebra::Point3;
    use proptest::prelude::*;

    use super::*;
    use crate::mesh::Format;

    fn faces(s: &PolygonSoup) -> Vec<Vec<u32>> {
        s.faces().map(<[u32]>::to_vec).collect()
    }

    fn err_at(text: &str) -> ParseError {
        parse(text.as_bytes()).expect_err("should be rejected")
    }

    const CUBE: &str = "OFF\n8 6 12\n\
        0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 0 1\n1 0 1\n1 1 1\n0 1 1\n\
        4 0 3 2 1\n4 4 5 6 7\n4 0 1 5 4\n4 1 2 6 5\n4 2 3 7 6\n4 3 0 4 7\n";

    #[test]
    fn cube_with_quads() {
        let s = parse(CUBE.as_bytes()).unwrap();
        assert_eq!(s.positions.len(), 8);
        assert_eq!(s.positions[6], [1.0, 1.0, 1.0]);
        assert_eq!(s.face_count(), 6);
        assert_eq!(faces(&s)[3], vec![1, 2, 6, 5]);
    }

    #[test]
    fn comments_blank_lines_and_crlf() {
        let text = "# made by hand\r\nOFF # keyword\r\n\r\n# counts next\r\n4 2 0\r\n\
            0 0 0 # origin\r\n1 0 0\r\n\r\n0 1 0\r\n# a comment between vertices\r\n0 0 1\r\n\
            3 0 2 1 # bottom\r\n#\r\n3 0 1 3\r\n";
        let s = parse(text.as_bytes()).unwrap();
        assert_eq!(s.positions.len(), 4);
        assert_eq!(s.positions[3], [0.0, 0.0, 1.0]);
        assert_eq!(faces(&s), vec![vec![0, 2, 1], vec![0, 1, 3]]);
    }

    #[test]
    fn counts_on_the_keyword_line_or_fused_with_it() {
        let body = "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
        for header in [
            "OFF 3 1 0\n",
            "OFF3 1 0\n",
            "OFF\n3 1\n",
            "3 1 0\n",
            "off 3 1 0\n",
        ] {
            let s = parse(format!("{header}{body}").as_bytes())
                .unwrap_or_else(|e| panic!("{header:?}: {e}"));
            assert_eq!(s.positions.len(), 3, "{header:?}");
            assert_eq!(faces(&s), vec![vec![0, 1, 2]], "{header:?}");
        }
    }

    #[test]
    fn colour_and_normal_columns_are_ignored() {
        let text = "CNOFF\n3 1 0\n\
            0 0 0  0 0 1  255 0 0 255\n1 0 0 0 0 1 0 255 0 255\n0 1 0 0 0 1 0 0 255 255\n\
            3 0 1 2  0.5 0.5 0.5 1.0\n";
        let s = parse(text.as_bytes()).unwrap();
        assert_eq!(
            s.positions,
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
        );
        assert_eq!(faces(&s), vec![vec![0, 1, 2]]);
        for kw in ["COFF", "NOFF", "STOFF", "STCNOFF"] {
            let t = format!("{kw}\n3 1 0\n0 0 0 1\n1 0 0 1\n0 1 0 1\n3 0 1 2\n");
            assert!(parse(t.as_bytes()).is_ok(), "{kw}");
        }
    }

    #[test]
    fn mixed_polygon_sizes_and_exponents() {
        let text = "OFF\n6 2 0\n1e-3 -2.5E2 +3\n1 0 0\n1 1 0\n0 1 0\n0.5 1.5 0\n-0.0 0 0\n\
            5 0 1 2 4 3\n3 5 0 3\n";
        let s = parse(text.as_bytes()).unwrap();
        assert_eq!(s.positions[0], [1e-3, -250.0, 3.0]);
        assert_eq!(faces(&s), vec![vec![0, 1, 2, 4, 3], vec![5, 0, 3]]);
    }

    #[test]
    fn non_finite_coordinates_name_their_line() {
        for bad in ["nan", "inf", "-inf", "NaN", "1e400"] {
            let e = err_at(&format!("OFF\n3 1 0\n0 0 0\n1 {bad} 0\n0 1 0\n3 0 1 2\n"));
            assert_eq!(e.location, Location::Line(4), "{bad}: {e}");
            assert!(e.message.contains("not finite"), "{bad}: {e}");
        }
        let e = err_at("OFF\n3 1 0\n0 0 0\n1 x 0\n0 1 0\n3 0 1 2\n");
        assert_eq!(e.location, Location::Line(4));
        assert!(e.message.contains("not a number"), "{e}");
    }

    #[test]
    fn index_out_of_range_names_its_line() {
        let e = err_at("OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 3\n");
        assert_eq!(e.location, Location::Line(7), "{e}");
        assert!(e.message.contains("vertex 3"), "{e}");
        let e = err_at("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n");
        assert_eq!(e.location, Location::Line(6), "{e}");
    }

    #[test]
    fn faces_with_fewer_than_three_corners_are_rejected() {
        let e = err_at("OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n2 0 1\n");
        assert_eq!(e.location, Location::Line(7), "{e}");
        assert!(e.message.contains("2 corners"), "{e}");
        let e = err_at("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n");
        assert_eq!(e.location, Location::Line(6), "{e}");
        assert!(e.message.contains("lists only 3"), "{e}");
    }

    #[test]
    fn truncated_files_are_rejected_after_their_last_line() {
        let e = err_at("OFF\n4 1 0\n0 0 0\n1 0 0\n0 1 0\n# padding, so the size check passes\n");
        assert_eq!(e.location, Location::Line(7), "{e}");
        assert!(e.message.contains("3 of the 4 vertices"), "{e}");
        let e = err_at("OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2");
        assert_eq!(e.location, Location::Line(7), "{e}");
        assert!(e.message.contains("1 of the 2 faces"), "{e}");
        let e = err_at("OFF\n");
        assert_eq!(e.location, Location::Line(2), "{e}");
        let e = err_at("OFF\n3 1 0\n0 0\n# padding, so the size check passes\n");
        assert_eq!(e.location, Location::Line(3), "{e}");
        assert!(e.message.contains("2 coordinates"), "{e}");
        // Too few bytes for the declared vertices: caught at the counts line.
        let e = err_at("OFF\n4 1 0\n0 0 0\n1 0 0\n0 1 0\n");
        assert_eq!(e.location, Location::Line(2), "{e}");
    }

    #[test]
    fn huge_declared_counts_fail_fast() {
        let e = err_at("OFF\n300000000000 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
        assert_eq!(e.location, Location::Line(2), "{e}");
        assert!(e.message.contains("300000000000"), "{e}");
        // Overflowing the byte arithmetic must be an error too, not a wrap-around.
        let e = err_at("OFF\n18446744073709551615 18446744073709551615 0\n");
        assert_eq!(e.location, Location::Line(2), "{e}");
        let e = err_at("OFF 3 4000000000 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
        assert_eq!(e.location, Location::Line(1), "{e}");
    }

    #[test]
    fn bad_headers_and_text() {
        assert_eq!(err_at("").location, Location::File);
        assert_eq!(err_at("  \n# only a comment\n\n").location, Location::File);
        assert_eq!(err_at("PLY\n3 1 0\n").location, Location::Line(1));
        assert_eq!(err_at("4OFF\n3 1 0\n").location, Location::Line(1));
        assert_eq!(err_at("OFF BINARY\n").location, Location::Line(1));
        assert_eq!(err_at("OFF\n3 1 0 7\n").location, Location::Line(2));
        assert_eq!(err_at("OFF\n3 -1 0\n").location, Location::Line(2));
        assert_eq!(
            err_at("OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n").location,
            Location::Line(2)
        );
        let mut bytes = b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0 \xff\n3 0 1 2\n".to_vec();
        let e = parse(&bytes).unwrap_err();
        assert_eq!(e.location, Location::Line(5), "{e}");
        assert!(e.message.contains("UTF-8"), "{e}");
        bytes.truncate(4);
        assert!(parse(&bytes).is_err());
    }

    #[test]
    fn a_byte_order_mark_is_accepted() {
        let s = parse("\u{feff}OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n".as_bytes()).unwrap();
        assert_eq!(s.face_count(), 1);
    }

    #[test]
    fn extra_lines_after_the_faces_are_ignored() {
        let s = parse(format!("{CUBE}# trailing\n0 1\n").as_bytes()).unwrap();
        assert_eq!(s.face_count(), 6);
    }

    /// Where the third-party test meshes are, if present.
    pub(in crate::mesh) fn shared_meshes() -> Option<PathBuf> {
        let dir = std::env::var_os("TGRASP_SHARED_MESHES")
            .map(PathBuf::from)
            .unwrap_or_else(|| {
                Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/meshes")
            });
        dir.is_dir().then_some(dir)
    }

    fn mesh_files(dir: &Path, out: &mut Vec<PathBuf>) {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                mesh_files(&p, out);
            } else if Format::from_path(&p).is_some() {
                out.push(p);
            }
        }
    }

    #[test]
    fn every_shared_mesh_parses() {
        let Some(dir) = shared_meshes() else {
            eprintln!("skipped: no shared/meshes folder (set TGRASP_SHARED_MESHES)");
            return;
        };
        let mut files = Vec::new();
        mesh_files(&dir, &mut files);
        let mut off = 0;
        for path in &files {
            let format = Format::from_path(path).unwrap();
            let bytes = std::fs::read(path).unwrap();
            let soup = format
                .parse(&bytes)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(soup.face_count() > 0, "{}", path.display());
            if format == Format::Off {
                off += 1;
                // The counts line of every PSB file is its second line.
                let text = String::from_utf8(bytes).unwrap();
                let counts: Vec<usize> = text
                    .lines()
                    .nth(1)
                    .unwrap()
                    .split_whitespace()
                    .map(|t| t.parse().unwrap())
                    .collect();
                assert_eq!(soup.positions.len(), counts[0], "{}", path.display());
                assert_eq!(soup.face_count(), counts[1], "{}", path.display());
            }
        }
        assert!(
            off >= 21,
            "found only {off} OFF files under {}",
            dir.display()
        );
    }

    /// A test-only OFF writer for soups, in one of several header styles.
    fn write_soup(s: &PolygonSoup, style: u8) -> String {
        let (nv, nf) = (s.positions.len(), s.face_count());
        let mut out = match style % 4 {
            0 => format!("OFF\n{nv} {nf} 0\n"),
            1 => format!("# generated\nOFF {nv} {nf} 0\n"),
            2 => format!("OFF{nv} {nf}\n"),
            _ => format!("COFF\n\n{nv} {nf} 0 # counts\n"),
        };
        for p in &s.positions {
            let _ = write!(out, "{:?} {:?} {:?}", p[0], p[1], p[2]);
            out.push_str(if style % 4 == 3 {
                " 0.1 0.2 0.3 1\n"
            } else {
                "\n"
            });
        }
        for f in s.faces() {
            let _ = write!(out, "{}", f.len());
            for i in f {
                let _ = write!(out, " {i}");
            }
            out.push_str(if style % 2 == 1 { " 255 0 0\n" } else { "\n" });
        }
        out
    }

    /// Random soups: finite coordinates, polygons of 3 to 7 valid corners.
    pub(in crate::mesh) fn soup_strategy() -> impl Strategy<Value = PolygonSoup> {
        let coord = prop_oneof![
            -1e3..1e3f64,
            any::<f64>().prop_filter("finite", |v| v.is_finite()),
            Just(0.0),
            Just(-0.0),
        ];
        prop::collection::vec([coord.clone(), coord.clone(), coord], 3..40).prop_flat_map(
            |positions| {
                let n = positions.len() as u32;
                let face = prop::collection::vec(0..n, 3..8);
                prop::collection::vec(face, 1..30).prop_map(move |faces| {
                    let mut s = PolygonSoup {
                        positions: positions.clone(),
                        ..PolygonSoup::default()
                    };
                    for f in &faces {
                        s.push_face(f);
                    }
                    s
                })
            },
        )
    }

    /// Text that looks like a mesh file often enough to reach deep parser paths.
    pub(in crate::mesh) fn tokenish(
        words: &'static [&'static str],
    ) -> impl Strategy<Value = String> {
        let word = prop_oneof![
            prop::sample::select(words),
            prop::sample::select(
                &[
                    " ",
                    "\n",
                    "\r\n",
                    "\t",
                    "#",
                    "0",
                    "1",
                    "2",
                    "3",
                    "-1",
                    "4",
                    "1.5",
                    "-0",
                    "nan",
                    "inf",
                    "1e999",
                    "4294967295",
                    "4294967296",
                    "18446744073709551616",
                    "/",
                    "//",
                    "\\\n",
                    "\u{e9}",
                ][..]
            ),
        ];
        prop::collection::vec(word, 0..80).prop_map(|w| w.concat())
    }

    proptest! {
        #[test]
        fn soups_round_trip(s in soup_strategy(), style in 0u8..4) {
            let text = write_soup(&s, style);
            let back = parse(text.as_bytes()).map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
            prop_assert_eq!(back, s);
        }

        #[test]
        fn write_off_round_trips_exactly(s in soup_strategy()) {
            // Fan-triangulate so the soup is a triangle mesh.
            let mut tri = TriMesh {
                vertices: s.positions.iter().map(|p| Point3::new(p[0], p[1], p[2])).collect(),
                triangles: Vec::new(),
            };
            for f in s.faces() {
                for k in 1..f.len() - 1 {
                    tri.triangles.push([f[0], f[k], f[k + 1]]);
                }
            }
            let back = parse(write_off(&tri).as_bytes()).unwrap();
            let verts: Vec<[f64; 3]> = tri.vertices.iter().map(|p| [p.x, p.y, p.z]).collect();
            prop_assert_eq!(&back.positions, &verts);
            // Bit-exact, including the sign of zero.
            for (a, b) in back.positions.iter().flatten().zip(verts.iter().flatten()) {
                prop_assert_eq!(a.to_bits(), b.to_bits());
            }
            let tris: Vec<Vec<u32>> = tri.triangles.iter().map(|t| t.to_vec()).collect();
            prop_assert_eq!(faces(&back), tris);
        }

        #[test]
        fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
            let _ = parse(&bytes);
        }

        #[test]
        fn off_like_text_never_panics(text in tokenish(&["OFF", "COFF", "OFF3", "4OFF", "BINARY", "3 1 0\n"])) {
            if let Ok(s) = parse(text.as_bytes()) {
                let n = s.positions.len() as u32;
                prop_assert!(s.indices.iter().all(|&i| i < n));
                prop_assert!(s.positions.iter().flatten().all(|v| v.is_finite()));
            }
        }
    }
}
