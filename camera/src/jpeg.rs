//! JPEG marker-segment walker (ITU T.81 annex B): the APPn segments that carry
//! EXIF, XMP, FLIR FFF and DJI thermal data all sit before the first SOS.
//!
//! # Method
//! From SOI (`FF D8`) each segment is `FF <marker> <u16 BE length> <payload>`,
//! the length counting itself; fill bytes `FF` may precede a marker, and the
//! stand-alone markers (RSTn, TEM) have no length. The walk stops at SOS
//! (entropy-coded data follows) or EOI.

use std::path::Path;

use crate::Error;

/// The SOI marker every JPEG starts with.
pub(crate) const SOI: [u8; 2] = [0xFF, 0xD8];

/// One marker segment before the image data.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Segment<'a> {
    /// The marker byte (`0xE1` = APP1, ...).
    pub marker: u8,
    /// The payload, without marker and length.
    pub data: &'a [u8],
}

/// The segments of a JPEG up to its first SOS.
#[derive(Debug)]
pub(crate) struct Segments<'a> {
    /// Segments in file order.
    pub list: Vec<Segment<'a>>,
    /// True when the walk reached SOS (the header part is complete).
    pub reached_sos: bool,
}

impl<'a> Segments<'a> {
    /// Payloads of every segment with this marker, in order.
    pub fn with_marker(&self, marker: u8) -> impl Iterator<Item = &'a [u8]> + '_ {
        self.list
            .iter()
            .filter(move |s| s.marker == marker)
            .map(|s| s.data)
    }
}

/// True when `bytes` starts with a JPEG SOI marker.
pub(crate) fn is_jpeg(bytes: &[u8]) -> bool {
    bytes.len() >= 3 && bytes[..2] == SOI && bytes[2] == 0xFF
}

/// Walks the marker segments of a JPEG.
///
/// # Errors
/// [`Error::Invalid`] when the file does not start with SOI or a marker is
/// malformed; [`Error::Truncated`] when a segment's length runs past the end.
pub(crate) fn segments<'a>(bytes: &'a [u8], path: &Path) -> Result<Segments<'a>, Error> {
    if !is_jpeg(bytes) {
        return Err(Error::Invalid {
            path: path.to_path_buf(),
            what: "JPEG",
            reason: "no SOI marker at the start".into(),
        });
    }
    let mut list = Vec::new();
    let mut pos = 2usize;
    loop {
        // Skip fill bytes before a marker.
        while pos < bytes.len()
            && bytes[pos] == 0xFF
            && pos + 1 < bytes.len()
            && bytes[pos + 1] == 0xFF
        {
            pos += 1;
        }
        if pos + 1 >= bytes.len() {
            return Ok(Segments {
                list,
                reached_sos: false,
            });
        }
        if bytes[pos] != 0xFF {
            return Err(Error::Invalid {
                path: path.to_path_buf(),
                what: "JPEG",
                reason: format!(
                    "expected a marker at byte {pos}, found 0x{:02x}",
                    bytes[pos]
                ),
            });
        }
        let marker = bytes[pos + 1];
        pos += 2;
        match marker {
            0xDA | 0xD9 => {
                return Ok(Segments {
                    list,
                    reached_sos: marker == 0xDA,
                });
            }
            0xD0..=0xD7 | 0x01 => continue,
            _ => {}
        }
        if pos + 2 > bytes.len() {
            return Err(Error::Truncated {
                path: path.to_path_buf(),
                what: format!(
                    "JPEG segment 0xFF{marker:02X} at byte {} has no length",
                    pos - 2
                ),
            });
        }
        let len = usize::from(u16::from_be_bytes([bytes[pos], bytes[pos + 1]]));
        if len < 2 {
            return Err(Error::Invalid {
                path: path.to_path_buf(),
                what: "JPEG",
                reason: format!(
                    "segment 0xFF{marker:02X} at byte {} has length {len}",
                    pos - 2
                ),
            });
        }
        let end = pos + len;
        if end > bytes.len() {
            return Err(Error::Truncated {
                path: path.to_path_buf(),
                what: format!(
                    "JPEG segment 0xFF{marker:02X} at byte {} needs {len} bytes, {} left",
                    pos - 2,
                    bytes.len() - pos
                ),
            });
        }
        list.push(Segment {
            marker,
            data: &bytes[pos + 2..end],
        });
        pos = end;
    }
}

/// The segments of a JPEG prefix (the first bytes of a file): like
/// [`segments`], but a cut-off segment ends the list instead of failing.
pub(crate) fn segments_of_prefix<'a>(bytes: &'a [u8], path: &Path) -> Segments<'a> {
    let mut end = bytes.len();
    loop {
        match segments(&bytes[..end], path) {
            Ok(s) => return s,
            Err(_) if end > 4 => {
                // Walk again up to the last complete segment.
                let mut pos = 2usize;
                let mut last_good = 2usize;
                while pos + 4 <= end && bytes[pos] == 0xFF {
                    let len = usize::from(u16::from_be_bytes([bytes[pos + 2], bytes[pos + 3]]));
                    if len < 2 || pos + 2 + len > end {
                        break;
                    }
                    pos += 2 + len;
                    last_good = pos;
                }
                if last_good >= end {
                    return Segments {
                        list: Vec::new(),
                        reached_sos: false,
                    };
                }
                end = last_good;
            }
            Err(_) => {
                return Segments {
                    list: Vec::new(),
                    reached_sos: false,
                };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seg(marker: u8, payload: &[u8]) -> Vec<u8> {
        let mut v = vec![0xFF, marker];
        v.extend_from_slice(&u16::try_from(payload.len() + 2).unwrap_or(0).to_be_bytes());
        v.extend_from_slice(payload);
        v
    }

    #[test]
    fn walks_segments_until_sos() -> Result<(), Error> {
        let mut f = SOI.to_vec();
        f.extend(seg(0xE1, b"Exif\0\0abc"));
        f.extend([0xFF, 0xFF]); // fill byte
        f.extend(&seg(0xE3, b"xyz")[1..]);
        f.extend(seg(0xDA, b"\x01"));
        f.extend([1, 2, 3, 0xFF, 0xD9]);
        let s = segments(&f, Path::new("t.jpg"))?;
        assert!(s.reached_sos);
        assert_eq!(s.list.len(), 2);
        assert_eq!(s.list[0].data, b"Exif\0\0abc");
        assert_eq!(s.with_marker(0xE3).next(), Some(&b"xyz"[..]));
        Ok(())
    }

    #[test]
    fn truncated_segment_is_an_error() {
        let mut f = SOI.to_vec();
        f.extend(seg(0xE1, &[0u8; 100]));
        f.truncate(50);
        let e = segments(&f, Path::new("cut.jpg"));
        assert!(matches!(e, Err(Error::Truncated { .. })), "{e:?}");
    }
}
