//! Transition metrics of a recorded run, from the true plant signals or from the controller's
//! own estimates.
//!
//! The window of a switch to AutM at t_s runs from t_s to the next switch (or the end of the
//! run). In it, with F(t) the contact force magnitude on the contacting axis and F_∞ its mean over
//! the last [`SETTLED_WINDOW_S`] of the window:
//! - `position_overshoot_mm`: max |x(t) − x(t_s)| over the position-maintaining axes;
//! - `force_drop_n`: max(0, F(t_s) − min F(t));
//! - `force_overshoot_n`: max(0, max F(t) − F_∞);
//! - `settling_time_s`: from t_s until F stays within ±[`SETTLING_BAND`] of F_∞;
//! - `steady_state_error_n`: |F_∞ − |F_d||, and in percent of |F_d|;
//! - `oscillation_count`: swings of F − F_∞ from beyond +[`OSCILLATION_BAND`]·F_∞ to beyond −that
//!   band or back (likewise `position_oscillation_count` with a band of
//!   [`POSITION_OSCILLATION_BAND_M`] around the final position);
//! - `min_contact_force_n`: min F(t), positive when contact was held throughout.
//!
//! Metrics end at the first fault stop; whether the run was stable is [`crate::eval::verdict`]'s.
//!
//! A window longer than [`MAX_WINDOW_S`] is measured over its first [`MAX_WINDOW_S`] (its
//! `window_s` says so): a transition has long settled by then, and the metrics of a run of any
//! length are computed as it goes ([`TransitionMeter`]) from that bounded stretch, so a day-long
//! AutM hold needs no day of samples in memory.

use serde::Serialize;

use crate::common::axes::{Axes, AxisRole};
use crate::control::Mode;
use crate::host::control_loop::Sample;
use crate::params::ControllerParams;

/// The final stretch of a window over which the settled force is averaged.
pub const SETTLED_WINDOW_S: f64 = 1.0;
/// Settling band, a fraction of the settled force.
pub const SETTLING_BAND: f64 = 0.05;
/// Oscillation band, a fraction of the settled force.
pub const OSCILLATION_BAND: f64 = 0.02;
/// Oscillation band of the position-maintaining axes.
pub const POSITION_OSCILLATION_BAND_M: f64 = 1.0e-4;
/// Contact force below which there is no contact to measure.
pub const CONTACT_THRESHOLD_N: f64 = 1.0;
/// Longest stretch after a switch that its metrics are computed over: twenty times the longest
/// settling time the paper reports (2.28 s) and twice the longest shipped AutM hold (exp3's
/// 30 s). It bounds the samples a run keeps for its metrics: 30 000 at 500 Hz, about 5 MB (of
/// the few signals the metrics read, not whole samples).
pub const MAX_WINDOW_S: f64 = 60.0;

/// Which signals the metrics are computed from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SignalSource {
    /// The plant's true position and contact force.
    Truth,
    /// The measured position and the observer's F̂_en.
    Estimate,
}

/// The metrics of one switch to AutM.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TransitionMetrics {
    pub source: SignalSource,
    pub switch_time_s: f64,
    /// The stretch measured: to the next switch or the end of the run, at most [`MAX_WINDOW_S`].
    pub window_s: f64,
    pub position_overshoot_mm: f64,
    pub position_oscillation_count: u32,
    /// How far the robot came back after its largest excursion from x(t_s), max over the
    /// position-maintaining axes: a robot that coasts and is pulled back reverses.
    pub position_reversal_mm: f64,
    /// Energy the controller generated on its F_ta → ẋ_m port during the window (the passivity
    /// observer's deepest fall below zero, see `Diagnostics::port_energy_j`); 0 for a passive
    /// transition, `None` for the force-position baseline, which has no such port.
    pub energy_generated_j: Option<f64>,
    /// Energy the robot put into the environment during the window: the environment port's
    /// observer's deepest fall below zero (`Diagnostics::environment_port_energy_j`).
    pub environment_energy_generated_j: f64,
    /// Energy the motors put into the mechanism during the window, likewise from the actuator
    /// port's observer (`Diagnostics::actuator_port_energy_j`).
    pub actuator_energy_generated_j: f64,
    /// max |ẋ_m| over the axes in the sample before the switch.
    pub command_speed_at_switch_m_per_s: f64,
    /// Whether Theorem 1's condition held at the switch: |ẋ_m| ≤ the stationary speed.
    pub ready_at_switch: bool,
    pub contact_force_at_switch_n: Option<f64>,
    pub desired_force_n: Option<f64>,
    pub force_drop_n: Option<f64>,
    pub force_overshoot_n: Option<f64>,
    pub settled_force_n: Option<f64>,
    pub settling_time_s: Option<f64>,
    pub steady_state_error_n: Option<f64>,
    pub steady_state_error_pct: Option<f64>,
    pub oscillation_count: Option<u32>,
    pub min_contact_force_n: Option<f64>,
}

