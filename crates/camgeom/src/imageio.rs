//! Image files: read into and write from the crate's [`Image`] type, through well-kept codecs
//! (the `image` crate for PNG, JPEG, PNM and BMP; the `tiff` crate for TIFF).
//!
//! - Sample types: 8 and 16 bits per sample in every format that stores them (16-bit colour PNG
//!   and TIFF included), 32-bit float TIFF; 1 to 4 channels (gray, gray + alpha, RGB, RGBA).
//!   Palette and sub-byte images are expanded to 8 bits; CMYK and other colour spaces are refused.
//! - A decompression bomb (a small file that declares a huge image) is refused from its header,
//!   before anything is decoded, above [`ReadOptions::max_pixels`] (default
//!   [`DEFAULT_MAX_PIXELS`]); the decoders' own allocation limit is set to match.
//! - Writing is atomic: the file goes to a temporary name in the same folder and is renamed into
//!   place, so a failure (full disk, unsupported sample type) leaves any previous file intact.

use crate::error::{Error, Result};
use crate::image::{Image, ImageView};
use std::io::{BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

/// The default limit on the pixels of an image read from a file: 100 megapixels (a 10000 x 10000
/// image, 300 MB as 8-bit RGB). Larger images are refused unless the caller raises the limit.
pub const DEFAULT_MAX_PIXELS: u64 = 100_000_000;

/// How images are read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReadOptions {
    /// Refuse images of more pixels than this (width x height), from the header alone.
    pub max_pixels: u64,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions { max_pixels: DEFAULT_MAX_PIXELS }
    }
}

/// An image of one of the sample types camgeom works with.
#[derive(Debug, Clone, PartialEq)]
pub enum AnyImage {
    U8(Image<u8>),
    U16(Image<u16>),
    F32(Image<f32>),
}

/// A borrowed image of one of the sample types camgeom works with.
#[derive(Debug, Clone, Copy)]
pub enum AnyView<'a> {
    U8(ImageView<'a, u8>),
    U16(ImageView<'a, u16>),
    F32(ImageView<'a, f32>),
}

impl AnyImage {
    pub fn view(&self) -> AnyView<'_> {
        match self {
            AnyImage::U8(i) => AnyView::U8(i.view()),
            AnyImage::U16(i) => AnyView::U16(i.view()),
            AnyImage::F32(i) => AnyView::F32(i.view()),
        }
    }
}

impl AnyView<'_> {
    /// (width, height, channels).
    pub fn dims(&self) -> (usize, usize, usize) {
        match self {
            AnyView::U8(v) => (v.width(), v.height(), v.channels()),
            AnyView::U16(v) => (v.width(), v.height(), v.channels()),
            AnyView::F32(v) => (v.width(), v.height(), v.channels()),
        }
    }

    fn type_name(&self) -> &'static str {
        match self {
            AnyView::U8(_) => "uint8",
            AnyView::U16(_) => "uint16",
            AnyView::F32(_) => "float32",
        }
    }
}

/// The file formats, from a path's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Png,
    Jpeg,
    Tiff,
    Pnm,
    Bmp,
}

impl Format {
    /// The format a file name's extension names (case-insensitive), for writing.
    pub fn from_path(path: &Path) -> Result<Format> {
        let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase());
        Ok(match ext.as_deref() {
            Some("png") => Format::Png,
            Some("jpg" | "jpeg") => Format::Jpeg,
            Some("tif" | "tiff") => Format::Tiff,
            Some("pgm" | "ppm" | "pnm") => Format::Pnm,
            Some("bmp") => Format::Bmp,
            _ => {
                return Err(Error::invalid(
                    "path",
                    format!("{}: expected a file name ending in .png, .jpg, .jpeg, .tif, .tiff, .pgm, .ppm, .pnm or .bmp", path.display()),
                ))
            }
        })
    }

    /// Whether the format stores `channels` samples of `type_name` per pixel, and if not, why.
    pub fn check_stores(self, type_name: &str, channels: usize) -> std::result::Result<(), String> {
        let ok = match (self, type_name) {
            (Format::Png, "uint8" | "uint16") => (1..=4).contains(&channels),
            (Format::Tiff, "uint8" | "uint16" | "float32") => matches!(channels, 1 | 3 | 4),
            (Format::Jpeg, "uint8") => matches!(channels, 1 | 3),
            (Format::Pnm, "uint8" | "uint16") => matches!(channels, 1 | 3),
            (Format::Bmp, "uint8") => matches!(channels, 1 | 3 | 4),
            _ => false,
        };
        if ok {
            return Ok(());
        }
        let stores = match self {
            Format::Png => "uint8 or uint16 with 1 to 4 channels",
            Format::Tiff => "uint8, uint16 or float32 with 1, 3 or 4 channels (gray + alpha goes to PNG)",
            Format::Jpeg => "uint8 with 1 or 3 channels (no alpha)",
            Format::Pnm => "uint8 or uint16 with 1 or 3 channels",
            Format::Bmp => "uint8 with 1, 3 or 4 channels",
        };
        Err(format!("{self:?} files store {stores}, not {type_name} with {channels} channel(s)"))
    }
}

