//! STL, ASCII and binary. Every triangle's three corners become three separate
//! positions (STL has no shared vertices); welding happens later.
//!
//! Our own reader rather than `stl_io`: its `read_stl` returns a bare
//! `std::io::Error` with no byte offset or line, and it merges vertices itself
//! (in f32) where we want the raw corners behind our own validation.
//!
//! Which kind a file is: binary when its size is exactly `84 + 50 n` for the count
//! `n` at byte 80 (many binary files start their header with `solid`, so that word
//! decides nothing alone); otherwise ASCII when it starts with `solid` and reads as
//! text; otherwise binary, whose size then tells what is wrong.

use super::off::{Tokens, push_face, utf8_text};
use super::{Location, ParseError, PolygonSoup};

const HEADER: usize = 80;
const TRIANGLE: usize = 50;

pub(crate) fn parse(bytes: &[u8]) -> Result<PolygonSoup, ParseError> {
    if bytes.is_empty() {
        return Err(ParseError::new(Location::File, "file is empty"));
    }
    let declared = declared_triangles(bytes);
    if declared.is_some_and(|n| binary_size(n) == Some(bytes.len() as u64)) {
        return binary(bytes, declared);
    }
    let starts_solid = bytes
        .strip_prefix(BOM)
        .unwrap_or(bytes)
        .trim_ascii_start()
        .get(..5)
        .is_some_and(|w| w.eq_ignore_ascii_case(b"solid"));
    // A binary file whose header says "solid" but whose size is off is still
    // binary (and its size is what is wrong): binary data is not text.
    let binary_data =
        || declared.is_some() && (bytes.contains(&0) || std::str::from_utf8(bytes).is_err());
    if starts_solid && !binary_data() {
        ascii(bytes)
    } else {
        binary(bytes, declared)
    }
}

const BOM: &[u8] = "\u{feff}".as_bytes();

/// The triangle count a binary header declares, if the file is long enough to have one.
fn declared_triangles(bytes: &[u8]) -> Option<u32> {
    let b: [u8; 4] = bytes.get(HEADER..HEADER + 4)?.try_into().ok()?;
    Some(u32::from_le_bytes(b))
}

fn binary_size(n: u32) -> Option<u64> {
    u64::from(n)
        .checked_mul(TRIANGLE as u64)?
        .checked_add(HEADER as u64 + 4)
}

fn binary(bytes: &[u8], declared: Option<u32>) -> Result<PolygonSoup, ParseError> {
    let len = bytes.len() as u64;
    let Some(n) = declared else {
        return Err(ParseError::new(
            Location::Byte(len),
            format!(
                "file has {len} bytes: too short for a binary STL (84-byte header and \
                 count) and it does not start with 'solid' as ASCII STL does"
            ),
        ));
    };
    let need = binary_size(n).unwrap_or(u64::MAX);
    if need > len {
        return Err(ParseError::new(
            Location::Byte(len),
            format!(
                "binary STL header declares {n} triangles ({need} bytes), but the file has \
                 only {len} bytes (truncated?)"
            ),
        ));
    }
    if n == 0 {
        return Err(ParseError::new(
            Location::Byte(HEADER as u64),
            "binary STL declares 0 triangles",
        ));
    }
    let corners = u32::try_from(u64::from(n) * 3).map_err(|_| {
        ParseError::new(
            Location::Byte(HEADER as u64),
            format!("{n} triangles are more than the mesh can index"),
        )
    })?;
    // Bytes after the last declared triangle are ignored: some writers pad files.
    let body = bytes
        .get(HEADER + 4..)
        .and_then(|b| b.get(..n as usize * TRIANGLE))
        .unwrap_or(&[]);
    let (tris, _) = body.as_chunks::<TRIANGLE>();
    let mut soup = PolygonSoup {
        positions: Vec::with_capacity(corners as usize),
        indices: Vec::with_capacity(corners as usize),
        face_ends: Vec::with_capacity(tris.len()),
    };
    for (i, t) in tris.iter().enumerate() {
        let base = (HEADER + 4 + i * TRIANGLE) as u64;
        // Bytes 0..12 are the facet normal, which we recompute; 48..50 the attribute.
        for c in 0..3 {
            let mut p = [0.0; 3];
            for (k, slot) in p.iter_mut().enumerate() {
                let at = 12 + 12 * c + 4 * k;
                let v = f32_le(t, at);
                if !v.is_finite() {
                    return Err(ParseError::new(
                        Location::Byte(base + at as u64),
                        format!("coordinate of triangle {i} is not finite ({v})"),
                    ));
                }
                *slot = f64::from(v);
            }
            soup.positions.push(p);
        }
        let first = (i * 3) as u32;
        soup.push_face(&[first, first + 1, first + 2]);
    }
    Ok(soup)
}

