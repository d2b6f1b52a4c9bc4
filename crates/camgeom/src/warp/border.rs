//! Border modes: what a sample outside the source image is.

/// What the interpolation reads where its taps fall outside the source image.
///
/// Whatever the mode, pixels whose source point is outside the footprint are flagged invalid in
/// the mask; the mode decides their value (and that of taps near the edge).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Border {
    /// Outside samples are `border_value` (OpenCV `BORDER_CONSTANT`).
    Constant,
    /// The nearest edge pixel: `aaa|abcd|ddd` (OpenCV `BORDER_REPLICATE`).
    Replicate,
    /// Mirror about the footprint's edge, repeating the edge pixel: `cba|abcd|dcb`
    /// (OpenCV `BORDER_REFLECT`).
    Reflect,
    /// Mirror about the edge pixel's centre, not repeating it: `dcb|abcd|cba`
    /// (OpenCV `BORDER_REFLECT_101`, its default elsewhere).
    Reflect101,
    /// Invalid destination pixels keep their current value (taps of valid pixels that fall
    /// outside replicate the edge). With a fresh destination these pixels are zero.
    Transparent,
}

impl Border {
    /// The source index read for tap `i` along an axis of `n` pixels; `None` = the constant.
    #[inline(always)]
    pub(crate) fn index(self, i: i64, n: i64) -> Option<i64> {
        if (0..n).contains(&i) {
            return Some(i);
        }
        match self {
            Border::Constant => None,
            Border::Replicate | Border::Transparent => Some(i.clamp(0, n - 1)),
            Border::Reflect => {
                let m = i.rem_euclid(2 * n);
                Some(if m >= n { 2 * n - 1 - m } else { m })
            }
            Border::Reflect101 => {
                if n == 1 {
                    return Some(0);
                }
                let m = i.rem_euclid(2 * n - 2);
                Some(if m >= n { 2 * n - 2 - m } else { m })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Border;

    fn row(b: Border, n: i64) -> Vec<Option<i64>> {
        (-4..n + 4).map(|i| b.index(i, n)).collect()
    }

    #[test]
    fn modes_match_opencv_patterns() {
        let s = |v: Vec<Option<i64>>| v.into_iter().map(|o| o.unwrap()).collect::<Vec<_>>();
        assert_eq!(s(row(Border::Replicate, 3)), vec![0, 0, 0, 0, 0, 1, 2, 2, 2, 2, 2]);
        assert_eq!(s(row(Border::Reflect, 3)), vec![2, 2, 1, 0, 0, 1, 2, 2, 1, 0, 0]);
        assert_eq!(s(row(Border::Reflect101, 3)), vec![0, 1, 2, 1, 0, 1, 2, 1, 0, 1, 2]);
        assert_eq!(s(row(Border::Reflect101, 1)), vec![0; 9]);
        assert_eq!(row(Border::Constant, 2)[3], None);
        assert_eq!(row(Border::Constant, 2)[4], Some(0));
    }
}