/// The number of samples before the first fault stop (all of them when there is none): metrics
/// describe the controller, and after a fault stop the brake holds the robot, not the controller.
pub fn before_fault(samples: &[Sample]) -> usize {
    samples.iter().position(|s| s.fault.is_some()).unwrap_or(samples.len())
}

/// The sample ranges `start..end` of every AutM window: from a switch to AutM to the next switch
/// (or the end of `samples`).
pub fn autonomous_windows(samples: &[Sample]) -> impl Iterator<Item = (usize, usize)> + '_ {
    let switches = samples
        .iter()
        .enumerate()
        .filter(|(_, s)| s.controller.switched)
        .map(|(i, _)| i);
    let ends = switches.clone().skip(1).chain(std::iter::once(samples.len()));
    switches
        .zip(ends)
        .filter(move |&(start, _)| samples[start].controller.target_mode == Mode::Autonomous)
}

pub fn position(sample: &Sample, source: SignalSource, axis: usize) -> f64 {
    match (source, &sample.truth) {
        (SignalSource::Truth, Some(t)) => t.position_m[axis],
        _ => sample.controller.position_m[axis],
    }
}

pub fn contact_force(sample: &Sample, source: SignalSource, axis: usize) -> f64 {
    match (source, &sample.truth) {
        (SignalSource::Truth, Some(t)) => t.contact_force_n[axis].abs(),
        _ => sample.controller.environment_force_n[axis].abs(),
    }
}

/// The largest retreat from the peak excursion after it: with d(t) the displacement along the
/// direction of the largest |d|, max over t after the peak of d_peak − d(t).
fn reversal_after_peak(displacement: impl Iterator<Item = f64> + Clone) -> f64 {
    let Some((peak_index, peak)) = displacement
        .clone()
        .enumerate()
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
    else {
        return 0.0;
    };
    let direction = peak.signum();
    displacement
        .skip(peak_index)
        .map(|d| direction * (peak - d))
        .fold(0.0, f64::max)
}

/// Counts swings of `values − center` between beyond +band and beyond −band.
pub fn count_swings(values: impl Iterator<Item = f64>, center: f64, band: f64) -> u32 {
    let mut last_side = 0i8;
    let mut swings = 0;
    for v in values {
        let side = if v - center > band {
            1
        } else if v - center < -band {
            -1
        } else {
            0
        };
        if side != 0 {
            if last_side != 0 && side != last_side {
                swings += 1;
            }
            last_side = side;
        }
    }
    swings
}

/// A periodic oscillation found in a signal: its frequency and its size.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Periodicity {
    pub frequency_hz: f64,
    /// Peak to peak about the signal's linear trend, over the whole stretch.
    pub peak_to_peak: f64,
    /// The smaller peak to peak of the stretch's two halves: the oscillation's size throughout.
    pub sustained_peak_to_peak: f64,
    /// The second half's peak to peak over the first's: below 1 a decay, about 1 sustained.
    pub second_half_ratio: f64,
}

/// Normalised autocorrelation a periodic stretch reaches at its period: a sine gives 1 less
/// what its noise takes, white noise about 0. Half means that at least half the signal's power
/// repeats with the period, which is an oscillation and not noise.
pub const PERIODIC_MIN_CORRELATION: f64 = 0.5;
/// Longest period looked for, in samples (0.25 s at 2 ms: 4 Hz and up). The oscillations the
/// verdict is after (limit cycles of the contact through the delay and the inner loop) are at
/// tens of hertz; a slower swing would be an operator's.
pub const PERIODIC_MAX_LAG_SAMPLES: usize = 125;

