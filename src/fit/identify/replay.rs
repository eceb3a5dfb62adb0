//! The replay: the logged torques and F/T readings played, open loop, into the simulated plant.

use super::Trace;
use crate::common::axes::{AXIS_NAMES, Axes};
use crate::common::signals::{ActuatorCommand, HandInput};
use crate::sim::plant::Plant;
use crate::sim::plant::params::{MAX_ACTUATION_DELAY_SAMPLES, PlantParams};

/// The hand of a replay: it applies `force_n` to the holder at `holder_m`, whatever the holder
/// does within the sample (a spring of 1 µN/m stretched to the force: within a sample's travel the
/// force changes by less than a nanonewton).
fn replay_hand(force_n: &Axes, holder_m: &Axes) -> HandInput {
    const SOFT_N_PER_M: f64 = 1e-6;
    HandInput {
        reference_position_m: holder_m + force_n / SOFT_N_PER_M,
        reference_velocity_m_per_s: Axes::zeros(),
        engagement: 1.0,
        stiffness_n_per_m: SOFT_N_PER_M,
        damping_ns_per_m: 0.0,
        max_force_n: f64::INFINITY,
    }
}

/// The fraction of the way from its reading toward the hand force the F/T sensor's first-order
/// filter moves over one sample, 1 − e^(−2π f_c T).
pub(crate) fn sensor_filter_gain(cutoff_hz: f64, sample_time_s: f64) -> f64 {
    1.0 - (-std::f64::consts::TAU * cutoff_hz * sample_time_s).exp()
}

/// The hand force over the interval from sample k to k + 1, the sensor's filter undone: with
/// F[k + 1] = F[k] + a (F_h − F[k]) for a force held over the interval, F_h = F[k] + (F[k + 1] −
/// F[k]) / a. At 200 Hz and 500 Hz samples (a = 0.92) it is nearly the reading at the end of the
/// interval; a 20 Hz sensor (a = 0.22) lags the hand by 8 ms, which read as is would bias the
/// masses by tens of per cent. It multiplies the sensor's noise by about √2 / a.
pub(crate) fn unfiltered_force(trace: &Trace, k: usize, filter_gain: f64) -> Axes {
    let (before, after) = (trace.human_force_n[k], trace.human_force_n[k + 1]);
    before + (after - before) / filter_gain
}

/// Half-width of the window of the segment-start speed: a least-squares slope over ±4 samples
/// (16 ms at 500 Hz) averages the encoder's quantisation (about 1 µm) down to a few µm/s, and over
/// so short a window the speed's own change does not show (the window is symmetric, so the
/// acceleration cancels).
const SPEED_HALF_WINDOW: usize = 4;

/// The carriage speed at sample `k`: the least-squares slope of the logged positions around it.
fn logged_speed(trace: &Trace, k: usize, dt: f64) -> Axes {
    let n = trace.len();
    let half = SPEED_HALF_WINDOW.min(k).min(n - 1 - k);
    if half == 0 {
        return Axes::zeros();
    }
    let mut slope = Axes::zeros();
    let mut norm = 0.0;
    for j in 1..=half {
        slope += (trace.position_m[k + j] - trace.position_m[k - j]) * j as f64;
        norm += 2.0 * (j * j) as f64;
    }
    slope / (norm * dt)
}

/// The positions the simulated plant with `plant` takes when the trace's torques and forces are
/// replayed into it (segment by segment, see the module documentation). Entry 0 is the logged
/// position; entry k > 0 is the position after the replayed interval k − 1 → k. The segments are
/// independent and replayed in parallel.
pub fn replay(plant: &PlantParams, trace: &Trace, segment_s: f64) -> Vec<Axes> {
    use rayon::prelude::*;
    let n = trace.len();
    let dt = trace.sample_time_s();
    let segment = segment_samples(trace, segment_s);
    let mut params = *plant;
    params.sensor.noise_std_n = 0.0;
    let delay = params.actuation_delay_samples as usize;
    let filter_gain = sensor_filter_gain(params.sensor.filter_cutoff_hz, dt);
    let command = |k: usize| ActuatorCommand {
        joint_torque_nm: trace.torque_nm[k],
        enable: true,
    };
    let mut out = trace.position_m.clone();
    if n < 2 {
        return out;
    }
    out[1..].par_chunks_mut(segment).enumerate().for_each(|(index, chunk)| {
        let start = index * segment;
        let mut sim = Plant::new(params, trace.position_m[start], 0);
        if start > 0 {
            // The commands of the delay line, newest first: the plant applies them before the
            // segment's own.
            let mut recent = [command(0); MAX_ACTUATION_DELAY_SAMPLES as usize];
            let waiting = delay.min(start);
            for (d, slot) in recent[..waiting].iter_mut().enumerate() {
                *slot = command(start - 1 - d);
            }
            sim.set_motion_state(
                &trace.position_m[start],
                &logged_speed(trace, start, dt),
                &recent[..waiting],
            );
        }
        for (offset, slot) in chunk.iter_mut().enumerate() {
            let k = start + offset;
            let force = unfiltered_force(trace, k, filter_gain);
            let hand = replay_hand(&force, &sim.truth().position_m);
            sim.advance(&command(k), &hand, dt);
            *slot = sim.truth().position_m;
        }
    });
    out
}

/// Samples per replay segment (the whole trace for 0).
pub(super) fn segment_samples(trace: &Trace, segment_s: f64) -> usize {
    if segment_s > 0.0 {
        ((segment_s / trace.sample_time_s()).round() as usize).max(2)
    } else {
        trace.len()
    }
}

/// Squared replay error per axis, summed over the samples.
pub(super) fn sse(replayed: &[Axes], trace: &Trace) -> Axes {
    let mut sum = Axes::zeros();
    for (r, x) in replayed.iter().zip(&trace.position_m) {
        let e = r - x;
        sum += e.component_mul(&e);
    }
    sum
}

/// The logged and replayed positions of every sample as CSV text, `time [s],x_log_x [m],
/// x_replay_x [m],...`, written with the `csv` crate.
pub fn replay_csv(trace: &Trace, replayed: &[Axes]) -> String {
    let mut csv = csv::Writer::from_writer(Vec::new());
    let mut header = vec!["time [s]".to_string()];
    for axis in AXIS_NAMES {
        header.push(format!("x_log_{axis} [m]"));
        header.push(format!("x_replay_{axis} [m]"));
    }
    csv.write_record(&header).expect("writing to memory");
    for (k, (x, r)) in trace.position_m.iter().zip(replayed).enumerate() {
        let mut row = vec![trace.time_s[k].to_string()];
        for axis in 0..3 {
            row.push(x[axis].to_string());
            row.push(r[axis].to_string());
        }
        csv.write_record(&row).expect("writing to memory");
    }
    String::from_utf8(csv.into_inner().expect("writing to memory")).expect("the CSV is UTF-8")
}
