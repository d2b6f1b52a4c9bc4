//! Mosaics (in progress).
pub mod blend;
pub mod canvas;
pub mod feather;
pub mod gain;
pub mod layer;
pub mod multiband;