/// The periodic oscillation of `values` (sampled every `dt_s`), if there is one: the residual
/// about the linear trend (so a drift is no oscillation) must correlate with itself one period
/// later at least [`PERIODIC_MIN_CORRELATION`]. The period is the lag of the first peak of the
/// autocorrelation after its first fall below zero, refined by a parabola through that peak.
/// Allocates the residual once; it is meant for the end of a window, not the control loop.
pub fn periodic_oscillation(values: &[f64], dt_s: f64) -> Option<Periodicity> {
    let n = values.len();
    if n < 16 {
        return None;
    }
    let residual = detrended(values);
    let power: f64 = residual.iter().map(|r| r * r).sum();
    if power <= 0.0 {
        return None;
    }
    let max_lag = PERIODIC_MAX_LAG_SAMPLES.min(n / 4);
    // Every lag's correlation once: the search below reads each up to three times.
    let mut correlations = [0.0; PERIODIC_MAX_LAG_SAMPLES + 1];
    for (lag, c) in correlations.iter_mut().enumerate().take(max_lag + 1) {
        let sum: f64 = residual[..n - lag]
            .iter()
            .zip(&residual[lag..])
            .map(|(a, b)| a * b)
            .sum();
        *c = sum / power * n as f64 / (n - lag) as f64;
    }
    let correlation = |lag: usize| correlations[lag];
    let first_negative = (1..max_lag).find(|&lag| correlation(lag) < 0.0)?;
    // The first local maximum that reaches the threshold is the period; the later ones are its
    // multiples (and may be a hair higher).
    let (lag, peak) = (first_negative..max_lag - 1)
        .map(|lag| (lag, correlation(lag)))
        .find(|&(lag, r)| r >= PERIODIC_MIN_CORRELATION && r >= correlation(lag - 1) && r >= correlation(lag + 1))?;
    let (before, after) = (correlation(lag - 1), correlation(lag + 1));
    let curvature = before - 2.0 * peak + after;
    let offset = if curvature < 0.0 {
        0.5 * (before - after) / curvature
    } else {
        0.0
    };
    let peak_to_peak = |r: &[f64]| {
        let (lo, hi) = r.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
        hi - lo
    };
    let (first, second) = (peak_to_peak(&residual[..n / 2]), peak_to_peak(&residual[n / 2..]));
    Some(Periodicity {
        frequency_hz: 1.0 / ((lag as f64 + offset) * dt_s),
        peak_to_peak: peak_to_peak(&residual),
        sustained_peak_to_peak: first.min(second),
        second_half_ratio: second / first,
    })
}

/// `values` less their least-squares line.
fn detrended(values: &[f64]) -> Vec<f64> {
    let n = values.len() as f64;
    let mean_i = 0.5 * (n - 1.0);
    let mean_v = values.iter().sum::<f64>() / n;
    let (mut cov, mut var) = (0.0, 0.0);
    for (i, v) in values.iter().enumerate() {
        let di = i as f64 - mean_i;
        cov += di * (v - mean_v);
        var += di * di;
    }
    let slope = if var > 0.0 { cov / var } else { 0.0 };
    values
        .iter()
        .enumerate()
        .map(|(i, v)| v - mean_v - slope * (i as f64 - mean_i))
        .collect()
}

/// Metrics of every switch to AutM in `samples`, over the samples before the first fault stop
/// (a [`TransitionMeter`] fed with them): [from the truth, from the estimates].
pub fn transitions(samples: &[Sample], params: &ControllerParams) -> [Vec<TransitionMetrics>; 2] {
    let mut meter = TransitionMeter::new(params);
    for sample in samples {
        meter.push(sample);
    }
    meter.finish()
}

