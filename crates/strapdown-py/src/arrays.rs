//! numpy ⇄ fixed-size-row conversions shared by the binding modules.

use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::borrow::Cow;

/// Rows of an `(N, K)` float64 array as `[f64; K]`, or a ValueError naming the argument.
pub fn rows<const K: usize>(name: &str, a: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<[f64; K]>> {
    let shape = a.shape();
    if shape[1] != K {
        return Err(PyValueError::new_err(format!(
            "{name}: expected an array of shape (N, {K}), got ({}, {})",
            shape[0], shape[1]
        )));
    }
    let view = a.as_array();
    Ok(view
        .rows()
        .into_iter()
        .map(|r| std::array::from_fn(|k| r[k]))
        .collect())
}

pub fn vec1(a: &PyReadonlyArray1<'_, f64>) -> Vec<f64> {
    a.as_array().iter().copied().collect()
}

/// A 1-D float64 array without copying when contiguous, else a copy.
pub fn slice1<'a>(a: &'a PyReadonlyArray1<'_, f64>) -> Cow<'a, [f64]> {
    a.as_slice()
        .map(Cow::Borrowed)
        .unwrap_or_else(|_| Cow::Owned(vec1(a)))
}

/// 1-D float64 arrays as [`slice1`], all as long as the first or a ValueError naming the first
/// that is not (as [`same_len`]).
pub fn slices_same_len<'a, const K: usize>(
    arrays: [(&str, &'a PyReadonlyArray1<'_, f64>); K],
) -> PyResult<[Cow<'a, [f64]>; K]> {
    let (first, n) = (arrays[0].0, arrays[0].1.len());
    for (name, a) in &arrays[1..] {
        same_len((first, n), (name, a.len()))?;
    }
    Ok(arrays.map(|(_, a)| slice1(a)))
}

/// `(N, K)` array from rows.
pub fn to_py2<'py, const K: usize>(py: Python<'py>, v: Vec<[f64; K]>) -> Bound<'py, PyArray2<f64>> {
    let n = v.len();
    // Reinterprets the buffer in place (no copy).
    let flat: Vec<f64> = v.into_flattened();
    Array2::from_shape_vec((n, K), flat)
        .expect("row-major buffer of n*K values")
        .into_pyarray(py)
}

pub fn to_py1<'py, T: numpy::Element>(py: Python<'py>, v: Vec<T>) -> Bound<'py, PyArray1<T>> {
    v.into_pyarray(py)
}

/// `(N, K)` array of one field of each of `items`, written in place.
pub fn to_py2_by<'py, T, const K: usize>(
    py: Python<'py>,
    items: &[T],
    f: impl Fn(&T) -> [f64; K],
) -> Bound<'py, PyArray2<f64>> {
    let (arr, rows) = new_rows::<K>(py, items.len());
    for (r, s) in rows.iter_mut().zip(items) {
        *r = f(s);
    }
    arr
}

/// `(N,)` array of one field of each of `items`, written in place.
pub fn to_py1_by<'py, T, E: numpy::Element + Copy + 'py>(
    py: Python<'py>,
    items: &[T],
    f: impl Fn(&T) -> E,
) -> Bound<'py, PyArray1<E>> {
    let (arr, data) = new_vec::<E>(py, items.len());
    for (d, s) in data.iter_mut().zip(items) {
        *d = f(s);
    }
    arr
}

/// A finite number > 0 or a ValueError naming it (`name` may carry the unit: "rate (Hz)").
pub fn positive(name: &str, v: f64) -> PyResult<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "{name} must be finite and > 0, got {v}"
        )))
    }
}

/// Same length or a ValueError naming both arguments.
pub fn same_len(a: (&str, usize), b: (&str, usize)) -> PyResult<()> {
    if a.1 != b.1 {
        return Err(PyValueError::new_err(format!(
            "{} has {} rows but {} has {}",
            a.0, a.1, b.0, b.1
        )));
    }
    Ok(())
}

