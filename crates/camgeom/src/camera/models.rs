//! THE list of camera models: one line per model, with COLMAP's name, id and parameter order
//! where COLMAP has the model. A model is a pixel map (one focal length f, or f_x and f_y, with
//! the principal point c_x, c_y; or the size of a full equirectangular image) and a lens
//! ([`crate::lens`]), whose coefficients the model lists under its own names, in its own order.
//! Coefficients of the lens the model does not list keep the lens's defaults (UCM is the EUCM
//! lens with beta = 1).
//!
//! Parameters are in camgeom's pixel convention: (0, 0) is the centre of the top-left pixel
//! (COLMAP's files put (0.5, 0.5) there; [`crate::camera`] and the Python camera files convert).
//!
//! Adding a model of an existing lens is one line here; a new lens is one file in `lens/` and one
//! line in its list.

use crate::error::{Error, Result};
use crate::lens::LensKind;

/// How a model's first parameters give the pixel map.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelMap {
    /// f, c_x, c_y (square pixels: f_x = f_y = f).
    F,
    /// f_x, f_y, c_x, c_y.
    FxFy,
    /// w, h of a full equirectangular image: f_x = w / (2 pi), f_y = h / pi, (c_x, c_y) the image
    /// centre ((w - 1) / 2, (h - 1) / 2).
    Size,
}

impl PixelMap {
    /// Number of parameters of the pixel map.
    pub fn len(self) -> usize {
        match self {
            PixelMap::F => 3,
            PixelMap::FxFy => 4,
            PixelMap::Size => 2,
        }
    }

    /// Always false: every pixel map has parameters.
    pub fn is_empty(self) -> bool {
        false
    }

    /// Names of the pixel map's parameters.
    pub fn names(self) -> &'static [&'static str] {
        match self {
            PixelMap::F => &["f", "cx", "cy"],
            PixelMap::FxFy => &["fx", "fy", "cx", "cy"],
            PixelMap::Size => &["w", "h"],
        }
    }
}

macro_rules! camera_models {
    ($($variant:ident = $id:literal, $name:literal, $colmap:literal, $map:ident, $lens:ident, [$($coef:literal => $slot:literal),* $(,)?];)*) => {
        /// A camera model, chosen at run time (COLMAP's list, OpenCV's and the wide-angle ones).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum CameraModel {
            $($variant),*
        }

        impl CameraModel {
            /// Every model, in the order of the list.
            pub const ALL: &'static [CameraModel] = &[$(CameraModel::$variant),*];

            /// The model's name (COLMAP's where COLMAP has the model).
            pub fn name(self) -> &'static str {
                match self { $(CameraModel::$variant => $name),* }
            }

            /// The model's numeric id: COLMAP's `CameraModelId` for COLMAP's models (the id in
            /// cameras.bin), 100 and up for the others.
            pub fn id(self) -> i32 {
                match self { $(CameraModel::$variant => $id),* }
            }

            /// Does COLMAP have this model (can it be written to cameras.txt / cameras.bin)?
            pub fn is_colmap(self) -> bool {
                match self { $(CameraModel::$variant => $colmap),* }
            }

            /// The pixel map.
            pub fn pixel_map(self) -> PixelMap {
                match self { $(CameraModel::$variant => PixelMap::$map),* }
            }

            /// The lens.
            pub fn lens_kind(self) -> LensKind {
                match self { $(CameraModel::$variant => LensKind::$lens),* }
            }

            /// The model's names of its lens coefficients, in its parameter order.
            pub fn coefficient_names(self) -> &'static [&'static str] {
                match self { $(CameraModel::$variant => &[$($coef),*]),* }
            }

            /// For each of [`Self::coefficient_names`], its index among the lens's coefficients.
            pub fn slots(self) -> &'static [usize] {
                match self { $(CameraModel::$variant => &[$($slot),*]),* }
            }
        }
    };
}