/// The transition metrics of a run computed as its samples arrive, on both measures. It keeps
/// the samples of the open AutM window up to [`MAX_WINDOW_S`] (the window's later samples do not
/// change its metrics) and the metrics of the windows closed so far, so its memory is bounded by
/// the window and by the number of switches, not by the length of the run.
#[derive(Clone, Debug)]
pub struct TransitionMeter {
    params: ControllerParams,
    capacity: usize,
    /// The open AutM window's first `capacity` samples, as the signals the metrics read of each
    /// ([`WindowRow`], 56 bytes instead of a whole 640-byte [`Sample`]).
    window: Vec<WindowRow>,
    /// What the metrics need of the open window besides its rows, kept as it goes.
    window_extent: WindowExtent,
    in_window: bool,
    /// ẋ_m of the sample before the open window's switch.
    window_before: Option<Axes>,
    /// ẋ_m of the latest sample.
    previous: Option<Axes>,
    /// A fault stop was seen: metrics end there.
    stopped: bool,
    /// Metrics of the closed windows: [truth, estimate].
    closed: [Vec<TransitionMetrics>; 2],
}

impl TransitionMeter {
    pub fn new(params: &ControllerParams) -> Self {
        Self {
            params: *params,
            capacity: ((MAX_WINDOW_S / params.sample_time_s).round() as usize).max(1),
            window: Vec::new(),
            window_extent: WindowExtent::default(),
            in_window: false,
            window_before: None,
            previous: None,
            stopped: false,
            closed: [Vec::new(), Vec::new()],
        }
    }

    /// Adds the next sample of the run.
    pub fn push(&mut self, sample: &Sample) {
        self.push_with_values(sample, &role_values(sample, &self.params.transition.axis_roles));
    }

    /// [`TransitionMeter::push`] with the sample's [`role_values`] already worked out.
    #[inline(always)]
    pub fn push_with_values(&mut self, sample: &Sample, values: &RoleValues) {
        if self.stopped {
            return;
        }
        if sample.fault.is_some() {
            self.close();
            self.stopped = true;
            return;
        }
        if sample.controller.switched {
            self.close();
            if sample.controller.target_mode == Mode::Autonomous {
                self.in_window = true;
                self.window_before = self.previous;
                // Once, exactly: a doubling Vec would end at 32 768 samples for a 30 000 window.
                self.window.reserve_exact(self.capacity);
            }
        }
        if self.in_window && self.window.len() < self.capacity {
            self.window_extent.add(sample, self.window.is_empty());
            self.window.push(WindowRow {
                time_s: sample.time_s,
                values: *values,
            });
        }
        self.previous = Some(sample.controller.command_velocity_m_per_s);
    }

    fn close(&mut self) {
        if self.in_window && !self.window.is_empty() {
            let before = self.window_before.as_ref();
            for (closed, source) in self.closed.iter_mut().zip(SOURCES) {
                closed.push(window_metrics(
                    before,
                    &self.window,
                    &self.window_extent,
                    &self.params,
                    source,
                ));
            }
        }
        self.window.clear();
        self.window_extent = WindowExtent::default();
        self.in_window = false;
    }

    /// Samples held for the open window (at most [`MAX_WINDOW_S`] of them).
    pub fn kept_samples(&self) -> usize {
        self.window.len()
    }

    /// The metrics of every switch to AutM: [from the truth, from the estimates].
    pub fn finish(mut self) -> [Vec<TransitionMetrics>; 2] {
        self.close();
        self.closed
    }
}

/// What [`window_metrics`] reads of each [`Sample`]: a 30 s AutM hold keeps 15 000 of them, and
/// a whole sample each (640 bytes) made their copying and the page faults of the fresh buffer a
/// tenth of an Exp3 run's CPU time.
#[derive(Clone, Copy, Debug)]
struct WindowRow {
    time_s: f64,
    /// [truth, estimate] per axis: the contact force magnitude on a contacting axis, the position
    /// on a position-maintaining one ([`role_values`]).
    values: RoleValues,
}

impl WindowRow {
    fn value(&self, source: SignalSource, axis: usize) -> f64 {
        self.values[source_index(source)][axis]
    }
}

/// Per source ([truth, estimate]) and axis, the value the metrics and the verdict follow on it:
/// [`contact_force`] on a contacting axis, [`position`] on a position-maintaining one.
pub type RoleValues = [[f64; 3]; 2];

