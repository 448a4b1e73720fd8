//! Integration test through the public API: a hobby board streams a raw (uncalibrated) gyro over
//! the stream protocol, the bytes are decoded, and the error-state filter with the
//! uncalibrated-gyro prior learns the offset at the initial rest and keeps the attitude through
//! a turn. Exercises `stream`, `orientation::mekf` and `quat` together, as `strapdown stream`
//! and `strapdown record` do.

use strapdown_core::orientation::{Mekf, MekfParams, OrientationFilter};
use strapdown_core::quat::{self, Quat, Vec3};
use strapdown_core::stream::{encode_info, encode_sample, Decoder, Event, Info, Sample};

const RATE: f64 = 100.0;
/// The report's LSM9DS1 gyro offsets (§4.2.2), rad/s: 4.4 / 4.8 / 9.8 °/s.
const OFFSET: Vec3 = [0.0771, 0.0842, 0.1717];
const G: f64 = 9.81;
/// Earth field in ENU, µT (dip ≈ 60°).
const FIELD: Vec3 = [0.0, 24.0, -41.0];

/// True rate (rad/s, sensor frame) at time `t`: still 4 s, a 3 s turn, still again.
fn true_rate(t: f64) -> Vec3 {
    if (4.0..7.0).contains(&t) {
        let s = (std::f64::consts::PI * (t - 4.0) / 3.0).sin();
        [0.6 * s, -0.4 * s, 1.1 * s]
    } else {
        [0.0; 3]
    }
}

/// The board's frames and the true attitudes at each sample.
fn board_stream(n: usize) -> (Vec<u8>, Vec<Quat>) {
    let info = Info {
        sensor: 0,
        flags: strapdown_core::stream::FLAG_MAG,
        device_id: 7,
        rate_hz: RATE as f32,
        units: 0,
        model: "LSM9DS1".into(),
    };
    let mut bytes = encode_info(&info);
    let mut q = quat::normalize(&[0.9, 0.2, -0.3, 0.25]);
    let mut truth = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 / RATE;
        if k > 0 {
            // Midpoint rate: the exact attitude for this smooth rate to O(dt³).
            q = quat::integrate(&q, &true_rate(t - 0.5 / RATE), 1.0 / RATE);
        }
        truth.push(q);
        let w = true_rate(t);
        let up = quat::rotate_inv(&q, &[0.0, 0.0, G]);
        let m = quat::rotate_inv(&q, &FIELD);
        let f = |v: Vec3| [v[0] as f32, v[1] as f32, v[2] as f32];
        let s = Sample {
            sensor: 0,
            seq: k as u32,
            t_us: (t * 1e6).round() as u32,
            gyr: f([w[0] + OFFSET[0], w[1] + OFFSET[1], w[2] + OFFSET[2]]),
            acc: f(up),
            mag: Some(f(m)),
        };
        bytes.extend(encode_sample(&s));
    }
    (bytes, truth)
}

fn raw_params() -> MekfParams {
    let d = 1f64.to_radians();
    MekfParams {
        bias_init: 3.0 * d,
        bias_clip: 30.0 * d,
        ..MekfParams::default()
    }
}

#[test]
fn a_raw_board_stream_is_decoded_and_its_offset_learnt_at_the_first_rest() {
    let n = (10.0 * RATE) as usize;
    let (bytes, truth) = board_stream(n);
    let mut dec = Decoder::new();
    // Fed in uneven chunks, as a serial port delivers them.
    let mut events = Vec::new();
    for chunk in bytes.chunks(61) {
        events.extend(dec.feed(chunk));
    }
    assert!(matches!(events.first(), Some(Event::Info(i)) if i.model == "LSM9DS1"));
    let samples: Vec<_> = events
        .iter()
        .filter_map(|e| match e {
            Event::Sample(d) => Some(*d),
            _ => None,
        })
        .collect();
    assert_eq!(samples.len(), n);
    assert_eq!(dec.stats().dropped, 0);

    let mut filter = Mekf::new(raw_params());
    let mut calibrated = Mekf::new(MekfParams::default());
    let mut last_t = None;
    let (mut err_end, mut err_cal) = (0.0, 0.0);
    for (k, d) in samples.iter().enumerate() {
        let dt = last_t.map_or(1.0 / RATE, |t0| d.t_s - t0);
        last_t = Some(d.t_s);
        let g = d.sample.gyr.map(f64::from);
        let a = d.sample.acc.map(f64::from);
        let m = d.sample.mag.map(|m| m.map(f64::from));
        let q = filter.update(&g, &a, m.as_ref(), dt);
        let qc = calibrated.update(&g, &a, m.as_ref(), dt);
        if k == (3.9 * RATE) as usize {
            // End of the first rest: the offset is known to the f32 quantisation.
            let b = filter.gyro_bias();
            for i in 0..3 {
                assert!((b[i] - OFFSET[i]).abs() < 0.05f64.to_radians(), "{b:?}");
            }
        }
        if k == n - 1 {
            err_end = quat::angle_between(&q.expect("started"), &truth[k]).to_degrees();
            err_cal = quat::angle_between(&qc.expect("started"), &truth[k]).to_degrees();
        }
    }
    // Through the turn and the second rest the attitude holds; the calibrated prior, clipped
    // at 2 °/s, cannot hold it against a 9.8 °/s offset.
    assert!(
        err_end < 0.5 && err_cal > 4.0 * err_end,
        "{err_end} {err_cal}"
    );
    let b = calibrated.gyro_bias();
    assert!(
        b.iter().all(|x| x.abs() <= 2f64.to_radians() + 1e-12),
        "{b:?}"
    );
}