/// Rows of an `(N, K)` float64 array without copying when it is C-contiguous (the usual case:
/// the Python layer makes it so), else a copy as [`rows`] makes.
pub fn rows_view<'a, const K: usize>(
    name: &str,
    a: &'a PyReadonlyArray2<'_, f64>,
) -> PyResult<Cow<'a, [[f64; K]]>> {
    let shape = a.shape();
    if shape[1] != K {
        return Err(PyValueError::new_err(format!(
            "{name}: expected an array of shape (N, {K}), got ({}, {})",
            shape[0], shape[1]
        )));
    }
    if a.is_c_contiguous() {
        if let Ok(s) = a.as_slice() {
            // SAFETY: `[f64; K]` has size 8·K and the alignment of f64, and a C-contiguous
            // (N, K) array is N·K consecutive f64 values, row after row.
            let rows =
                unsafe { std::slice::from_raw_parts(s.as_ptr().cast::<[f64; K]>(), shape[0]) };
            return Ok(Cow::Borrowed(rows));
        }
    }
    rows::<K>(name, a).map(Cow::Owned)
}

/// Like [`rows_view`] but `None` stays `None`.
pub fn opt_rows_view<'a, const K: usize>(
    name: &str,
    a: &'a Option<PyReadonlyArray2<'_, f64>>,
) -> PyResult<Option<Cow<'a, [[f64; K]]>>> {
    a.as_ref().map(|a| rows_view::<K>(name, a)).transpose()
}

/// A new zero-filled `(n, K)` float64 array and its rows, to be written in place.
pub fn new_rows<'py, const K: usize>(
    py: Python<'py>,
    n: usize,
) -> (Bound<'py, PyArray2<f64>>, &'py mut [[f64; K]]) {
    use numpy::PyArrayMethods;
    let arr = PyArray2::<f64>::zeros(py, [n, K], false);
    // SAFETY: the array was just created here, is C-contiguous (n·K f64 values) and no other
    // reference to its data exists; its buffer lives as long as the Python object, which the
    // caller returns to Python.
    let rows = unsafe {
        let s = arr.as_slice_mut().expect("a new array is contiguous");
        std::slice::from_raw_parts_mut(s.as_mut_ptr().cast::<[f64; K]>(), n)
    };
    (arr, rows)
}

/// A new zero-filled `(n,)` array of `T` and its data, to be written in place.
pub fn new_vec<'py, T: numpy::Element>(
    py: Python<'py>,
    n: usize,
) -> (Bound<'py, PyArray1<T>>, &'py mut [T]) {
    use numpy::PyArrayMethods;
    let arr = PyArray1::<T>::zeros(py, [n], false);
    // SAFETY: as in `new_rows`: a fresh contiguous array with no other reference to its data.
    let data = unsafe {
        let s = arr.as_slice_mut().expect("a new array is contiguous");
        std::slice::from_raw_parts_mut(s.as_mut_ptr(), n)
    };
    (arr, data)
}

/// Transparent-hugepage size on x86-64 and aarch64 (4 KiB base pages), bytes.
const HUGE: usize = 2 << 20;

/// Anonymous memory mapping that backs output arrays made by [`OutBlock`]; unmapped when the
/// last array on it is freed (it is their numpy `base`).
#[pyclass(frozen, module = "strapdown._core")]
struct MappedBuffer {
    addr: usize,
    len: usize,
    /// Fresh from the kernel (all zero), or reused (stale values).
    zeroed: bool,
}

impl Drop for MappedBuffer {
    fn drop(&mut self) {
        // No array refers to the range any more (each holds a reference to this object): keep
        // it for the next outputs, or give it back.
        if let Some((addr, len)) = retire(self.addr, self.len) {
            unmap(addr, len);
        }
    }
}

