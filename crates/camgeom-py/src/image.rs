//! Images at the boundary: numpy (H, W) or (H, W, C) arrays of uint8, uint16 or float32, C in
//! 1..=4, borrowed without a copy when each row is contiguous (any row stride, so crops are free),
//! copied to a contiguous array otherwise. Never written to.

use crate::errors::invalid;
use camgeom::image::{Image, ImageView, Pixel};
use camgeom::memory::reuse::{self, Recycled};
use camgeom::warp::Warped;
use numpy::{Element, PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// An input image of one of the supported sample types.
pub enum AnyImage<'py> {
    U8(ImageIn<'py, u8>),
    U16(ImageIn<'py, u16>),
    F32(ImageIn<'py, f32>),
}

/// A read-only numpy image and its geometry.
pub struct ImageIn<'py, T: Element> {
    arr: PyReadonlyArrayDyn<'py, T>,
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    /// Whether the array had a channel axis ((H, W, C) rather than (H, W)).
    pub channel_axis: bool,
    row_stride: usize,
}

impl<'py, T: Element + Pixel> ImageIn<'py, T> {
    fn new(obj: &Bound<'py, PyAny>, a: &Bound<'py, PyArrayDyn<T>>, name: &str) -> PyResult<Self> {
        let py = obj.py();
        let shape = a.shape().to_vec();
        let (height, width, channels, channel_axis) = match shape.as_slice() {
            [h, w] => (*h, *w, 1, false),
            [h, w, c] if (1..=4).contains(c) => (*h, *w, *c, true),
            _ => {
                return Err(invalid(
                    py,
                    name,
                    format!("expected an image of shape (H, W) or (H, W, C) with C in 1..4, got shape {shape:?}"),
                ))
            }
        };
        if width == 0 || height == 0 {
            return Err(invalid(py, name, format!("expected a non-empty image, got shape {shape:?}")));
        }
        let item = std::mem::size_of::<T>() as isize;
        let strides = a.strides();
        // Borrowed only when the core's layout describes the memory exactly: the samples of a
        // row packed (pixel after pixel, channel after channel), rows a non-negative whole number
        // of samples apart and not overlapping, and the first sample aligned for T. A single row
        // needs no row stride, but its pixels must still be packed: `img[:1, ::-1]` is not.
        let aligned = (a.data() as usize).is_multiple_of(std::mem::align_of::<T>());
        let pixels_packed =
            (!channel_axis || channels == 1 || strides[2] == item) && (strides[1] == channels as isize * item || width == 1);
        let rows_ok = height == 1 || (strides[0] >= 0 && strides[0] % item == 0 && (strides[0] / item) as usize >= width * channels);
        let (a, row_stride) = if aligned && pixels_packed && rows_ok {
            let rs = if height == 1 { width * channels } else { (strides[0] / item) as usize };
            (a.clone(), rs)
        } else {
            // A fresh C-ordered copy: `ascontiguousarray` would hand back an unaligned array
            // that is already contiguous.
            let np = py.import("numpy")?;
            let kwargs = pyo3::types::PyDict::new(py);
            kwargs.set_item("order", "C")?;
            kwargs.set_item("copy", true)?;
            let c = np.call_method("array", (a,), Some(&kwargs))?.cast_into::<PyArrayDyn<T>>()?;
            (c, width * channels)
        };
        Ok(ImageIn { arr: a.readonly(), width, height, channels, channel_axis, row_stride })
    }

    /// The image as the core's view; `Send`, valid while `self` lives.
    pub fn view(&self) -> ImageView<'_, T> {
        let len = (self.height - 1) * self.row_stride + self.width * self.channels;
        // SAFETY: the array is borrowed read-only for the lifetime of `self`; rows are `row_stride`
        // elements apart and each row's `width * channels` samples are contiguous (checked in
        // `new`, or the array is a fresh contiguous copy), so `len` elements from the first sample
        // lie within the array's memory.
        let data = unsafe { std::slice::from_raw_parts(self.arr.as_array().as_ptr(), len) };
        ImageView::with_stride(data, self.width, self.height, self.channels, self.row_stride)
            .expect("dimensions checked when the image was extracted")
    }
}

/// `arr` in the machine's byte order (a converted copy where it is not): a big-endian uint16
/// image is a uint16 image.
pub fn native_byte_order<'py>(arr: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let dtype = arr.getattr("dtype")?;
    if dtype.getattr("isnative")?.extract::<bool>()? {
        return Ok(arr.clone());
    }
    let native = dtype.call_method1("newbyteorder", ("=",))?;
    arr.call_method1("astype", (native,))
}

impl<'py> AnyImage<'py> {
    /// Extract argument `name`: a numpy array (or array-like) of uint8, uint16 or float32.
    pub fn extract(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Self> {
        let py = obj.py();
        let arr = if obj.cast::<numpy::PyUntypedArray>().is_ok() {
            obj.clone()
        } else {
            py.import("numpy")?.call_method1("asarray", (obj,)).map_err(|_| invalid(py, name, "expected an image array"))?
        };
        let arr = native_byte_order(&arr)?;
        if let Ok(a) = arr.cast::<PyArrayDyn<u8>>() {
            return Ok(AnyImage::U8(ImageIn::new(obj, a, name)?));
        }
        if let Ok(a) = arr.cast::<PyArrayDyn<u16>>() {
            return Ok(AnyImage::U16(ImageIn::new(obj, a, name)?));
        }
        if let Ok(a) = arr.cast::<PyArrayDyn<f32>>() {
            return Ok(AnyImage::F32(ImageIn::new(obj, a, name)?));
        }
        let dname: String = arr.getattr("dtype")?.getattr("name")?.extract()?;
        Err(invalid(py, name, format!("expected an image of dtype uint8, uint16 or float32, got {dname}")))
    }

    pub fn dtype_name(&self) -> &'static str {
        match self {
            AnyImage::U8(_) => "uint8",
            AnyImage::U16(_) => "uint16",
            AnyImage::F32(_) => "float32",
        }
    }