/// The little-endian f32 at `at` of a triangle record (`at + 4 <= 50` by construction).
fn f32_le(t: &[u8; TRIANGLE], at: usize) -> f32 {
    let mut b = [0u8; 4];
    if let Some(src) = t.get(at..at + 4) {
        b.copy_from_slice(src);
    }
    f32::from_le_bytes(b)
}

fn ascii(bytes: &[u8]) -> Result<PolygonSoup, ParseError> {
    let text = utf8_text(bytes, 0)?;
    let mut toks = Tokens::new(text, 0);
    let mut soup = PolygonSoup::default();
    let mut corners: Vec<u32> = Vec::with_capacity(3);

    let Some((no, first)) = toks.next_tok() else {
        return Err(ParseError::new(Location::File, "file is empty"));
    };
    if !first.eq_ignore_ascii_case("solid") {
        return Err(ParseError::new(
            Location::Line(no),
            format!("ASCII STL must start with 'solid', found '{first}'"),
        ));
    }
    toks.skip_line();
    loop {
        let Some((no, tok)) = toks.next_tok() else {
            return Err(ParseError::new(
                Location::Line(toks.end_line()),
                "file ends before 'endsolid' (truncated?)",
            ));
        };
        if tok.eq_ignore_ascii_case("endsolid") {
            toks.skip_line();
            match toks.next_tok() {
                None => break,
                // Some files concatenate several solids.
                Some((_, t)) if t.eq_ignore_ascii_case("solid") => {
                    toks.skip_line();
                    continue;
                }
                Some((n, t)) => {
                    return Err(ParseError::new(
                        Location::Line(n),
                        format!(
                            "expected 'solid' or the end of the file after 'endsolid', found '{t}'"
                        ),
                    ));
                }
            }
        }
        if !tok.eq_ignore_ascii_case("facet") {
            return Err(ParseError::new(
                Location::Line(no),
                format!("expected 'facet' or 'endsolid', found '{tok}'"),
            ));
        }
        expect(&mut toks, "normal")?;
        // The stored normal is recomputed later; some writers put NaN there.
        for _ in 0..3 {
            next(&mut toks, "the facet normal")?;
        }
        expect(&mut toks, "outer")?;
        expect(&mut toks, "loop")?;
        corners.clear();
        loop {
            let (no, tok) = next(&mut toks, "'vertex' or 'endloop'")?;
            if tok.eq_ignore_ascii_case("endloop") {
                if corners.len() < 3 {
                    return Err(ParseError::new(
                        Location::Line(no),
                        format!("facet has {} vertices; it needs 3", corners.len()),
                    ));
                }
                break;
            }
            if !tok.eq_ignore_ascii_case("vertex") {
                return Err(ParseError::new(
                    Location::Line(no),
                    format!("expected 'vertex' or 'endloop', found '{tok}'"),
                ));
            }
            let mut p = [0.0; 3];
            for slot in &mut p {
                let (n, t) = next(&mut toks, "a vertex coordinate")?;
                *slot = super::off::coord(t, n)?;
            }
            let index = u32::try_from(soup.positions.len()).map_err(|_| {
                ParseError::new(Location::Line(no), "more than 4294967295 vertices")
            })?;
            soup.positions.push(p);
            corners.push(index);
        }
        let (no, _) = expect(&mut toks, "endfacet")?;
        push_face(&mut soup, &corners, Location::Line(no))?;
    }
    if soup.face_count() == 0 {
        return Err(ParseError::new(Location::File, "the solid has no facets"));
    }
    Ok(soup)
}