fn io_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Io { path: path.display().to_string(), message: e.to_string() }
}

fn malformed(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::invalid("path", format!("{}: {e}", path.display()))
}

fn check_size(path: &Path, width: u64, height: u64, opts: &ReadOptions) -> Result<()> {
    if width == 0 || height == 0 {
        return Err(malformed(path, format!("the file declares an empty image ({width} x {height})")));
    }
    if width.saturating_mul(height) > opts.max_pixels {
        return Err(Error::invalid(
            "max_pixels",
            format!(
                "{}: the image is {width} x {height} = {} pixels, above the limit of {} (raise max_pixels to read it)",
                path.display(),
                width.saturating_mul(height),
                opts.max_pixels
            ),
        ));
    }
    Ok(())
}

/// Read an image file. The format is found from the file's content (not its name). Errors: the
/// file cannot be opened ([`Error::Io`]), its content is not an image camgeom reads, or it
/// declares more pixels than `opts.max_pixels` (both [`Error::InvalidArgument`]).
pub fn read_image(path: &Path, opts: &ReadOptions) -> Result<AnyImage> {
    let file = std::fs::File::open(path).map_err(|e| io_error(path, e))?;
    if file.metadata().map(|m| m.is_dir()).unwrap_or(false) {
        return Err(io_error(path, "is a directory"));
    }
    let mut head = Vec::with_capacity(64);
    std::io::Read::read_to_end(&mut std::io::Read::take(file, 64), &mut head).map_err(|e| io_error(path, e))?;
    if head.starts_with(b"II*\0") || head.starts_with(b"MM\0*") || head.starts_with(b"II+\0") || head.starts_with(b"MM\0+") {
        return read_tiff(path, opts);
    }
    // The content decides, not the name: a CSV named .jpg is not a JPEG.
    let format = image::guess_format(&head)
        .map_err(|_| malformed(path, "not an image file camgeom reads (its content is not PNG, JPEG, TIFF, PNM or BMP)"))?;
    read_with_image_crate(path, format, opts)
}

fn read_with_image_crate(path: &Path, format: image::ImageFormat, opts: &ReadOptions) -> Result<AnyImage> {
    let open = || -> Result<image::ImageReader<BufReader<std::fs::File>>> {
        let mut r = image::ImageReader::open(path).map_err(|e| io_error(path, e))?;
        r.set_format(format);
        Ok(r)
    };
    let header = open()?;
    let (w, h) = header.into_dimensions().map_err(|e| malformed(path, e))?;
    check_size(path, w as u64, h as u64, opts)?;
    let mut reader = open()?;
    let mut limits = image::Limits::default();
    // The decoded image and the decoder's working memory: 4 samples of 2 bytes per pixel, twice.
    limits.max_alloc = Some(opts.max_pixels.saturating_mul(16).max(1 << 26));
    reader.limits(limits);
    let what = || format!("decoding {} ({w} x {h})", path.display());
    crate::memory::check("path", &what, Some(w as u128 * h as u128 * 8))?;
    let img = reader.decode().map_err(|e| malformed(path, e))?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    use image::DynamicImage as D;
    let u8_img = |data: Vec<u8>, c| Image::from_vec(data, w, h, c).map(AnyImage::U8);
    let u16_img = |data: Vec<u16>, c| Image::from_vec(data, w, h, c).map(AnyImage::U16);
    let f32_img = |data: Vec<f32>, c| Image::from_vec(data, w, h, c).map(AnyImage::F32);
    match img {
        D::ImageLuma8(b) => u8_img(b.into_raw(), 1),
        D::ImageLumaA8(b) => u8_img(b.into_raw(), 2),
        D::ImageRgb8(b) => u8_img(b.into_raw(), 3),
        D::ImageRgba8(b) => u8_img(b.into_raw(), 4),
        D::ImageLuma16(b) => u16_img(b.into_raw(), 1),
        D::ImageLumaA16(b) => u16_img(b.into_raw(), 2),
        D::ImageRgb16(b) => u16_img(b.into_raw(), 3),
        D::ImageRgba16(b) => u16_img(b.into_raw(), 4),
        D::ImageRgb32F(b) => f32_img(b.into_raw(), 3),
        D::ImageRgba32F(b) => f32_img(b.into_raw(), 4),
        other if other.color().has_alpha() => u8_img(other.into_rgba8().into_raw(), 4),
        other => u8_img(other.into_rgb8().into_raw(), 3),
    }
}

