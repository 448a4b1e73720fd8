//! The device stream protocol (strapdown_core::stream): the decoder as a class whose `feed`
//! returns whole arrays per chunk, the encoders, and the CRC.

use crate::arrays::{opt_rows_view, positive, rows_view, same_len, to_py1, to_py2};
use crate::module::add_functions;
use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};
use strapdown_core::stream::{
    crc16_ccitt_false, encode_info, encode_sample, Decoder, Event, Info, Sample, FLAG_MAG,
};

/// Streaming decoder of protocol v1 (docs/stream_protocol.md). `feed(data)` takes any chunk of
/// bytes and returns `(infos, samples)`: a list of info dicts (each with `at`, the number of
/// this chunk's samples that came before it) and a dict of arrays, one row per sample:
/// `sensor` u8, `seq` u32, `t_us` u32 (raw device time), `t` float64 s (unwrapped), `gyr`
/// (N, 3) rad/s, `acc` (N, 3) m/s², `mag` (N, 3) µT (NaN rows where the frame had none),
/// `has_mag` bool, `gap` u32 (samples missing just before), `event` u8 bits (1 clock wrap,
/// 2 restart, 4 time went back).
#[pyclass(name = "StreamDecoder", module = "strapdown._core")]
pub struct PyDecoder {
    inner: Decoder,
}

fn f64x3(v: [f32; 3]) -> [f64; 3] {
    v.map(f64::from)
}

#[pymethods]
impl PyDecoder {
    #[new]
    fn new() -> Self {
        PyDecoder {
            inner: Decoder::new(),
        }
    }

    #[allow(clippy::type_complexity)]
    fn feed<'py>(
        &mut self,
        py: Python<'py>,
        data: &[u8],
    ) -> PyResult<(Bound<'py, PyList>, Bound<'py, PyDict>)> {
        let events = py.detach(|| self.inner.feed(data));
        let infos = PyList::empty(py);
        let mut d = Vec::with_capacity(events.len());
        for e in events {
            match e {
                Event::Info(i) => {
                    let item = PyDict::new(py);
                    item.set_item("at", d.len())?;
                    item.set_item("sensor", i.sensor)?;
                    item.set_item("has_mag", i.flags & FLAG_MAG != 0)?;
                    item.set_item("flags", i.flags)?;
                    item.set_item("device_id", i.device_id)?;
                    item.set_item("rate_hz", f64::from(i.rate_hz))?;
                    item.set_item("units", i.units)?;
                    item.set_item("model", i.model)?;
                    infos.append(item)?;
                }
                Event::Sample(s) => d.push(s),
            }
        }
        let out = PyDict::new(py);
        out.set_item(
            "sensor",
            to_py1(py, d.iter().map(|s| s.sample.sensor).collect()),
        )?;
        out.set_item("seq", to_py1(py, d.iter().map(|s| s.sample.seq).collect()))?;
        out.set_item(
            "t_us",
            to_py1(py, d.iter().map(|s| s.sample.t_us).collect()),
        )?;
        out.set_item("t", to_py1(py, d.iter().map(|s| s.t_s).collect()))?;
        out.set_item(
            "gyr",
            to_py2(py, d.iter().map(|s| f64x3(s.sample.gyr)).collect()),
        )?;
        out.set_item(
            "acc",
            to_py2(py, d.iter().map(|s| f64x3(s.sample.acc)).collect()),
        )?;
        let nan = [f64::NAN; 3];
        let mag = d.iter().map(|s| s.sample.mag.map_or(nan, f64x3)).collect();
        out.set_item("mag", to_py2(py, mag))?;
        let has_mag: Vec<bool> = d.iter().map(|s| s.sample.mag.is_some()).collect();
        out.set_item("has_mag", to_py1(py, has_mag))?;
        out.set_item("gap", to_py1(py, d.iter().map(|s| s.gap).collect()))?;
        let event = d
            .iter()
            .map(|s| u8::from(s.wrapped) | u8::from(s.restart) << 1 | u8::from(s.time_error) << 2)
            .collect();
        out.set_item("event", to_py1::<u8>(py, event))?;
        Ok((infos, out))
    }

    /// Counters since the decoder was made (see strapdown_core::stream::Stats).
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.inner.stats();
        let d = PyDict::new(py);
        for (k, v) in [
            ("bytes", s.bytes),
            ("frames", s.frames),
            ("samples", s.samples),
            ("infos", s.infos),
            ("crc_errors", s.crc_errors),
            ("bad_length", s.bad_length),
            ("bad_version", s.bad_version),
            ("unknown_type", s.unknown_type),
            ("garbage_bytes", s.garbage_bytes),
            ("dropped", s.dropped),
            ("duplicates", s.duplicates),
            ("restarts", s.restarts),
            ("wraps", s.wraps),
            ("time_errors", s.time_errors),
        ] {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    /// Bytes held back waiting for the rest of a frame.
    #[getter]
    fn pending(&self) -> usize {
        self.inner.pending()
    }
}

