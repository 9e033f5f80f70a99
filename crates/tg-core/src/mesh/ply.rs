//! Stanford PLY: ASCII, binary little endian and binary big endian.
//!
//! Our own reader (it is short, and it has to report header lines and body byte
//! offsets in our terms). The header is text; the `vertex` element gives the
//! positions from its `x`, `y`, `z` properties (any scalar types, found by name
//! among others), the `face` element its polygons from the list property
//! `vertex_indices` (or `vertex_index`). Every other property and element is read
//! past according to its declared types. Errors in the header or an ASCII body name
//! the line, errors in a binary body the byte offset.

use super::off::{Tokens, capped, coord, push_face, utf8_text};
use super::{Location, ParseError, PolygonSoup};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }

    fn is_float(self) -> bool {
        matches!(self, Self::F32 | Self::F64)
    }
}

#[derive(Debug, Clone, Copy)]
enum Kind {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Debug)]
struct Property<'h> {
    name: &'h str,
    kind: Kind,
}

#[derive(Debug)]
struct Element<'h> {
    name: &'h str,
    count: u64,
    props: Vec<Property<'h>>,
    /// The header line that declares it.
    line: usize,
}

impl Element<'_> {
    /// The fewest body bytes one instance can take.
    fn min_bytes(&self, encoding: Encoding) -> u64 {
        match encoding {
            // Every value is at least one character and one separator.
            Encoding::Ascii => 2 * self.props.len() as u64,
            _ => self
                .props
                .iter()
                .map(|p| match p.kind {
                    Kind::Scalar(s) => s.size() as u64,
                    Kind::List { count, .. } => count.size() as u64,
                })
                .sum(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Encoding {
    Ascii,
    Little,
    Big,
}

struct Header<'h> {
    encoding: Encoding,
    elements: Vec<Element<'h>>,
    /// Offset of the first body byte.
    body_start: usize,
    /// Number of header lines (the `end_header` line's number).
    lines: usize,
}

/// Where the positions and faces are inside the declared elements.
struct Layout {
    vertex: usize,
    /// Property index of x, y, z in the vertex element.
    xyz: [usize; 3],
    face: usize,
    /// Property index of the corner list in the face element.
    corners: usize,
    vertex_count: u32,
}

pub(crate) fn parse(bytes: &[u8]) -> Result<PolygonSoup, ParseError> {
    if bytes.is_empty() {
        return Err(ParseError::new(Location::File, "file is empty"));
    }
    let header = header(bytes)?;
    let layout = layout(&header)?;
    let body = bytes.get(header.body_start..).unwrap_or(&[]);
    check_sizes(&header, body.len())?;

    let vertex_el = header.elements.get(layout.vertex);
    let face_el = header.elements.get(layout.face);
    let min_v = vertex_el.map_or(1, |e| e.min_bytes(header.encoding));
    let min_f = face_el.map_or(1, |e| e.min_bytes(header.encoding));
    let nf = face_el.map_or(0, |e| e.count);
    let mut soup = PolygonSoup {
        positions: Vec::with_capacity(capped(u64::from(layout.vertex_count), body.len(), min_v)),
        indices: Vec::with_capacity(capped(nf.saturating_mul(3), body.len(), min_f)),
        face_ends: Vec::with_capacity(capped(nf, body.len(), min_f)),
    };

    match header.encoding {
        Encoding::Ascii => {
            let text = utf8_text(body, header.lines)?;
            let mut r = AsciiBody {
                toks: Tokens::new(text, header.lines),
            };
            read_body(&header, &layout, &mut r, &mut soup)?;
        }
        Encoding::Little | Encoding::Big => {
            let mut r = BinBody {
                bytes,
                pos: header.body_start,
                big: header.encoding == Encoding::Big,
            };
            read_body(&header, &layout, &mut r, &mut soup)?;
        }
    }
    if soup.face_count() == 0 {
        return Err(ParseError::new(
            Location::File,
            "the file declares no faces; a mesh needs at least one",
        ));
    }
    Ok(soup)
}

fn header(bytes: &[u8]) -> Result<Header<'_>, ParseError> {
    let mut pos = 0usize;
    let mut no = 0usize;
    let mut encoding = None;
    let mut elements: Vec<Element<'_>> = Vec::new();
    loop {
        let rest = bytes.get(pos..).unwrap_or(&[]);
        if rest.is_empty() {
            return Err(ParseError::new(
                Location::Line(no + 1),
                "the header has no 'end_header' line (truncated, or not a PLY file)",
            ));
        }
        let (raw, next) = match rest.iter().position(|&b| b == b'\n') {
            Some(i) => (rest.get(..i).unwrap_or(&[]), pos + i + 1),
            None => (rest, bytes.len()),
        };
        pos = next;
        no += 1;
        let line = std::str::from_utf8(raw).map_err(|_| {
            ParseError::new(
                Location::Line(no),
                if no == 1 {
                    "not a PLY file: the first line must be 'ply'"
                } else {
                    "header line is not valid UTF-8 text"
                },
            )
        })?;
        let line = line.strip_suffix('\r').unwrap_or(line);
        let at = Location::Line(no);
        let mut t = line.split_ascii_whitespace();
        if no == 1 {
            if line.strip_prefix('\u{feff}').unwrap_or(line).trim_ascii() != "ply" {
                return Err(ParseError::new(
                    at,
                    "not a PLY file: the first line must be 'ply'",
                ));
            }
            continue;
        }
        match t.next() {
            None | Some("comment" | "obj_info") => {}
            Some("format") => {
                encoding = Some(match t.next() {
                    Some("ascii") => Encoding::Ascii,
                    Some("binary_little_endian") => Encoding::Little,
                    Some("binary_big_endian") => Encoding::Big,
                    other => {
                        return Err(ParseError::new(
                            at,
                            format!(
                                "unknown PLY format '{}'; expected ascii, \
                                 binary_little_endian or binary_big_endian",
                                other.unwrap_or("")
                            ),
                        ));
                    }
                });
            }
            Some("element") => {
                let (Some(name), Some(count)) = (t.next(), t.next()) else {
                    return Err(ParseError::new(at, "expected 'element <name> <count>'"));
                };
                let count: u64 = count.parse().map_err(|_| {
                    ParseError::new(
                        at,
                        format!("element count '{count}' is not a non-negative integer"),
                    )
                })?;
                elements.push(Element {
                    name,
                    count,
                    props: Vec::new(),
                    line: no,
                });
            }
            Some("property") => {
                let Some(el) = elements.last_mut() else {
                    return Err(ParseError::new(at, "'property' before any 'element'"));
                };
                el.props.push(property(&mut t, at)?);
            }
            Some("end_header") => {
                let encoding = encoding
                    .ok_or_else(|| ParseError::new(at, "the header has no 'format' line"))?;
                return Ok(Header {
                    encoding,
                    elements,
                    body_start: pos,
                    lines: no,
                });
            }
            Some(other) => {
                return Err(ParseError::new(
                    at,
                    format!("unknown header line starting with '{other}'"),
                ));
            }
        }
    }
}

fn property<'h>(
    t: &mut impl Iterator<Item = &'h str>,
    at: Location,
) -> Result<Property<'h>, ParseError> {
    let scalar = |name: Option<&str>| {
        let name = name.unwrap_or("");
        Scalar::from_name(name)
            .ok_or_else(|| ParseError::new(at, format!("unknown property type '{name}'")))
    };
    let first = t.next();
    let kind = if first == Some("list") {
        let count = scalar(t.next())?;
        let item = scalar(t.next())?;
        if count.is_float() {
            return Err(ParseError::new(
                at,
                "a list's count type must be an integer type",
            ));
        }
        Kind::List { count, item }
    } else {
        Kind::Scalar(scalar(first)?)
    };
    let name = t
        .next()
        .ok_or_else(|| ParseError::new(at, "property has no name"))?;
    Ok(Property { name, kind })
}