/// A sample's [`RoleValues`].
pub fn role_values(s: &Sample, roles: &[AxisRole; 3]) -> RoleValues {
    let value = |source, axis: usize| match roles[axis] {
        AxisRole::Contacting => contact_force(s, source, axis),
        AxisRole::PositionMaintaining => position(s, source, axis),
    };
    SOURCES.map(|source| [0, 1, 2].map(|axis| value(source, axis)))
}

/// The measures in the order of [`role_values`]'s rows and of every per-measure state.
pub const SOURCES: [SignalSource; 2] = [SignalSource::Truth, SignalSource::Estimate];

/// The index of `source` in [`role_values`]'s rows.
pub fn source_index(source: SignalSource) -> usize {
    match source {
        SignalSource::Truth => 0,
        SignalSource::Estimate => 1,
    }
}

/// What a window's metrics read of its samples besides the rows, accumulated as they come.
#[derive(Clone, Copy, Debug, Default)]
struct WindowExtent {
    /// ẋ_m of the window's first sample (the speed at a switch at the start of a run).
    first_command_velocity_m_per_s: Axes,
    /// F_d of its latest sample.
    last_desired_force_n: Axes,
    /// Whether some sample had an F_ta port (the force-position baseline has none).
    has_port: bool,
    /// The lowest readings of the three passivity observers, J (0 when never below; NaN
    /// readings skipped): the F_ta → ẋ_m port, the environment and the actuator ports.
    lowest_port_energy_j: f64,
    lowest_environment_port_energy_j: f64,
    lowest_actuator_port_energy_j: f64,
}

impl WindowExtent {
    fn add(&mut self, s: &Sample, first: bool) {
        let d = &s.controller;
        if first {
            self.first_command_velocity_m_per_s = d.command_velocity_m_per_s;
        }
        self.last_desired_force_n = d.desired_force_n;
        self.has_port |= d.target_force_n != Axes::zeros();
        self.lowest_port_energy_j = self.lowest_port_energy_j.min(d.port_energy_j);
        let lowest_finite = |lowest: f64, e: f64| if e.is_finite() { lowest.min(e) } else { lowest };
        self.lowest_environment_port_energy_j =
            lowest_finite(self.lowest_environment_port_energy_j, d.environment_port_energy_j);
        self.lowest_actuator_port_energy_j =
            lowest_finite(self.lowest_actuator_port_energy_j, d.actuator_port_energy_j);
    }

    /// Energy generated on the F_ta → ẋ_m port: its observer's deepest fall below zero; `None`
    /// without a port.
    fn generated_energy_j(&self) -> Option<f64> {
        self.has_port.then_some(0.0 - self.lowest_port_energy_j)
    }
}

/// `before_velocity`: ẋ_m of the sample before the switch (none at the start of a run).
fn window_metrics(
    before_velocity: Option<&Axes>,
    window: &[WindowRow],
    extent: &WindowExtent,
    params: &ControllerParams,
    source: SignalSource,
) -> TransitionMetrics {
    let first = &window[0];
    let command_speed = before_velocity
        .unwrap_or(&extent.first_command_velocity_m_per_s)
        .iter()
        .fold(0.0_f64, |m, v| m.max(v.abs()));
    let dt = params.sample_time_s;
    let roles = params.transition.axis_roles;
    let settled_len = ((SETTLED_WINDOW_S / dt) as usize).clamp(1, window.len());
    let tail = &window[window.len() - settled_len..];
    let position = position_excursion(window, tail, &roles, source);
    let mut metrics = TransitionMetrics {
        source,
        switch_time_s: first.time_s,
        window_s: window.len() as f64 * dt,
        position_overshoot_mm: position.overshoot_m * 1000.0,
        position_reversal_mm: position.reversal_m * 1000.0,
        energy_generated_j: extent.generated_energy_j(),
        environment_energy_generated_j: 0.0 - extent.lowest_environment_port_energy_j,
        actuator_energy_generated_j: 0.0 - extent.lowest_actuator_port_energy_j,
        position_oscillation_count: position.oscillations,
        command_speed_at_switch_m_per_s: command_speed,
        ready_at_switch: command_speed <= params.transition.stationary_speed_m_per_s,
        contact_force_at_switch_n: None,
        desired_force_n: None,
        force_drop_n: None,
        force_overshoot_n: None,
        settled_force_n: None,
        settling_time_s: None,
        steady_state_error_n: None,
        steady_state_error_pct: None,
        oscillation_count: None,
        min_contact_force_n: None,
    };
    if let Some(axis) = (0..3).find(|&a| roles[a] == AxisRole::Contacting) {
        let desired = extent.last_desired_force_n[axis].abs();
        add_force_metrics(&mut metrics, window, tail, axis, desired, dt);
    }
    metrics
}