fn f32x3(v: &[f64; 3]) -> [f32; 3] {
    v.map(|x| x as f32)
}

/// Sample frames, one per row, concatenated: `seq` and `t_us` (N,) uint32, `gyr` rad/s,
/// `acc` m/s² and optional `mag` µT (N, 3) float64 (sent as float32).
#[pyfunction]
#[pyo3(signature = (sensor, seq, t_us, gyr, acc, mag=None))]
fn stream_encode_samples<'py>(
    py: Python<'py>,
    sensor: u8,
    seq: PyReadonlyArray1<'py, u32>,
    t_us: PyReadonlyArray1<'py, u32>,
    gyr: PyReadonlyArray2<'py, f64>,
    acc: PyReadonlyArray2<'py, f64>,
    mag: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<Bound<'py, PyBytes>> {
    let (g, a) = (rows_view::<3>("gyr", &gyr)?, rows_view::<3>("acc", &acc)?);
    let m = opt_rows_view::<3>("mag", &mag)?;
    let n = g.len();
    same_len(("gyr", n), ("acc", a.len()))?;
    let (seq, t_us) = (seq.as_array(), t_us.as_array());
    same_len(("gyr", n), ("seq", seq.len()))?;
    same_len(("gyr", n), ("t_us", t_us.len()))?;
    if let Some(m) = &m {
        same_len(("gyr", n), ("mag", m.len()))?;
    }
    let mut out = Vec::with_capacity(n * 54);
    for i in 0..n {
        out.extend(encode_sample(&Sample {
            sensor,
            seq: seq[i],
            t_us: t_us[i],
            gyr: f32x3(&g[i]),
            acc: f32x3(&a[i]),
            mag: m.as_ref().map(|m| f32x3(&m[i])),
        }));
    }
    Ok(PyBytes::new(py, &out))
}

/// One info frame: sensor index, model name, nominal rate Hz, board id, whether samples carry
/// a magnetometer.
#[pyfunction]
#[pyo3(signature = (sensor, model, rate_hz, device_id=0, has_mag=true))]
fn stream_encode_info<'py>(
    py: Python<'py>,
    sensor: u8,
    model: &str,
    rate_hz: f64,
    device_id: u32,
    has_mag: bool,
) -> PyResult<Bound<'py, PyBytes>> {
    positive("rate_hz", rate_hz)?;
    let info = Info {
        sensor,
        flags: if has_mag { FLAG_MAG } else { 0 },
        device_id,
        rate_hz: rate_hz as f32,
        units: 0,
        model: model.to_owned(),
    };
    Ok(PyBytes::new(py, &encode_info(&info)))
}

/// CRC-16/CCITT-FALSE of `data` (the protocol's frame check).
#[pyfunction]
fn crc16_ccitt(data: &[u8]) -> u16 {
    crc16_ccitt_false(data)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyDecoder>()?;
    add_functions!(m, stream_encode_samples, stream_encode_info, crc16_ccitt);
    Ok(())
}
