//! From two photographs of a plane to a verified homography: features in both (concurrently),
//! ratio-test matches, then the robust fit ([`crate::homography::find_homography_ransac`]),
//! whose significance test refuses a consensus no larger than chance.

use super::matching::{match_descriptors, Match, MatchOptions};
use super::{detect_features, Features, SiftOptions};
use crate::homography::{find_homography_ransac, HomographyFit};
use crate::image::{ImageView, Pixel};
use crate::ransac::RansacOptions;
use crate::{Error, Result};

/// The outcome of [`homography_from_images`].
#[derive(Debug, Clone, PartialEq)]
pub struct ImageHomography {
    /// `dst_from_src` and its inlier mask over `matches`.
    pub fit: HomographyFit,
    pub src_features: Features,
    pub dst_features: Features,
    /// Matches from source to destination keypoints (query = source).
    pub matches: Vec<Match>,
}

/// Detect, match and robustly fit `dst_from_src` (pixels) between two images.
///
/// Errors: those of the three steps; `NotEnoughPoints` when fewer than 4 matches survive the
/// ratio test; `NoConsensus` when no homography is supported by more matches than chance.
pub fn homography_from_images<S: Pixel, D: Pixel>(
    src: &ImageView<S>,
    dst: &ImageView<D>,
    sift: &SiftOptions,
    matching: &MatchOptions,
    ransac: &RansacOptions,
) -> Result<ImageHomography> {
    sift.check()?;
    ransac.check()?;
    let (a, b) = super::in_pool(sift.threads, || rayon::join(|| detect_features(src, None, sift), || detect_features(dst, None, sift)));
    let (src_features, dst_features) = (a?, b?);
    let matches = match_descriptors(&src_features.descriptors, &dst_features.descriptors, matching)?;
    if matches.len() < 4 {
        return Err(Error::not_enough(
            format!("a homography from matches ({} and {} keypoints)", src_features.keypoints.len(), dst_features.keypoints.len()),
            4,
            matches.len(),
        ));
    }
    let s: Vec<[f64; 2]> = matches.iter().map(|m| [src_features.keypoints[m.query].x, src_features.keypoints[m.query].y]).collect();
    let d: Vec<[f64; 2]> = matches.iter().map(|m| [dst_features.keypoints[m.train].x, dst_features.keypoints[m.train].y]).collect();
    let fit = find_homography_ransac(&s, &d, ransac)?;
    Ok(ImageHomography { fit, src_features, dst_features, matches })
}