fn next<'a>(toks: &mut Tokens<'a>, what: &str) -> Result<(usize, &'a str), ParseError> {
    toks.next_tok().ok_or_else(|| {
        ParseError::new(
            Location::Line(toks.end_line()),
            format!("file ends where {what} was expected (truncated?)"),
        )
    })
}

fn expect<'a>(toks: &mut Tokens<'a>, word: &str) -> Result<(usize, &'a str), ParseError> {
    match toks.next_tok() {
        Some((no, tok)) if tok.eq_ignore_ascii_case(word) => Ok((no, tok)),
        Some((no, tok)) => Err(ParseError::new(
            Location::Line(no),
            format!("expected '{word}', found '{tok}'"),
        )),
        None => Err(ParseError::new(
            Location::Line(toks.end_line()),
            format!("file ends where '{word}' was expected (truncated?)"),
        )),
    }
}

#[cfg(test)]
mod tests {
    use std::fmt::Write as _;

    use proptest::prelude::*;

    use super::*;
    use crate::mesh::off::tests::tokenish;

    fn faces(s: &PolygonSoup) -> Vec<Vec<u32>> {
        s.faces().map(<[u32]>::to_vec).collect()
    }

    /// A binary STL of `tris` (corner coordinates), with the given 80-byte header start.
    fn binary_stl(header: &[u8], tris: &[[[f32; 3]; 3]]) -> Vec<u8> {
        let mut b = header.to_vec();
        b.resize(80, b' ');
        b.extend_from_slice(&(tris.len() as u32).to_le_bytes());
        for t in tris {
            b.extend_from_slice(&[0u8; 12]);
            for c in t {
                for v in c {
                    b.extend_from_slice(&v.to_le_bytes());
                }
            }
            b.extend_from_slice(&[0u8; 2]);
        }
        b
    }

    fn ascii_stl(tris: &[[[f64; 3]; 3]], upper: bool) -> String {
        let mut s = String::from("solid test part\n");
        for t in tris {
            s.push_str("  facet normal 0 0 1\n    outer loop\n");
            for c in t {
                let _ = writeln!(s, "      vertex {:?} {:?} {:?}", c[0], c[1], c[2]);
            }
            s.push_str("    endloop\n  endfacet\n");
        }
        s.push_str("endsolid test part\n");
        if upper { s.to_uppercase() } else { s }
    }

