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
    let exact_binary = declared.is_some_and(|n| binary_size(n) == Some(bytes.len() as u64));
    let starts_solid = bytes
        .trim_ascii_start()
        .get(..5)
        .is_some_and(|w| w.eq_ignore_ascii_case(b"solid"));
    let looks_text = !bytes.contains(&0) && std::str::from_utf8(bytes).is_ok();
    if exact_binary || !(starts_solid && (looks_text || declared.is_none())) {
        binary(bytes, declared)
    } else {
        ascii(bytes)
    }
}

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
                        format!("expected 'solid' or the end of the file after 'endsolid', found '{t}'"),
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
