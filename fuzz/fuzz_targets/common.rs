//! What every parser promises about a soup it returns.

use tg_core::mesh::Format;

/// Parses `data` as `format`; on success checks the soup's invariants.
pub fn check(format: Format, data: &[u8]) {
    let Ok(soup) = format.parse(data) else {
        return;
    };
    let n = soup.positions.len();
    assert!(n > 0 && soup.face_count() > 0, "empty soup accepted");
    assert!(
        soup.positions.iter().flatten().all(|v| v.is_finite()),
        "non-finite coordinate accepted"
    );
    assert!(
        soup.indices.iter().all(|&i| (i as usize) < n),
        "index out of range accepted"
    );
    assert_eq!(
        soup.face_ends.last().map_or(0, |&e| e as usize),
        soup.indices.len()
    );
    let mut start = 0u32;
    for &end in &soup.face_ends {
        assert!(end >= start + 3, "face with fewer than 3 corners accepted");
        start = end;
    }
}
