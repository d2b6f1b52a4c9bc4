//! ArUco dictionaries: the codes of a marker family and the look-up of a sampled marker among them.

use super::dictionaries::DICTIONARIES;
use crate::error::{Error, Result};

/// A family of square markers of `bits x bits` inner bits inside a one-bit black border, as
/// OpenCV's `cv2.aruco.Dictionary`.
#[derive(Debug)]
pub struct Dictionary {
    /// OpenCV's name, e.g. `DICT_4X4_50`.
    pub name: &'static str,
    /// Inner bits per side.
    pub bits: usize,
    /// How many bit errors the family's minimum distance can correct (OpenCV's `maxCorrectionBits`).
    pub max_correction: usize,
    /// Marker `id`'s inner bits, row-major from its top-left corner, first bit most significant,
    /// 1 = white.
    pub codes: &'static [u64],
}

impl Dictionary {
    /// The predefined dictionary of OpenCV's name (`DICT_4X4_50`, ..., `DICT_7X7_1000`,
    /// `DICT_ARUCO_ORIGINAL`, `DICT_APRILTAG_36h11`, ...; case-insensitive).
    pub fn named(name: &str) -> Result<&'static Dictionary> {
        DICTIONARIES.iter().find(|d| d.name.eq_ignore_ascii_case(name)).ok_or_else(|| {
            let names: Vec<&str> = DICTIONARIES.iter().map(|d| d.name).collect();
            Error::invalid("dictionary", format!("expected one of {}, got {name:?}", names.join(", ")))
        })
    }

    /// Every predefined dictionary.
    pub fn all() -> &'static [Dictionary] {
        DICTIONARIES
    }

    /// (id, quarter turns) of the code nearest to `code` (inner bits as sampled from the quad's
    /// first corner, same layout as `codes`) among the four rotations of each marker, if it is
    /// within `max_errors` bits. `turns` clockwise quarter turns of the sampled bits give the
    /// marker's code.
    pub fn identify(&self, code: u64, max_errors: usize) -> Option<(usize, usize)> {
        let mut rotated = [code; 4];
        for t in 1..4 {
            rotated[t] = rotate(rotated[t - 1], self.bits);
        }
        let mut best: Option<(u32, usize, usize)> = None;
        for (id, &c) in self.codes.iter().enumerate() {
            for (t, &r) in rotated.iter().enumerate() {
                let d = (c ^ r).count_ones();
                if best.is_none_or(|b| d < b.0) {
                    best = Some((d, id, t));
                }
            }
        }
        best.filter(|b| b.0 as usize <= max_errors).map(|b| (b.1, b.2))
    }
}

/// The bits of an `n x n` code turned a quarter clockwise on screen: out[r][c] = in[n-1-c][r].
pub(crate) fn rotate(code: u64, n: usize) -> u64 {
    let bit = |v: u64, r: usize, c: usize| (v >> (n * n - 1 - (r * n + c))) & 1;
    let mut out = 0;
    for r in 0..n {
        for c in 0..n {
            out |= bit(code, n - 1 - c, r) << (n * n - 1 - (r * n + c));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_each_marker_in_any_rotation_and_corrects_errors() {
        let d = Dictionary::named("dict_6x6_250").unwrap();
        assert_eq!((d.bits, d.codes.len()), (6, 250));
        for id in [0, 17, 249] {
            let mut c = d.codes[id];
            for turns_back in 0..4 {
                // c is the code turned `turns_back` quarters anticlockwise: as many clockwise undo it.
                let (got, t) = d.identify(c, 0).expect("found");
                assert_eq!((got, t), (id, turns_back));
                c = rotate(rotate(rotate(c, 6), 6), 6);
            }
            assert_eq!(d.identify(d.codes[id] ^ 0b101, 2).map(|r| r.0), Some(id));
        }
        assert!(Dictionary::named("DICT_3X3_9").is_err());
        assert_eq!(Dictionary::all().len(), 22);
    }
}