/// The worst of the position-maintaining axes over one window, each axis measured
/// from where it stood at the switch.
struct PositionExcursion {
    overshoot_m: f64,
    reversal_m: f64,
    oscillations: u32,
}

/// Position overshoot, reversal after the peak, and swings about the settled
/// position, the maximum of each over the position-maintaining axes.
fn position_excursion(
    window: &[WindowRow],
    tail: &[WindowRow],
    roles: &[AxisRole; 3],
    source: SignalSource,
) -> PositionExcursion {
    let first = &window[0];
    let mut overshoot: f64 = 0.0;
    let mut oscillations = 0;
    let mut reversal: f64 = 0.0;
    for axis in (0..3).filter(|&a| roles[a] == AxisRole::PositionMaintaining) {
        let x_s = first.value(source, axis);
        reversal = reversal.max(reversal_after_peak(window.iter().map(|s| s.value(source, axis) - x_s)));
        overshoot = window
            .iter()
            .map(|s| (s.value(source, axis) - x_s).abs())
            .fold(overshoot, f64::max);
        let x_final = tail.iter().map(|s| s.value(source, axis)).sum::<f64>() / tail.len() as f64;
        oscillations = oscillations.max(count_swings(
            window.iter().map(|s| s.value(source, axis)),
            x_final,
            POSITION_OSCILLATION_BAND_M,
        ));
    }
    PositionExcursion {
        overshoot_m: overshoot,
        reversal_m: reversal,
        oscillations,
    }
}