#[cfg(unix)]
fn unmap(addr: usize, len: usize) {
    // SAFETY: a range mapped by `map_huge` that nothing refers to any more.
    unsafe {
        libc::munmap(addr as *mut libc::c_void, len);
    }
}

#[cfg(not(unix))]
fn unmap(_addr: usize, _len: usize) {}

/// At most this many bytes of freed output mappings are kept for reuse.
const KEEP_BYTES: usize = 128 << 20;

/// Freed output mappings `(addr, len)`, kept faulted in. A fresh mapping costs a page fault and
/// the zeroing of every 2 MiB on first write; on this VM that was 8 ms of a 87 ms serial batch
/// of the 14 BROAD trials, and 30–45 ms of CPU when two threads fault at once (the host backs
/// the guest's freed pages anew). Reused memory is already resident: its writer clears it.
static KEPT: std::sync::Mutex<Vec<(usize, usize)>> = std::sync::Mutex::new(Vec::new());

/// Bytes of freed output memory kept for reuse (for tests and diagnostics).
pub fn kept_bytes() -> usize {
    KEPT.lock().map_or(0, |k| k.iter().map(|b| b.1).sum())
}

/// Puts a freed mapping in [`KEPT`]; returns the mapping to unmap when it does not fit.
fn retire(addr: usize, len: usize) -> Option<(usize, usize)> {
    let Ok(mut kept) = KEPT.lock() else {
        return Some((addr, len));
    };
    let held: usize = kept.iter().map(|b| b.1).sum();
    if held + len > KEEP_BYTES {
        return Some((addr, len));
    }
    kept.push((addr, len));
    None
}

/// The smallest kept mapping of at least `len` bytes and at most twice that (so a short
/// recording does not pin a long one's memory), taken out of [`KEPT`].
fn reuse(len: usize) -> Option<MappedBuffer> {
    let mut kept = KEPT.lock().ok()?;
    let (i, _) = kept
        .iter()
        .enumerate()
        .filter(|(_, b)| b.1 >= len && b.1 <= 2 * len)
        .min_by_key(|(_, b)| b.1)?;
    let (addr, len) = kept.swap_remove(i);
    Some(MappedBuffer {
        addr,
        len,
        zeroed: false,
    })
}

/// `len` bytes of fresh zeroed memory starting on a hugepage boundary, advised for
/// transparent hugepages: writing a large output then takes one page fault per 2 MiB instead
/// of one per 4 KiB (measured 0.7 → 0.12 ms per MB here), and two threads writing outputs at
/// once contend far less in the kernel. numpy advises only arrays of 4 MiB and more, which
/// a recording's outputs rarely are one by one. None when mapping fails.
#[cfg(unix)]
fn map_huge(len: usize) -> Option<MappedBuffer> {
    let page = 4096;
    let len = len.div_ceil(page) * page;
    let span = len + HUGE;
    // SAFETY: a private anonymous mapping of a fresh range; the parts outside the aligned
    // `len` bytes are unmapped at once, and the rest belongs to the returned owner only.
    unsafe {
        let raw = libc::mmap(
            std::ptr::null_mut(),
            span,
            libc::PROT_READ | libc::PROT_WRITE,
            libc::MAP_PRIVATE | libc::MAP_ANONYMOUS,
            -1,
            0,
        );
        if raw == libc::MAP_FAILED {
            return None;
        }
        let raw = raw as usize;
        let start = raw.next_multiple_of(HUGE);
        if start > raw {
            libc::munmap(raw as *mut libc::c_void, start - raw);
        }
        let end = raw + span;
        if end > start + len {
            libc::munmap((start + len) as *mut libc::c_void, end - start - len);
        }
        // Advice only: without it (other kernels, THP off) the memory is still valid.
        #[cfg(target_os = "linux")]
        libc::madvise(start as *mut libc::c_void, len, libc::MADV_HUGEPAGE);
        Some(MappedBuffer {
            addr: start,
            len,
            zeroed: true,
        })
    }
}