camera_models! {
    // Variant          id   name                          COLMAP  map   lens                   coefficients (name => lens slot)
    SimplePinhole       = 0,  "SIMPLE_PINHOLE",             true,  F,    Pinhole,               [];
    Pinhole             = 1,  "PINHOLE",                    true,  FxFy, Pinhole,               [];
    SimpleRadial        = 2,  "SIMPLE_RADIAL",              true,  F,    BrownConrady,          ["k" => 0];
    Radial              = 3,  "RADIAL",                     true,  F,    BrownConrady,          ["k1" => 0, "k2" => 1];
    OpenCv              = 4,  "OPENCV",                     true,  FxFy, BrownConrady,          ["k1" => 0, "k2" => 1, "p1" => 2, "p2" => 3];
    OpenCvFisheye       = 5,  "OPENCV_FISHEYE",             true,  FxFy, KannalaBrandt,         ["k1" => 0, "k2" => 1, "k3" => 2, "k4" => 3];
    FullOpenCv          = 6,  "FULL_OPENCV",                true,  FxFy, BrownConrady,          ["k1" => 0, "k2" => 1, "p1" => 2, "p2" => 3, "k3" => 4, "k4" => 5, "k5" => 6, "k6" => 7];
    Fov                 = 7,  "FOV",                        true,  FxFy, Fov,                   ["omega" => 0];
    SimpleRadialFisheye = 8,  "SIMPLE_RADIAL_FISHEYE",      true,  F,    KannalaBrandt,         ["k" => 0];
    RadialFisheye       = 9,  "RADIAL_FISHEYE",             true,  F,    KannalaBrandt,         ["k1" => 0, "k2" => 1];
    ThinPrismFisheye    = 10, "THIN_PRISM_FISHEYE",         true,  FxFy, ThinPrismFisheye,      ["k1" => 0, "k2" => 1, "p1" => 2, "p2" => 3, "k3" => 4, "k4" => 5, "sx1" => 6, "sy1" => 7];
    RadTanThinPrismFisheye = 11, "RAD_TAN_THIN_PRISM_FISHEYE", true, FxFy, RadTanThinPrismFisheye, ["k0" => 0, "k1" => 1, "k2" => 2, "k3" => 3, "k4" => 4, "k5" => 5, "p0" => 6, "p1" => 7, "s0" => 8, "s1" => 9, "s2" => 10, "s3" => 11];
    SimpleDivision      = 12, "SIMPLE_DIVISION",            true,  F,    Division,              ["k" => 0];
    Division            = 13, "DIVISION",                   true,  FxFy, Division,              ["k" => 0];
    SimpleFisheye       = 14, "SIMPLE_FISHEYE",             true,  F,    KannalaBrandt,         [];
    Fisheye             = 15, "FISHEYE",                    true,  FxFy, KannalaBrandt,         [];
    Eucm                = 16, "EUCM",                       true,  FxFy, Eucm,                  ["alpha" => 0, "beta" => 1];
    Equirectangular     = 17, "EQUIRECTANGULAR",            true,  Size, Equirectangular,       [];
    OpenCv5             = 100, "OPENCV5",                   false, FxFy, BrownConrady,          ["k1" => 0, "k2" => 1, "p1" => 2, "p2" => 3, "k3" => 4];
    OpenCv12            = 101, "OPENCV12",                  false, FxFy, BrownConrady,          ["k1" => 0, "k2" => 1, "p1" => 2, "p2" => 3, "k3" => 4, "k4" => 5, "k5" => 6, "k6" => 7, "s1" => 8, "s2" => 9, "s3" => 10, "s4" => 11];
    OpenCv14            = 102, "OPENCV14",                  false, FxFy, BrownConrady,          ["k1" => 0, "k2" => 1, "p1" => 2, "p2" => 3, "k3" => 4, "k4" => 5, "k5" => 6, "k6" => 7, "s1" => 8, "s2" => 9, "s3" => 10, "s4" => 11, "tau_x" => 12, "tau_y" => 13];
    Ucm                 = 103, "UCM",                       false, FxFy, Eucm,                  ["alpha" => 0];
    DoubleSphere        = 104, "DOUBLE_SPHERE",             false, FxFy, DoubleSphere,          ["xi" => 0, "alpha" => 1];
    ChapterRadial       = 105, "CHAPTER_RADIAL",            false, FxFy, ChapterRadial,         ["k1" => 0, "k2" => 1];
    LonLat              = 106, "LONLAT",                    false, FxFy, Equirectangular,       [];
    Cylindrical         = 107, "CYLINDRICAL",               false, FxFy, Cylindrical,           [];
    LatLon              = 108, "LATLON",                    false, FxFy, LatLon,                [];
    Stereographic       = 109, "STEREOGRAPHIC",             false, FxFy, Stereographic,         [];
}

impl CameraModel {
    /// The model of a name (case-insensitive), e.g. "OPENCV_FISHEYE".
    pub fn from_name(name: &str) -> Result<Self> {
        CameraModel::ALL.iter().copied().find(|m| m.name().eq_ignore_ascii_case(name)).ok_or_else(|| {
            let names: Vec<&str> = CameraModel::ALL.iter().map(|m| m.name()).collect();
            Error::invalid("model", format!("expected one of {}, got {name:?}", names.join(", ")))
        })
    }

    /// The model of a numeric id ([`Self::id`]).
    pub fn from_id(id: i64) -> Result<Self> {
        CameraModel::ALL.iter().copied().find(|m| i64::from(m.id()) == id).ok_or_else(|| {
            Error::invalid("model_id", format!("expected a camera model id (COLMAP's 0-17, or camgeom's 100-109), got {id}"))
        })
    }

    /// Number of parameters.
    pub fn num_params(self) -> usize {
        self.pixel_map().len() + self.coefficient_names().len()
    }

    /// Every parameter name, in order: the pixel map's, then the coefficients'.
    pub fn param_names(self) -> Vec<&'static str> {
        self.pixel_map().names().iter().chain(self.coefficient_names()).copied().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_ids_and_slots_are_consistent() {
        let mut names = std::collections::HashSet::new();
        let mut ids = std::collections::HashSet::new();
        for m in CameraModel::ALL {
            assert!(names.insert(m.name()) && ids.insert(m.id()), "{m:?} repeats a name or id");
            assert_eq!(CameraModel::from_name(&m.name().to_lowercase()).unwrap(), *m);
            assert_eq!(CameraModel::from_id(m.id() as i64).unwrap(), *m);
            let lens = m.lens_kind().coefficient_names();
            assert_eq!(m.coefficient_names().len(), m.slots().len());
            for (name, slot) in m.coefficient_names().iter().zip(m.slots()) {
                // a model may rename a coefficient (COLMAP's "k" for k1), never point past the lens
                assert!(*slot < lens.len(), "{m:?} {name}");
            }
        }
        assert!(CameraModel::from_name("NOPE").is_err());
        // COLMAP's ids 0..=17, every one present
        for id in 0..=17 {
            assert!(CameraModel::from_id(id).unwrap().is_colmap());
        }
    }
}