fn layout(h: &Header<'_>) -> Result<Layout, ParseError> {
    let end = Location::Line(h.lines);
    let vertex = h
        .elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or_else(|| ParseError::new(end, "the header declares no 'element vertex'"))?;
    let face = h
        .elements
        .iter()
        .position(|e| e.name == "face")
        .ok_or_else(|| {
            ParseError::new(
                end,
                "the header declares no 'element face' (a point cloud has no surface)",
            )
        })?;
    let (Some(v), Some(f)) = (h.elements.get(vertex), h.elements.get(face)) else {
        return Err(ParseError::new(end, "internal: element lookup failed"));
    };
    let mut xyz = [0usize; 3];
    for (slot, axis) in xyz.iter_mut().zip(["x", "y", "z"]) {
        *slot = v
            .props
            .iter()
            .position(|p| p.name == axis && matches!(p.kind, Kind::Scalar(_)))
            .ok_or_else(|| {
                ParseError::new(
                    Location::Line(v.line),
                    format!("element vertex has no scalar property '{axis}'"),
                )
            })?;
    }
    let corners = f
        .props
        .iter()
        .position(|p| {
            matches!(p.name, "vertex_indices" | "vertex_index")
                && matches!(p.kind, Kind::List { item, .. } if !item.is_float())
        })
        .ok_or_else(|| {
            ParseError::new(
                Location::Line(f.line),
                "element face has no integer list property 'vertex_indices' (or 'vertex_index')",
            )
        })?;
    let vertex_count = u32::try_from(v.count).map_err(|_| {
        ParseError::new(
            Location::Line(v.line),
            format!(
                "{} vertices are more than the 4294967295 we can index",
                v.count
            ),
        )
    })?;
    Ok(Layout {
        vertex,
        xyz,
        face,
        corners,
        vertex_count,
    })
}