    const TRI: [[f32; 3]; 3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.5]];

    #[test]
    fn ascii_facets_become_separate_corners() {
        let text = ascii_stl(
            &[
                [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
                [[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]],
            ],
            false,
        );
        let s = parse(text.as_bytes()).unwrap();
        assert_eq!(s.positions.len(), 6);
        assert_eq!(s.positions[4], [1.0, 1.0, 0.0]);
        assert_eq!(faces(&s), vec![vec![0, 1, 2], vec![3, 4, 5]]);
        let upper = ascii_stl(&[[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]], true);
        assert_eq!(parse(upper.as_bytes()).unwrap().face_count(), 1);
    }

    #[test]
    fn ascii_with_nan_normals_crlf_and_several_solids() {
        let text = "solid a\r\nfacet normal nan nan nan\r\nouter loop\r\nvertex 0 0 0\r\n\
            vertex 1 0 0\r\nvertex 0 1 0\r\nendloop\r\nendfacet\r\nendsolid a\r\n\
            solid b\nfacet normal 0 0 1 outer loop vertex 0 0 1 vertex 1 0 1 vertex 0 1 1 \
            endloop endfacet endsolid";
        let s = parse(text.as_bytes()).unwrap();
        assert_eq!(s.face_count(), 2);
        assert_eq!(s.positions[5], [0.0, 1.0, 1.0]);
    }

    #[test]
    fn ascii_with_a_byte_order_mark() {
        let text = format!(
            "\u{feff}{}",
            ascii_stl(&[[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]], false)
        );
        assert_eq!(parse(text.as_bytes()).unwrap().face_count(), 1);
    }

    #[test]
    fn binary_little_endian_triangles() {
        let b = binary_stl(b"exported by a CAD tool", &[TRI, TRI]);
        let s = parse(&b).unwrap();
        assert_eq!(s.positions.len(), 6);
        assert_eq!(s.positions[5], [0.0, 1.0, 0.5]);
        assert_eq!(faces(&s), vec![vec![0, 1, 2], vec![3, 4, 5]]);
    }

    #[test]
    fn binary_whose_header_starts_with_solid() {
        let b = binary_stl(b"solid part exported as binary", &[TRI]);
        assert!(b.starts_with(b"solid"));
        let s = parse(&b).unwrap();
        assert_eq!(s.positions[2], [0.0, 1.0, 0.5]);
        // Truncated, it is still recognised as binary (it is not text) and the
        // error gives the file size.
        let e = parse(&b[..b.len() - 7]).unwrap_err();
        assert_eq!(e.location, Location::Byte(b.len() as u64 - 7), "{e}");
        assert!(e.message.contains("truncated"), "{e}");
    }

    #[test]
    fn binary_trailing_bytes_are_ignored() {
        let mut b = binary_stl(b"padded", &[TRI]);
        b.extend_from_slice(&[0u8; 10]);
        assert_eq!(parse(&b).unwrap().face_count(), 1);
    }

    #[test]
    fn binary_non_finite_coordinate_gives_its_byte_offset() {
        let mut t = [TRI, TRI];
        t[1][2][1] = f32::NAN;
        let e = parse(&binary_stl(b"x", &t)).unwrap_err();
        // Header 84, first triangle 50, normal 12, two corners 24, x 4.
        assert_eq!(e.location, Location::Byte(84 + 50 + 12 + 24 + 4), "{e}");
        t[1][2][1] = f32::INFINITY;
        assert!(parse(&binary_stl(b"x", &t)).is_err());
    }

    #[test]
    fn huge_declared_count_fails_fast() {
        let mut b = binary_stl(b"x", &[TRI]);
        b[80..84].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = parse(&b).unwrap_err();
        assert_eq!(e.location, Location::Byte(b.len() as u64), "{e}");
        assert!(e.message.contains("4294967295"), "{e}");
    }

    #[test]
    fn too_short_empty_and_zero_triangles() {
        assert_eq!(parse(b"").unwrap_err().location, Location::File);
        assert_eq!(
            parse(b"not an stl").unwrap_err().location,
            Location::Byte(10)
        );
        let e = parse(&binary_stl(b"x", &[])).unwrap_err();
        assert_eq!(e.location, Location::Byte(80), "{e}");
        let e = parse(b"solid empty\nendsolid empty\n").unwrap_err();
        assert_eq!(e.location, Location::File, "{e}");
    }

    #[test]
    fn ascii_errors_name_their_line() {
        let good = ascii_stl(&[[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]], false);
        let lines: Vec<&str> = good.lines().collect();
        let with = |n: usize, line: &str| {
            let mut l = lines.clone();
            l[n - 1] = line;
            parse(l.join("\n").as_bytes()).unwrap_err()
        };
        let e = with(5, "      vertex 1 nan 0");
        assert_eq!(e.location, Location::Line(5), "{e}");
        assert!(e.message.contains("not finite"), "{e}");
        let e = with(5, "      vertex 1 0");
        assert_eq!(e.location, Location::Line(6), "{e}");
        let e = with(3, "    outer ring");
        assert_eq!(e.location, Location::Line(3), "{e}");
        let e = with(6, "    endloop");
        assert_eq!(e.location, Location::Line(6), "{e}");
        assert!(e.message.contains("2 vertices"), "{e}");
        let e = with(2, "  facet");
        assert_eq!(e.location, Location::Line(3), "{e}");
        // Truncated: the error names the line after the last one.
        let cut = lines[..6].join("\n");
        let e = parse(cut.as_bytes()).unwrap_err();
        assert_eq!(e.location, Location::Line(7), "{e}");
        let no_end = lines[..8].join("\n");
        let e = parse(no_end.as_bytes()).unwrap_err();
        assert_eq!(e.location, Location::Line(9), "{e}");
        assert!(e.message.contains("endsolid"), "{e}");
        let e = parse(format!("{good}garbage\n").as_bytes()).unwrap_err();
        assert_eq!(e.location, Location::Line(10), "{e}");
        let e = parse(b"solid x\nfacet normal 0 0 1\n\xff\n").unwrap_err();
        assert_eq!(e.location, Location::Line(3), "{e}");
    }

    fn tri_strategy<T: Arbitrary + Copy + std::fmt::Debug + 'static>(
        coord: impl Strategy<Value = T> + Clone + 'static,
    ) -> impl Strategy<Value = Vec<[[T; 3]; 3]>> {
        let corner = [coord.clone(), coord.clone(), coord];
        prop::collection::vec([corner.clone(), corner.clone(), corner], 1..40)
    }

    fn expected(tris: &[[[f64; 3]; 3]]) -> PolygonSoup {
        let mut s = PolygonSoup::default();
        for (i, t) in tris.iter().enumerate() {
            s.positions.extend_from_slice(t);
            let f = (3 * i) as u32;
            s.push_face(&[f, f + 1, f + 2]);
        }
        s
    }

    proptest! {
        #[test]
        fn binary_round_trips_in_f32(
            tris in tri_strategy(any::<f32>().prop_filter("finite", |v| v.is_finite())),
            solid in any::<bool>(),
        ) {
            let b = binary_stl(if solid { b"solid x" } else { b"binary" }, &tris);
            let wide: Vec<[[f64; 3]; 3]> =
                tris.iter().map(|t| t.map(|c| c.map(f64::from))).collect();
            prop_assert_eq!(parse(&b).unwrap(), expected(&wide));
        }

        #[test]
        fn ascii_round_trips_exactly(
            tris in tri_strategy(any::<f64>().prop_filter("finite", |v| v.is_finite())),
            upper in any::<bool>(),
        ) {
            let text = ascii_stl(&tris, upper);
            prop_assert_eq!(parse(text.as_bytes()).unwrap(), expected(&tris));
        }

        #[test]
        fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
            let _ = parse(&bytes);
        }

        #[test]
        fn arbitrary_binary_bodies_never_panic(
            count in any::<u32>(),
            body in prop::collection::vec(any::<u8>(), 0..300),
        ) {
            let mut b = b"solid".to_vec();
            b.resize(80, 0);
            b.extend_from_slice(&count.to_le_bytes());
            b.extend_from_slice(&body);
            let _ = parse(&b);
        }

        #[test]
        fn stl_like_text_never_panics(text in tokenish(&[
            "solid", "facet", "normal", "outer", "loop", "vertex", "endloop", "endfacet",
            "endsolid", "solid x\n", "facet normal 0 0 1 outer loop\n", "vertex 0 0 0\n",
        ])) {
            if let Ok(s) = parse(text.as_bytes()) {
                prop_assert_eq!(s.indices.len(), s.positions.len());
            }
        }
    }
}