#[cfg(not(unix))]
fn map_huge(_len: usize) -> Option<MappedBuffer> {
    None
}

/// Output arrays carved one after another out of one hugepage-backed mapping (large outputs;
/// a freed one is reused, see [`OutBlock::zeroed`]), or made one by one by numpy (small ones,
/// or when mapping fails). Each
/// array is C-contiguous, 64-byte aligned and writable from Rust through the slice returned
/// with it.
pub struct OutBlock<'py> {
    py: Python<'py>,
    /// The owner and the next free byte in it.
    mapped: Option<(Bound<'py, MappedBuffer>, usize)>,
}

impl<'py> OutBlock<'py> {
    /// Room for outputs of `bytes` in total (add 64 per array for alignment).
    pub fn new(py: Python<'py>, bytes: usize) -> Self {
        // Below one hugepage the mapping would only add system calls.
        let mapped = (bytes >= HUGE)
            .then(|| reuse(bytes).or_else(|| map_huge(bytes)))
            .flatten()
            .and_then(|m| Bound::new(py, m).ok())
            .map(|b| (b, 0));
        OutBlock { py, mapped }
    }

    /// Whether every array made by [`rows`](Self::rows) and [`vec`](Self::vec) is zero-filled.
    /// When false they hold stale values of an earlier output: the caller must clear them (or
    /// write every element) before they reach Python, best on the thread that fills them.
    pub fn zeroed(&self) -> bool {
        self.mapped.as_ref().is_none_or(|(m, _)| m.get().zeroed)
    }

    /// The next `len` elements of `T`, or None when they do not fit the mapping.
    fn carve<T>(&mut self, len: usize) -> Option<(Bound<'py, PyAny>, *mut T)> {
        let (owner, next) = self.mapped.as_mut()?;
        let buf = owner.get();
        let off = next.next_multiple_of(64);
        let end = off.checked_add(len.checked_mul(std::mem::size_of::<T>())?)?;
        if end > buf.len {
            return None;
        }
        *next = end;
        Some((owner.clone().into_any(), (buf.addr + off) as *mut T))
    }

    /// An `(n, K)` float64 array and its rows, as [`new_rows`] (zero-filled if [`zeroed`](Self::zeroed)).
    pub fn rows<const K: usize>(
        &mut self,
        n: usize,
    ) -> (Bound<'py, PyArray2<f64>>, &'py mut [[f64; K]]) {
        let Some((owner, ptr)) = self.carve::<[f64; K]>(n) else {
            return new_rows::<K>(self.py, n);
        };
        // SAFETY: `ptr` starts n·K initialised f64 values (zero, or an earlier output's) inside the mapping, 64-byte aligned, that no
        // other array uses; the array keeps `owner` (the mapping) alive as its base, and the
        // slice is handed out once, like the array, to the caller who returns it to Python.
        unsafe {
            let view = numpy::ndarray::ArrayView2::from_shape_ptr((n, K), ptr.cast::<f64>());
            let arr = PyArray2::borrow_from_array(&view, owner);
            (arr, std::slice::from_raw_parts_mut(ptr, n))
        }
    }

    /// An `(n,)` array of `T` and its data, as [`new_vec`] (zero-filled if [`zeroed`](Self::zeroed)).
    pub fn vec<T: numpy::Element + Copy>(
        &mut self,
        n: usize,
    ) -> (Bound<'py, PyArray1<T>>, &'py mut [T]) {
        let Some((owner, ptr)) = self.carve::<T>(n) else {
            return new_vec::<T>(self.py, n);
        };
        // SAFETY: as in `rows`; any bytes (zero or an earlier output's) are a valid value of the
        // numeric `T` used here.
        unsafe {
            let view = numpy::ndarray::ArrayView1::from_shape_ptr(n, ptr.cast_const());
            let arr = PyArray1::borrow_from_array(&view, owner);
            (arr, std::slice::from_raw_parts_mut(ptr, n))
        }
    }
}