/// Fails fast when the declared elements cannot fit in the body: no count from
/// the header is trusted further than the bytes that back it.
fn check_sizes(h: &Header<'_>, body_len: usize) -> Result<(), ParseError> {
    // An ASCII body's last value may lack its separator.
    let slack = u64::from(h.encoding == Encoding::Ascii);
    let available = (body_len as u64).saturating_add(slack);
    let mut total = 0u64;
    for e in &h.elements {
        let need = e
            .count
            .checked_mul(e.min_bytes(h.encoding))
            .and_then(|n| n.checked_add(total));
        match need {
            Some(n) if n <= available => total = n,
            _ => {
                return Err(ParseError::new(
                    Location::Line(e.line),
                    format!(
                        "header declares {} '{}' elements, more than the {body_len} bytes \
                         after the header can hold (truncated file or wrong counts)",
                        e.count, e.name
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// One way of reading body values (ASCII tokens or binary numbers).
trait Body {
    /// Where the data ran out, for "truncated" errors.
    fn end(&self) -> Location;
    /// Reads a value as a number, with where it is; `None` at the end of the
    /// data, `Err` for a value that is not a number of its type.
    fn number(&mut self, s: Scalar) -> Result<Option<(f64, Location)>, ParseError>;
    /// Skips `n` values of type `s`; `false` when the data ends first.
    fn skip(&mut self, s: Scalar, n: u64) -> bool;
}

struct AsciiBody<'a> {
    toks: Tokens<'a>,
}

impl Body for AsciiBody<'_> {
    fn end(&self) -> Location {
        Location::Line(self.toks.end_line())
    }

    fn number(&mut self, s: Scalar) -> Result<Option<(f64, Location)>, ParseError> {
        let Some((no, tok)) = self.toks.next_tok() else {
            return Ok(None);
        };
        let at = Location::Line(no);
        if s.is_float() {
            coord(tok, no).map(|v| Some((v, at)))
        } else {
            tok.parse::<i64>()
                .map(|v| Some((v as f64, at)))
                .map_err(|_| {
                    ParseError::new(
                        at,
                        format!("'{tok}' is not an integer, as its property type requires"),
                    )
                })
        }
    }

    fn skip(&mut self, _s: Scalar, n: u64) -> bool {
        for _ in 0..n {
            if self.toks.next_tok().is_none() {
                return false;
            }
        }
        true
    }
}

struct BinBody<'a> {
    bytes: &'a [u8],
    pos: usize,
    big: bool,
}

impl BinBody<'_> {
    /// The next `N` bytes in little-endian order.
    fn take<const N: usize>(&mut self) -> Option<[u8; N]> {
        let end = self.pos.checked_add(N)?;
        let mut b: [u8; N] = self.bytes.get(self.pos..end)?.try_into().ok()?;
        self.pos = end;
        if self.big {
            b.reverse();
        }
        Some(b)
    }
}

impl Body for BinBody<'_> {
    fn end(&self) -> Location {
        Location::Byte(self.pos as u64)
    }

    fn number(&mut self, s: Scalar) -> Result<Option<(f64, Location)>, ParseError> {
        let at = Location::Byte(self.pos as u64);
        let v = match s {
            Scalar::I8 => self.take::<1>().map(|b| f64::from(i8::from_le_bytes(b))),
            Scalar::U8 => self.take::<1>().map(|b| f64::from(u8::from_le_bytes(b))),
            Scalar::I16 => self.take::<2>().map(|b| f64::from(i16::from_le_bytes(b))),
            Scalar::U16 => self.take::<2>().map(|b| f64::from(u16::from_le_bytes(b))),
            Scalar::I32 => self.take::<4>().map(|b| f64::from(i32::from_le_bytes(b))),
            Scalar::U32 => self.take::<4>().map(|b| f64::from(u32::from_le_bytes(b))),
            Scalar::F32 => self.take::<4>().map(|b| f64::from(f32::from_le_bytes(b))),
            Scalar::F64 => self.take::<8>().map(f64::from_le_bytes),
        };
        Ok(v.map(|v| (v, at)))
    }

    fn skip(&mut self, s: Scalar, n: u64) -> bool {
        let end = usize::try_from(n)
            .ok()
            .and_then(|n| n.checked_mul(s.size()))
            .and_then(|len| self.pos.checked_add(len));
        match end {
            Some(end) if end <= self.bytes.len() => {
                self.pos = end;
                true
            }
            _ => false,
        }
    }
}

/// The "file ends inside" error for instance `i` of `e`.
fn truncated(r: &impl Body, e: &Element<'_>, i: u64) -> ParseError {
    ParseError::new(
        r.end(),
        format!(
            "file ends inside '{}' element {i} of {} (truncated?)",
            e.name, e.count
        ),
    )
}

fn read_body(
    h: &Header<'_>,
    layout: &Layout,
    r: &mut impl Body,
    soup: &mut PolygonSoup,
) -> Result<(), ParseError> {
    let mut corners: Vec<u32> = Vec::with_capacity(8);
    for (ei, e) in h.elements.iter().enumerate() {
        if e.props.is_empty() {
            continue;
        }
        if ei == layout.vertex {
            // Which coordinate (if any) each property of a vertex is.
            let roles: Vec<Option<usize>> = (0..e.props.len())
                .map(|pi| layout.xyz.iter().position(|&x| x == pi))
                .collect();
            for i in 0..e.count {
                let mut p = [0.0f64; 3];
                for (prop, role) in e.props.iter().zip(&roles) {
                    match prop.kind {
                        Kind::Scalar(s) => {
                            let (v, at) = r.number(s)?.ok_or_else(|| truncated(r, e, i))?;
                            if let Some(slot) = role.and_then(|axis| p.get_mut(axis)) {
                                if !v.is_finite() {
                                    return Err(ParseError::new(
                                        at,
                                        format!(
                                            "coordinate {} of vertex {i} is not finite ({v})",
                                            prop.name
                                        ),
                                    ));
                                }
                                *slot = v;
                            }
                        }
                        Kind::List { count, item } => skip_list(r, count, item, e, i)?,
                    }
                }
                soup.positions.push(p);
            }
        } else if ei == layout.face {
            for i in 0..e.count {
                for (pi, prop) in e.props.iter().enumerate() {
                    match prop.kind {
                        Kind::Scalar(s) => {
                            if !r.skip(s, 1) {
                                return Err(truncated(r, e, i));
                            }
                        }
                        Kind::List { count, item } if pi == layout.corners => {
                            let (k, at) = list_len(r, count)?.ok_or_else(|| truncated(r, e, i))?;
                            if k < 3 {
                                return Err(ParseError::new(
                                    at,
                                    format!("face {i} has {k} corners; a face needs at least 3"),
                                ));
                            }
                            corners.clear();
                            for _ in 0..k {
                                let (v, vat) = r.number(item)?.ok_or_else(|| truncated(r, e, i))?;
                                if !(v >= 0.0 && v < f64::from(layout.vertex_count)) {
                                    return Err(ParseError::new(
                                        vat,
                                        format!(
                                            "face {i} refers to vertex {v}, but there are only {} \
                                             vertices (0-based)",
                                            layout.vertex_count
                                        ),
                                    ));
                                }
                                corners.push(v as u32);
                            }
                            push_face(soup, &corners, at)?;
                        }
                        Kind::List { count, item } => skip_list(r, count, item, e, i)?,
                    }
                }
            }
        } else if let Some((per_instance, ty)) = fixed_row(e) {
            // Only scalars of one type: skip the whole element at once.
            let all = e.count.checked_mul(per_instance);
            if !all.is_some_and(|n| r.skip(ty, n)) {
                return Err(truncated(r, e, 0));
            }
        } else {
            for i in 0..e.count {
                for prop in &e.props {
                    match prop.kind {
                        Kind::Scalar(s) => {
                            if !r.skip(s, 1) {
                                return Err(truncated(r, e, i));
                            }
                        }
                        Kind::List { count, item } => skip_list(r, count, item, e, i)?,
                    }
                }
            }
        }
    }
    Ok(())
}

/// For an element whose properties are all of one scalar type: (values per
/// instance, that type); skipping it is then one jump.
fn fixed_row(e: &Element<'_>) -> Option<(u64, Scalar)> {
    let mut ty = None;
    for p in &e.props {
        match (p.kind, ty) {
            (Kind::Scalar(s), None) => ty = Some(s),
            (Kind::Scalar(s), Some(t)) if s == t => {}
            _ => return None,
        }
    }
    ty.map(|t| (e.props.len() as u64, t))
}

/// Reads a list's length; an error for a negative one.
fn list_len(r: &mut impl Body, count: Scalar) -> Result<Option<(u64, Location)>, ParseError> {
    let Some((k, at)) = r.number(count)? else {
        return Ok(None);
    };
    if k < 0.0 {
        return Err(ParseError::new(at, format!("list length {k} is negative")));
    }
    // Count types are integers (checked in the header), so `k` is whole.
    Ok(Some((k as u64, at)))
}

fn skip_list(
    r: &mut impl Body,
    count: Scalar,
    item: Scalar,
    e: &Element<'_>,
    i: u64,
) -> Result<(), ParseError> {
    let (k, _) = list_len(r, count)?.ok_or_else(|| truncated(r, e, i))?;
    if r.skip(item, k) {
        Ok(())
    } else {
        Err(truncated(r, e, i))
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

    /// Appends `v` as the scalar `ty` in the given byte order.
    fn put(out: &mut Vec<u8>, ty: &str, v: f64, big: bool) {
        let mut b = match ty {
            "char" | "int8" => (v as i8).to_le_bytes().to_vec(),
            "uchar" | "uint8" => (v as u8).to_le_bytes().to_vec(),
            "short" | "int16" => (v as i16).to_le_bytes().to_vec(),
            "ushort" | "uint16" => (v as u16).to_le_bytes().to_vec(),
            "int" | "int32" => (v as i32).to_le_bytes().to_vec(),
            "uint" | "uint32" => (v as u32).to_le_bytes().to_vec(),
            "float" | "float32" => (v as f32).to_le_bytes().to_vec(),
            "double" | "float64" => v.to_le_bytes().to_vec(),
            _ => panic!("type {ty}"),
        };
        if big {
            b.reverse();
        }
        out.extend_from_slice(&b);
    }

    /// Options of the test-only PLY writer.
    #[derive(Debug, Clone)]
    struct Style {
        format: u8,
        coord: &'static str,
        count: &'static str,
        index: &'static str,
        extras: bool,
    }

    /// A test-only PLY writer: the soup, with (if `extras`) extra vertex and face
    /// properties, a list on the vertices and another element to read past.
    fn write_ply(s: &PolygonSoup, st: &Style) -> Vec<u8> {
        let format = ["ascii", "binary_little_endian", "binary_big_endian"][st.format as usize % 3];
        let mut h = format!("ply\nformat {format} 1.0\ncomment by a test\n");
        let _ = writeln!(h, "element vertex {}", s.positions.len());
        if st.extras {
            h.push_str("property uchar red\nproperty list uchar int16 junk\n");
        }
        let _ = write!(h, "property {0} x\nproperty {0} y\n", st.coord);
        if st.extras {
            h.push_str("property double nx\n");
        }
        let _ = writeln!(h, "property {} z", st.coord);
        let _ = writeln!(h, "element face {}", s.face_count());
        if st.extras {
            h.push_str("property list uchar float texcoord\nproperty int flags\n");
        }
        let _ = writeln!(h, "property list {} {} vertex_indices", st.count, st.index);
        if st.extras {
            h.push_str(
                "obj_info after\nelement edge 2\nproperty int vertex1\nproperty int vertex2\n",
            );
        }
        h.push_str("end_header\n");
        let mut out = h.into_bytes();
        let ascii = st.format.is_multiple_of(3);
        let big = st.format % 3 == 2;
        // Each row is a list of (type, value); ASCII writes one row per line.
        let mut rows: Vec<Vec<(&str, f64)>> = Vec::new();
        for p in &s.positions {
            let mut r = Vec::new();
            if st.extras {
                r.extend([
                    ("uchar", 7.0),
                    ("uchar", 2.0),
                    ("int16", -3.0),
                    ("int16", 4.0),
                ]);
            }
            r.extend([(st.coord, p[0]), (st.coord, p[1])]);
            if st.extras {
                r.push(("double", 0.25));
            }
            r.push((st.coord, p[2]));
            rows.push(r);
        }
        for f in s.faces() {
            let mut r = Vec::new();
            if st.extras {
                r.extend([
                    ("uchar", 2.0),
                    ("float", 0.5),
                    ("float", 0.75),
                    ("int", -1.0),
                ]);
            }
            r.push((st.count, f.len() as f64));
            r.extend(f.iter().map(|&i| (st.index, f64::from(i))));
            rows.push(r);
        }
        if st.extras {
            rows.push(vec![("int", 0.0), ("int", 1.0)]);
            rows.push(vec![("int", 1.0), ("int", 2.0)]);
        }
        for r in rows {
            if ascii {
                let line: Vec<String> = r
                    .iter()
                    .map(|&(ty, v)| {
                        if ty.starts_with("float") || ty == "double" {
                            format!("{v:?}")
                        } else {
                            format!("{}", v as i64)
                        }
                    })
                    .collect();
                out.extend_from_slice(line.join(" ").as_bytes());
                out.push(b'\n');
            } else {
                for (ty, v) in r {
                    put(&mut out, ty, v, big);
                }
            }
        }
        out
    }

    fn style_strategy() -> impl Strategy<Value = Style> {
        (
            0u8..3,
            prop::sample::select(&["float", "double", "float32", "float64"][..]),
            prop::sample::select(&["uchar", "uint8", "int", "ushort"][..]),
            prop::sample::select(&["int", "uint", "int32", "uint32"][..]),
            any::<bool>(),
        )
            .prop_map(|(format, coord, count, index, extras)| Style {
                format,
                coord,
                count,
                index,
                extras,
            })
    }

    fn style(format: u8) -> Style {
        Style {
            format,
            coord: "float",
            count: "uchar",
            index: "int",
            extras: true,
        }
    }

    fn square() -> PolygonSoup {
        let mut s = PolygonSoup {
            positions: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [0.0, 1.0, 0.5],
            ],
            ..PolygonSoup::default()
        };
        s.push_face(&[0, 1, 2, 3]);
        s.push_face(&[3, 2, 1]);
        s
    }

    #[test]
    fn ascii_and_both_binary_byte_orders() {
        for format in 0..3 {
            let s = parse(&write_ply(&square(), &style(format))).unwrap();
            assert_eq!(s, square(), "format {format}");
        }
    }

    #[test]
    fn hand_written_ascii_with_crlf_and_vertex_index() {
        let text = "ply\r\nformat ascii 1.0\r\ncomment made by hand\r\n\
            element vertex 3\r\nproperty float32 x\r\nproperty float32 y\r\nproperty float32 z\r\n\
            element face 1\r\nproperty list uint8 int32 vertex_index\r\nend_header\r\n\
            0 0 0\r\n1 0 0\r\n0 1 0\r\n3 0 1 2\r\n";
        let s = parse(text.as_bytes()).unwrap();
        assert_eq!(faces(&s), vec![vec![0, 1, 2]]);
        assert_eq!(s.positions[2], [0.0, 1.0, 0.0]);
    }

    #[test]
    fn hand_written_big_endian_with_integer_coordinates() {
        let mut b = b"ply\nformat binary_big_endian 1.0\nelement vertex 3\n\
            property short x\nproperty short y\nproperty short z\nelement face 1\n\
            property list uchar ushort vertex_indices\nend_header\n"
            .to_vec();
        for v in [[0i16, 0, 0], [-2, 0, 0], [0, 300, 0]] {
            for c in v {
                b.extend_from_slice(&c.to_be_bytes());
            }
        }
        b.push(3);
        for i in [0u16, 1, 2] {
            b.extend_from_slice(&i.to_be_bytes());
        }
        let s = parse(&b).unwrap();
        assert_eq!(
            s.positions,
            vec![[0.0; 3], [-2.0, 0.0, 0.0], [0.0, 300.0, 0.0]]
        );
        assert_eq!(faces(&s), vec![vec![0, 1, 2]]);
    }

    #[test]
    fn a_byte_order_mark_is_accepted() {
        let mut b = "\u{feff}".as_bytes().to_vec();
        b.extend(write_ply(&square(), &style(2)));
        assert_eq!(parse(&b).unwrap(), square());
    }

    #[test]
    fn faces_before_vertices() {
        let text = "ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\n\
            element vertex 3\nproperty double x\nproperty double y\nproperty double z\nend_header\n\
            3 2 1 0\n0 0 0\n1 0 0\n0 1 0\n";
        let s = parse(text.as_bytes()).unwrap();
        assert_eq!(faces(&s), vec![vec![2, 1, 0]]);
        assert_eq!(s.positions.len(), 3);
    }

    /// The binary little-endian square: header length, and where vertex 1's y and
    /// face 0's list are (float coordinates, no extras).
    fn plain_binary() -> (Vec<u8>, usize) {
        let st = Style {
            extras: false,
            ..style(1)
        };
        let b = write_ply(&square(), &st);
        let body = b.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
        (b, body)
    }

    #[test]
    fn binary_errors_give_byte_offsets() {
        let (b, body) = plain_binary();
        let mut nan = b.clone();
        let y1 = body + 12 + 4;
        nan[y1..y1 + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        let e = parse(&nan).unwrap_err();
        assert_eq!(e.location, Location::Byte(y1 as u64), "{e}");
        assert!(e.message.contains("not finite"), "{e}");

        // Face 0: count at body + 48, then its corners (int32).
        let f0 = body + 4 * 12;
        let mut oob = b.clone();
        oob[f0 + 1 + 8..f0 + 1 + 12].copy_from_slice(&4i32.to_le_bytes());
        let e = parse(&oob).unwrap_err();
        assert_eq!(e.location, Location::Byte((f0 + 9) as u64), "{e}");
        assert!(e.message.contains("vertex 4"), "{e}");
        oob[f0 + 9..f0 + 13].copy_from_slice(&(-1i32).to_le_bytes());
        assert_eq!(
            parse(&oob).unwrap_err().location,
            Location::Byte((f0 + 9) as u64)
        );

        let mut two = b.clone();
        two[f0] = 2;
        let e = parse(&two).unwrap_err();
        assert_eq!(e.location, Location::Byte(f0 as u64), "{e}");
        assert!(e.message.contains("2 corners"), "{e}");

        let cut = &b[..b.len() - 3];
        let e = parse(cut).unwrap_err();
        assert_eq!(e.location, Location::Byte((b.len() - 4) as u64), "{e}");
        assert!(e.message.contains("truncated"), "{e}");
    }

    #[test]
    fn ascii_body_errors_name_their_line() {
        let text = String::from_utf8(write_ply(
            &square(),
            &Style {
                extras: false,
                ..style(0)
            },
        ))
        .unwrap();
        // 10 header lines; vertices on lines 11-14, faces on 15-16.
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        lines[11] = "1.0 inf 0.0".into();
        let e = parse(lines.join("\n").as_bytes()).unwrap_err();
        assert_eq!(e.location, Location::Line(12), "{e}");
        assert!(e.message.contains("not finite"), "{e}");
        lines[11] = "1.0 0.0 0.0".into();
        lines[15] = "3 3 2 9".into();
        let e = parse(lines.join("\n").as_bytes()).unwrap_err();
        assert_eq!(e.location, Location::Line(16), "{e}");
        assert!(e.message.contains("vertex 9"), "{e}");
        lines[15] = "2 3 2".into();
        let e = parse(lines.join("\n").as_bytes()).unwrap_err();
        assert_eq!(e.location, Location::Line(16), "{e}");
        lines[15] = "3 3 2.5 1".into();
        let e = parse(lines.join("\n").as_bytes()).unwrap_err();
        assert_eq!(e.location, Location::Line(16), "{e}");
        assert!(e.message.contains("'2.5'"), "{e}");
        lines[15] = "3 3 2".into();
        let e = parse(lines.join("\n").as_bytes()).unwrap_err();
        assert_eq!(e.location, Location::Line(17), "{e}");
        assert!(e.message.contains("truncated"), "{e}");
        let mut bytes = text.clone().into_bytes();
        bytes[text.find("0.0 1.0 0.5").unwrap()] = 0xfe;
        let e = parse(&bytes).unwrap_err();
        assert_eq!(e.location, Location::Line(14), "{e}");
    }

    #[test]
    fn huge_declared_counts_fail_fast() {
        for format in ["ascii", "binary_little_endian"] {
            let text = format!(
                "ply\nformat {format} 1.0\nelement vertex 300000000000\nproperty float x\n\
                 property float y\nproperty float z\nelement face 1\n\
                 property list uchar int vertex_indices\nend_header\n0 0 0\n"
            );
            let e = parse(text.as_bytes()).unwrap_err();
            assert_eq!(e.location, Location::Line(3), "{format}: {e}");
        }
        // Multiplication overflow is an error, not a wrap-around.
        let text = "ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\n\
            property float y\nproperty float z\nelement face 18446744073709551615\n\
            property list uchar int vertex_indices\nproperty double a\nend_header\n";
        assert_eq!(
            parse(text.as_bytes()).unwrap_err().location,
            Location::Line(7)
        );
        // A property-less element with a huge count costs nothing to read past.
        let (b, body) = plain_binary();
        let mut big = b[..body - 11].to_vec();
        big.extend_from_slice(b"element nothing 18446744073709551615\nend_header\n");
        big.extend_from_slice(&b[body..]);
        assert_eq!(parse(&big).unwrap(), square());
    }

    #[test]
    fn header_errors_name_their_line() {
        let ok = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
            property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\
            0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
        assert!(parse(ok.as_bytes()).is_ok());
        let cases = [
            ("ply\n", "plyx\n", 1),
            ("format ascii 1.0", "format binary_middle_endian 1.0", 2),
            ("element vertex 3", "element vertex -3", 3),
            ("property float x", "property quad x", 4),
            ("property float x", "property float", 4),
            ("property float x", "propertee float x", 4),
            ("property float z", "property float w", 3),
            ("vertex_indices", "vertex_ids", 7),
            ("list uchar int", "list float int", 8),
            ("element face 1", "element facet 1", 9),
            ("element vertex 3", "element vertex 4294967296", 3),
            ("format ascii 1.0\n", "", 8),
            ("end_header\n", "", 9),
        ];
        for (from, to, line) in cases {
            let bad = ok.replacen(from, to, 1);
            let e = parse(bad.as_bytes()).unwrap_err();
            assert_eq!(e.location, Location::Line(line), "{to:?}: {e}");
        }
        assert_eq!(parse(b"").unwrap_err().location, Location::File);
        assert_eq!(
            parse(b"ply\nformat ascii 1.0\n\xff\n")
                .unwrap_err()
                .location,
            Location::Line(3)
        );
        let no_faces = ok
            .replace("element face 1", "element face 0")
            .replace("3 0 1 2\n", "");
        assert_eq!(
            parse(no_faces.as_bytes()).unwrap_err().location,
            Location::File
        );
    }

    proptest! {
        #[test]
        fn soups_round_trip(s in soup_strategy(), st in style_strategy()) {
            let bytes = write_ply(&s, &st);
            let mut want = s.clone();
            // ASCII keeps the written digits; binary float32 rounds to f32.
            if st.format % 3 != 0 && matches!(st.coord, "float" | "float32") {
                for p in want.positions.iter_mut().flatten() {
                    *p = f64::from(*p as f32);
                }
                // f32 overflow to infinity is refused by the parser.
                if want.positions.iter().flatten().any(|v| !v.is_finite()) {
                    prop_assert!(parse(&bytes).is_err());
                    return Ok(());
                }
            }
            let back = parse(&bytes).map_err(|e| TestCaseError::fail(format!("{e} {st:?}")))?;
            prop_assert_eq!(back, want);
        }

        #[test]
        fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
            let _ = parse(&bytes);
        }

        #[test]
        fn mutated_files_never_panic(
            st in style_strategy(),
            edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
            cut in any::<prop::sample::Index>(),
        ) {
            let mut b = write_ply(&square(), &st);
            for (i, v) in edits {
                let at = i.index(b.len());
                b[at] = v;
            }
            b.truncate(cut.index(b.len() + 1).max(1));
            if let Ok(s) = parse(&b) {
                let n = s.positions.len() as u32;
                prop_assert!(s.indices.iter().all(|&i| i < n));
                prop_assert!(s.positions.iter().flatten().all(|v| v.is_finite()));
            }
        }

        #[test]
        fn ply_like_text_never_panics(text in tokenish(&[
            "ply\n", "format ascii 1.0\n", "format binary_big_endian 1.0\n", "element vertex",
            "element face", "property float x\n", "property float y\n", "property float z\n",
            "property list uchar int vertex_indices\n", "property list int int junk\n",
            "end_header\n",
        ])) {
            let _ = parse(text.as_bytes());
        }
    }
}