fn read_tiff(path: &Path, opts: &ReadOptions) -> Result<AnyImage> {
    use tiff::decoder::{Decoder, DecodingResult};
    use tiff::ColorType;
    let file = std::fs::File::open(path).map_err(|e| io_error(path, e))?;
    let mut limits = tiff::decoder::Limits::default();
    limits.decoding_buffer_size = opts.max_pixels.saturating_mul(16).max(1 << 26) as usize;
    limits.intermediate_buffer_size = limits.decoding_buffer_size;
    let mut dec = Decoder::new(BufReader::new(file)).map_err(|e| malformed(path, e))?.with_limits(limits);
    let (w, h) = dec.dimensions().map_err(|e| malformed(path, e))?;
    check_size(path, w as u64, h as u64, opts)?;
    let channels = match dec.colortype().map_err(|e| malformed(path, e))? {
        ColorType::Gray(8 | 16 | 32) => 1,
        ColorType::GrayA(8 | 16 | 32) => 2,
        ColorType::RGB(8 | 16 | 32) => 3,
        ColorType::RGBA(8 | 16 | 32) => 4,
        other => return Err(malformed(path, format!("unsupported TIFF sample layout {other:?} (camgeom reads gray, gray + alpha, RGB and RGBA of 8, 16 or 32-bit float samples)"))),
    };
    let (w, h) = (w as usize, h as usize);
    let what = || format!("decoding {} ({w} x {h})", path.display());
    crate::memory::check("path", &what, Some(w as u128 * h as u128 * channels as u128 * 4))?;
    match dec.read_image().map_err(|e| malformed(path, e))? {
        DecodingResult::U8(v) => Image::from_vec(v, w, h, channels).map(AnyImage::U8),
        DecodingResult::U16(v) => Image::from_vec(v, w, h, channels).map(AnyImage::U16),
        DecodingResult::F32(v) => Image::from_vec(v, w, h, channels).map(AnyImage::F32),
        _ => Err(malformed(path, "unsupported TIFF sample type (camgeom reads 8 and 16-bit integers and 32-bit floats)")),
    }
    .map_err(|e| match e {
        Error::InvalidArgument { expected, .. } => malformed(path, expected),
        other => other,
    })
}

/// Check, before any work is done, that `path` can take an image of `channels` samples of
/// `type_name` ("uint8", "uint16", "float32"): a known extension whose format stores it, and an
/// existing folder.
pub fn check_writable(path: &Path, type_name: &str, channels: usize) -> Result<()> {
    let format = Format::from_path(path)?;
    format.check_stores(type_name, channels).map_err(|m| Error::invalid("image", format!("{}: {m}", path.display())))?;
    let dir = parent_dir(path);
    if !dir.is_dir() {
        return Err(io_error(path, format!("the folder {} does not exist", dir.display())));
    }
    if path.is_dir() {
        return Err(io_error(path, "is a directory"));
    }
    Ok(())
}

fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Write `bytes` produced by `write` to `path` atomically: a temporary file in the same folder,
/// flushed and synced, then renamed over `path`. On any failure the temporary file is removed
/// and `path` is untouched.
pub fn write_atomically(path: &Path, write: impl FnOnce(&mut BufWriter<std::fs::File>) -> Result<()>) -> Result<()> {
    let dir = parent_dir(path);
    let name = path.file_name().ok_or_else(|| Error::invalid("path", format!("{}: expected a file name", path.display())))?;
    let tmp = dir.join(format!(".{}.{}.tmp", name.to_string_lossy(), std::process::id()));
    let result = (|| {
        let file = std::fs::File::create(&tmp).map_err(|e| io_error(path, e))?;
        let mut out = BufWriter::new(file);
        write(&mut out)?;
        out.flush().map_err(|e| io_error(path, e))?;
        out.get_ref().sync_all().map_err(|e| io_error(path, e))?;
        drop(out);
        std::fs::rename(&tmp, path).map_err(|e| io_error(path, e))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Samples of a view as a packed vector (rows copied out of their stride).
fn packed<T: crate::image::Pixel>(v: &ImageView<T>) -> Vec<T> {
    let mut out = Vec::with_capacity(v.width() * v.height() * v.channels());
    for y in 0..v.height() {
        out.extend_from_slice(v.row(y));
    }
    out
}

/// Write an image; the format follows the extension (.png, .jpg/.jpeg, .tif/.tiff, .pgm/.ppm,
/// .bmp). Which sample types and channel counts each format stores: [`Format::check_stores`]
/// (16-bit colour in PNG and TIFF included). JPEG is written at quality 95. Atomic: see
/// [`write_atomically`].
pub fn write_image(path: &Path, image: AnyView) -> Result<()> {
    let (w, h, c) = image.dims();
    check_writable(path, image.type_name(), c)?;
    let format = Format::from_path(path)?;
    let encode_err = |e: &dyn std::fmt::Display| io_error(path, format!("could not encode: {e}"));
    if format == Format::Tiff {
        return write_atomically(path, |out| write_tiff(out, image).map_err(|e| encode_err(&e)));
    }
    use image::ExtendedColorType as E;
    let (bytes, colour): (Vec<u8>, E) = match image {
        AnyView::U8(v) => (packed(&v), [E::L8, E::La8, E::Rgb8, E::Rgba8][c - 1]),
        AnyView::U16(v) => {
            // The encoders take 16-bit samples as native-endian bytes.
            (packed(&v).iter().flat_map(|s| s.to_ne_bytes()).collect(), [E::L16, E::La16, E::Rgb16, E::Rgba16][c - 1])
        }
        AnyView::F32(_) => unreachable!("check_writable refuses float32 outside TIFF"),
    };
    let (w, h) = (w as u32, h as u32);
    write_atomically(path, |out| {
        use image::ImageEncoder;
        let r = match format {
            Format::Png => image::codecs::png::PngEncoder::new(out).write_image(&bytes, w, h, colour),
            Format::Jpeg => image::codecs::jpeg::JpegEncoder::new_with_quality(out, 95).write_image(&bytes, w, h, colour),
            Format::Pnm => image::codecs::pnm::PnmEncoder::new(out).write_image(&bytes, w, h, colour),
            Format::Bmp => image::codecs::bmp::BmpEncoder::new(out).write_image(&bytes, w, h, colour),
            Format::Tiff => unreachable!("handled above"),
        };
        r.map_err(|e| encode_err(&e))
    })
}

fn write_tiff<W: Write + std::io::Seek>(out: &mut W, image: AnyView) -> tiff::TiffResult<()> {
    use tiff::encoder::{colortype as ct, TiffEncoder};
    let mut enc = TiffEncoder::new(out)?;
    let (w, h, c) = image.dims();
    let (w, h) = (w as u32, h as u32);
    match image {
        AnyView::U8(v) => {
            let d = packed(&v);
            match c {
                1 => enc.write_image::<ct::Gray8>(w, h, &d),
                3 => enc.write_image::<ct::RGB8>(w, h, &d),
                _ => enc.write_image::<ct::RGBA8>(w, h, &d),
            }
        }
        AnyView::U16(v) => {
            let d = packed(&v);
            match c {
                1 => enc.write_image::<ct::Gray16>(w, h, &d),
                3 => enc.write_image::<ct::RGB16>(w, h, &d),
                _ => enc.write_image::<ct::RGBA16>(w, h, &d),
            }
        }
        AnyView::F32(v) => {
            let d = packed(&v);
            match c {
                1 => enc.write_image::<ct::Gray32Float>(w, h, &d),
                3 => enc.write_image::<ct::RGB32Float>(w, h, &d),
                _ => enc.write_image::<ct::RGBA32Float>(w, h, &d),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("camgeom-imageio-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d.join(name)
    }

    #[test]
    fn sixteen_bit_colour_round_trips_through_png_and_tiff() {
        let data: Vec<u16> = (0..5 * 3 * 3).map(|i| (i as u16).wrapping_mul(4099)).collect();
        let img = Image::from_vec(data, 5, 3, 3).unwrap();
        for name in ["a.png", "a.tif", "a.ppm"] {
            let p = tmp(name);
            write_image(&p, AnyView::U16(img.view())).unwrap();
            assert_eq!(read_image(&p, &ReadOptions::default()).unwrap(), AnyImage::U16(img.clone()), "{name}");
        }
    }

    #[test]
    fn every_layout_round_trips_losslessly() {
        for c in 1..=4 {
            let img = Image::from_vec((0..7 * 4 * c).map(|i| (i * 37 % 256) as u8).collect(), 7, 4, c).unwrap();
            for name in ["b.png", "b.tif"] {
                if c == 2 && name.ends_with("tif") {
                    continue;
                }
                let p = tmp(&format!("{c}{name}"));
                write_image(&p, AnyView::U8(img.view())).unwrap();
                assert_eq!(read_image(&p, &ReadOptions::default()).unwrap(), AnyImage::U8(img.clone()));
            }
        }
        let f = Image::from_vec(vec![0.5f32, -1.25, 3e7, f32::MIN_POSITIVE], 2, 2, 1).unwrap();
        let p = tmp("f.tiff");
        write_image(&p, AnyView::F32(f.view())).unwrap();
        assert_eq!(read_image(&p, &ReadOptions::default()).unwrap(), AnyImage::F32(f));
    }

    #[test]
    fn refuses_what_a_format_cannot_store_before_writing() {
        let img = Image::from_vec(vec![1u8; 2 * 2 * 4], 2, 2, 4).unwrap();
        let p = tmp("rgba.jpg");
        let e = write_image(&p, AnyView::U8(img.view())).unwrap_err().to_string();
        assert!(e.contains("no alpha"), "{e}");
        assert!(!p.exists());
        assert!(write_image(&tmp("x.gif"), AnyView::U8(img.view())).is_err());
        assert!(matches!(check_writable(Path::new("/nonexistent-dir/x.png"), "uint8", 3), Err(Error::Io { .. })));
    }

    #[test]
    fn a_failed_write_leaves_the_previous_file() {
        let p = tmp("keep.png");
        let img = Image::from_vec(vec![9u8; 4], 2, 2, 1).unwrap();
        write_image(&p, AnyView::U8(img.view())).unwrap();
        let before = std::fs::read(&p).unwrap();
        let r = write_atomically(&p, |_| Err(Error::invalid("image", "simulated failure")));
        assert!(r.is_err());
        assert_eq!(std::fs::read(&p).unwrap(), before);
        let leftovers = std::fs::read_dir(p.parent().unwrap())
            .unwrap()
            .filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().ends_with(".tmp"))
            .count();
        assert_eq!(leftovers, 0);
    }

    #[test]
    fn a_bomb_is_refused_from_its_header() {
        // A 1-bit PNG of 20000 x 20000 is a few kB on disk and 400 MP decoded.
        let p = tmp("bomb.png");
        {
            let f = std::fs::File::create(&p).unwrap();
            let mut enc = png::Encoder::new(BufWriter::new(f), 20000, 20000);
            enc.set_color(png::ColorType::Grayscale);
            enc.set_depth(png::BitDepth::One);
            let mut wr = enc.write_header().unwrap();
            let mut stream = wr.stream_writer().unwrap();
            let row = vec![0u8; 20000 / 8];
            for _ in 0..20000 {
                stream.write_all(&row).unwrap();
            }
            stream.finish().unwrap();
        }
        let e = read_image(&p, &ReadOptions::default()).unwrap_err().to_string();
        assert!(e.starts_with("max_pixels:") && e.contains("400000000 pixels"), "{e}");
        assert!(read_image(&p, &ReadOptions { max_pixels: 10 }).is_err());
    }

    #[test]
    fn unreadable_and_malformed_files_are_typed_errors() {
        assert!(matches!(read_image(Path::new("/nonexistent/x.png"), &ReadOptions::default()), Err(Error::Io { .. })));
        let p = tmp("text.png");
        std::fs::write(&p, b"x_src,y_src\n1,2\n").unwrap();
        assert!(matches!(read_image(&p, &ReadOptions::default()), Err(Error::InvalidArgument { .. })));
        let d = std::env::temp_dir();
        assert!(matches!(read_image(&d, &ReadOptions::default()), Err(Error::Io { .. })));
    }
}