/// Fills the contact-force metrics of `metrics` from the contacting axis; left
/// `None` when the axis was not in contact at the switch, since a drop or an
/// overshoot measured from no contact means nothing.
fn add_force_metrics(
    metrics: &mut TransitionMetrics,
    window: &[WindowRow],
    tail: &[WindowRow],
    axis: usize,
    desired: f64,
    dt: f64,
) {
    let source = metrics.source;
    let t_s = window[0].time_s;
    let at_switch = window[0].value(source, axis);
    if at_switch < CONTACT_THRESHOLD_N {
        return;
    }
    let forces = || window.iter().map(|s| s.value(source, axis));
    let settled = tail.iter().map(|s| s.value(source, axis)).sum::<f64>() / tail.len() as f64;
    let (min, max) = forces().fold((f64::INFINITY, f64::NEG_INFINITY), |(min, max), f| {
        (min.min(f), max.max(f))
    });
    let band = SETTLING_BAND * settled;
    let last_outside = window
        .iter()
        .rposition(|s| (s.value(source, axis) - settled).abs() > band);
    metrics.contact_force_at_switch_n = Some(at_switch);
    metrics.desired_force_n = Some(desired);
    metrics.force_drop_n = Some((at_switch - min).max(0.0));
    metrics.force_overshoot_n = Some((max - settled).max(0.0));
    metrics.settled_force_n = Some(settled);
    metrics.settling_time_s = Some(last_outside.map_or(0.0, |i| window[i].time_s + dt - t_s));
    metrics.steady_state_error_n = Some((settled - desired).abs());
    metrics.steady_state_error_pct = Some(if desired > 0.0 {
        100.0 * (settled - desired).abs() / desired
    } else {
        f64::NAN
    });
    metrics.oscillation_count = Some(count_swings(forces(), settled, OSCILLATION_BAND * settled));
    metrics.min_contact_force_n = Some(min);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_energy_is_the_observers_deepest_fall_below_zero() {
        let extent_of = |readings_j: &[f64], has_port: bool| {
            let mut extent = WindowExtent::default();
            for (i, &energy_j) in readings_j.iter().enumerate() {
                let mut s = Sample::default();
                s.controller.target_force_n.x = if has_port { 1.0 } else { 0.0 };
                s.controller.port_energy_j = energy_j;
                extent.add(&s, i == 0);
            }
            extent
        };
        assert_eq!(
            extent_of(&[0.2, 0.1, -0.3, -0.1, 0.4], true).generated_energy_j(),
            Some(0.3)
        );
        assert_eq!(extent_of(&[0.2, 0.0, 0.5], true).generated_energy_j(), Some(0.0));
        assert_eq!(extent_of(&[0.2, f64::NAN, -0.1], true).generated_energy_j(), Some(0.1));
        assert_eq!(extent_of(&[-0.3], false).generated_energy_j(), None, "no F_ta port");
    }

    #[test]
    fn a_window_longer_than_a_minute_is_measured_over_its_first_minute_and_no_more_is_kept() {
        let params = ControllerParams::paper();
        let mut meter = TransitionMeter::new(&params);
        let capacity = (MAX_WINDOW_S / params.sample_time_s).round() as usize;
        for i in 0..capacity + 5000 {
            let mut s = Sample {
                time_s: i as f64 * params.sample_time_s,
                ..Sample::default()
            };
            s.controller.switched = i == 0;
            s.controller.target_mode = Mode::Autonomous;
            s.controller.position_m.x = if i < capacity { 0.0 } else { 1.0 };
            meter.push(&s);
            assert!(meter.kept_samples() <= capacity);
        }
        let [_, estimate] = meter.finish();
        assert_eq!(estimate.len(), 1);
        assert!(
            (estimate[0].window_s - MAX_WINDOW_S).abs() < 1e-9,
            "{}",
            estimate[0].window_s
        );
        assert_eq!(
            estimate[0].position_overshoot_mm, 0.0,
            "the jump after the first minute is not in it"
        );
    }

    #[test]
    fn the_reversal_is_the_retreat_from_the_peak_excursion() {
        let coast_and_pull_back = [0.0, 2.0, 5.0, 6.0, 5.5, 4.0, 4.5];
        assert_eq!(reversal_after_peak(coast_and_pull_back.into_iter()), 2.0);
        let monotone = [0.0, -1.0, -3.0, -3.0];
        assert_eq!(reversal_after_peak(monotone.into_iter()), 0.0);
    }

    #[test]
    fn swings_are_counted_only_beyond_the_band() {
        let values = [0.0, 2.0, 0.5, -2.0, 0.2, 0.3, 2.0, 0.0];
        assert_eq!(count_swings(values.into_iter(), 0.0, 1.0), 2, "+ then − then +");
        assert_eq!(count_swings(values.into_iter(), 0.0, 5.0), 0);
    }

    fn sampled(n: usize, mut f: impl FnMut(f64) -> f64) -> Vec<f64> {
        (0..n).map(|i| f(i as f64 * 0.002)).collect()
    }

    #[test]
    fn a_65_hz_oscillation_of_2_n_is_found_with_its_frequency_and_size() {
        let force = sampled(500, |t| 55.0 + (std::f64::consts::TAU * 65.0 * t).sin());
        let found = periodic_oscillation(&force, 0.002).expect("an oscillation");
        assert!((found.frequency_hz - 65.0).abs() < 1.5, "{found:?}");
        assert!((found.peak_to_peak - 2.0).abs() < 0.05, "{found:?}");
        assert!((found.sustained_peak_to_peak - 2.0).abs() < 0.05, "{found:?}");
    }

    #[test]
    fn noise_and_a_drift_are_no_oscillation() {
        // A deterministic pseudo-random sequence (xorshift), ±1 N, on a ramp.
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let noisy_ramp = sampled(500, |t| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            55.0 + 10.0 * t + (state as f64 / u64::MAX as f64 - 0.5) * 2.0
        });
        assert_eq!(periodic_oscillation(&noisy_ramp, 0.002), None);
    }

    #[test]
    fn a_decaying_ring_is_found_but_its_sustained_size_is_the_smaller_halfs() {
        let ring = sampled(500, |t| {
            55.0 + 5.0 * (-6.0 * t).exp() * (std::f64::consts::TAU * 40.0 * t).sin()
        });
        let found = periodic_oscillation(&ring, 0.002).expect("periodic");
        assert!(found.sustained_peak_to_peak < 0.5 * found.peak_to_peak, "{found:?}");
    }
}