    /// (width, height, channels, channel_axis).
    pub fn geometry(&self) -> (usize, usize, usize, bool) {
        match self {
            AnyImage::U8(i) => (i.width, i.height, i.channels, i.channel_axis),
            AnyImage::U16(i) => (i.width, i.height, i.channels, i.channel_axis),
            AnyImage::F32(i) => (i.width, i.height, i.channels, i.channel_axis),
        }
    }
}

/// A core image as a numpy array of shape (H, W, C), or (H, W) when `channel_axis` is false.
pub fn image_out<'py, T: Element + Pixel>(py: Python<'py>, img: Image<T>, channel_axis: bool) -> PyResult<Bound<'py, PyAny>> {
    let (w, h, c) = (img.width(), img.height(), img.channels());
    let flat = PyArray1::from_vec(py, img.into_vec());
    Ok(if channel_axis { flat.reshape([h, w, c])?.into_any() } else { flat.reshape([h, w])?.into_any() })
}

/// A warp's result as (image, mask) arrays, shaped as [`image_out`] shapes images (the mask
/// (H, W) bool), whose buffers go back to the core's output pool ([`camgeom::memory::reuse`]) when
/// numpy frees them: warps in a loop then write into memory already mapped instead of
/// faulting in fresh pages every call.
pub fn warped_out<'py, T: Element + Pixel>(
    py: Python<'py>,
    warped: Warped<T>,
    channel_axis: bool,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let (w, h, c) = (warped.image.width(), warped.image.height(), warped.image.channels());
    let shape = if channel_axis { vec![h, w, c] } else { vec![h, w] };
    Ok((recycled_array(py, warped.image.into_vec(), shape)?, recycled_array(py, warped.mask, vec![h, w])?))
}

/// The owner of a recycled array's buffer (its numpy base object), which only holds it.
#[pyclass(frozen)]
struct RecycledBuffer {
    _buffer: Box<dyn Send + Sync>,
}

/// A buffer that goes back to its pool when dropped.
struct Recycle<T: Recycled>(Vec<T>);

impl<T: Recycled> Drop for Recycle<T> {
    fn drop(&mut self) {
        reuse::recycle(std::mem::take(&mut self.0));
    }
}

/// `data` as a C-contiguous array of `shape` (whose product is its length), owned by a
/// [`RecycledBuffer`].
pub(crate) fn recycled_array<'py, T: Element + Recycled + Sync>(
    py: Python<'py>,
    data: Vec<T>,
    shape: Vec<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    assert_eq!(shape.iter().product::<usize>(), data.len(), "the shape covers the buffer");
    let ptr = data.as_ptr();
    let owner = Bound::new(py, RecycledBuffer { _buffer: Box::new(Recycle(data)) })?;
    // SAFETY: the view covers exactly the buffer's initialised elements, and the buffer, owned
    // by `owner`, is neither moved nor resized until `owner` (the array's base) is dropped.
    let view = unsafe { numpy::ndarray::ArrayView::from_shape_ptr(numpy::ndarray::IxDyn(&shape), ptr) };
    Ok(unsafe { PyArrayDyn::borrow_from_array(&view, owner.into_any()) }.into_any())
}

impl<T: Element + Pixel> ImageIn<'_, T> {
    /// A packed copy (for a destination that is written).
    pub fn to_image(&self) -> Image<T> {
        let v = self.view();
        let mut data = Vec::with_capacity(self.width * self.height * self.channels);
        for y in 0..self.height {
            data.extend_from_slice(v.row(y));
        }
        Image::from_vec(data, self.width, self.height, self.channels).expect("dimensions checked when the image was extracted")
    }
}

/// The sample types of [`AnyImage`], to get back the typed image from it.
pub trait SampleType: Element + Pixel {
    fn typed<'a, 'py>(img: &'a AnyImage<'py>) -> Option<&'a ImageIn<'py, Self>>;
}

impl SampleType for u8 {
    fn typed<'a, 'py>(img: &'a AnyImage<'py>) -> Option<&'a ImageIn<'py, Self>> {
        if let AnyImage::U8(i) = img {
            Some(i)
        } else {
            None
        }
    }
}
impl SampleType for u16 {
    fn typed<'a, 'py>(img: &'a AnyImage<'py>) -> Option<&'a ImageIn<'py, Self>> {
        if let AnyImage::U16(i) = img {
            Some(i)
        } else {
            None
        }
    }
}
impl SampleType for f32 {
    fn typed<'a, 'py>(img: &'a AnyImage<'py>) -> Option<&'a ImageIn<'py, Self>> {
        if let AnyImage::F32(i) = img {
            Some(i)
        } else {
            None
        }
    }
}

/// Free every buffer camgeom keeps for reuse between calls: the scale space of
/// :func:`detect_features` (up to 320 MB, about two 1000 x 1000 images' worth; reused, it saves
/// faulting in fresh memory, a fifth of a detection's time) and the outputs of warps, remaps and
/// undistortions that numpy has freed (up to 48 MB per sample type). Returns the bytes freed.
/// Later calls allocate afresh and keep their buffers again. Safe at any time, also while other
/// threads run.
#[pyfunction]
pub fn release_buffers(py: Python<'_>) -> usize {
    py.detach(camgeom::memory::release_buffers)
}
