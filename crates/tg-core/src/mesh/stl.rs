//! Placeholder parser (being written).
use super::{Location, ParseError, PolygonSoup};

pub(crate) fn parse(_bytes: &[u8]) -> Result<PolygonSoup, ParseError> {
    Err(ParseError::new(Location::File, "parser not written yet"))
}
