//! The whole session's samples, compact and columnar.
//!
//! A full `Sample` is about 600 bytes; 30 minutes at 500 Hz would be half a gigabyte. The history
//! keeps the channels the CSV export and the plots use as `f32` columns (time stays `f64`), about
//! 200 bytes per sample, and a min/max pyramid (buckets of 32 and 1024 samples, with where each
//! extreme occurred) per column so a plot of the whole run draws a few thousand points, not a
//! million, with every extreme at its own time.
//!
//! It keeps the latest [`MAX_HISTORY_S`] (30 minutes, about 190 MB at 500 Hz) and then drops the
//! oldest samples, a minute's worth at a time ([`DROP_STEP_S`]), so a session of any length runs
//! in bounded memory. The export row says how much it holds and how much it dropped.

use std::collections::VecDeque;
use std::path::Path;

use crate::common::axes::Axes;
use crate::common::signals::Measurement;
use crate::common::signals::PlantTruth;
use crate::control::{Diagnostics, Mode};
use crate::eval::record::{AxisChannel, Event, axis_channels};
use crate::host::control_loop::Sample;

/// What the history can show: a per-axis channel of the CSV, Φ, or the pressing target.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    /// One of the CSV's per-axis channels.
    Axis(AxisChannel),
    /// Φ: one column for all axes (the `axis` argument is ignored).
    Phi,
    /// The unified law's force target in the sign of F̂_en (on Z, the platform below the tool:
    /// the pressing force, positive): `F̂_en − F_ta = −[(1 − Φ) K_h F_h + Φ F_d]` (eq. 9), i.e.
    /// −K_h F_h in AgM and −F_d in AutM. Derived from the sample's own F_ta and F̂_en, so it is
    /// what the controller used (the K_h of that instant); not a CSV column.
    PressingTarget,
}

const CHANNELS: usize = crate::eval::record::AXIS_COLUMNS.len();

/// The history kept: the latest 30 minutes.
pub const MAX_HISTORY_S: f64 = 1800.0;
/// How far the history may grow past [`MAX_HISTORY_S`] before the oldest samples are dropped
/// (dropping in steps, not every sample, keeps the cost of a drop rare and small).
pub const DROP_STEP_S: f64 = 60.0;

/// Bucket sizes of the stored decimation levels. Finer buckets are computed from the raw values
/// when drawn (a window that needs them holds at most `32 × max_points / 2` samples).
const LEVEL_SIZES: [usize; 2] = [32, 1024];

/// The extremes of a run of samples and where they occurred, so a drawn bucket puts its min and
/// its max at their own times, in the order they happened.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Extremes {
    lo: f32,
    lo_at: u32,
    hi: f32,
    hi_at: u32,
}

impl Extremes {
    const EMPTY: Self = Self {
        lo: f32::INFINITY,
        lo_at: 0,
        hi: f32::NEG_INFINITY,
        hi_at: 0,
    };

    fn is_empty(&self) -> bool {
        self.lo > self.hi
    }

    /// Adds one sample. NaN (a channel without data) never wins a comparison, so it stays out.
    fn add(&mut self, index: usize, value: f32) {
        if value < self.lo {
            self.lo = value;
            self.lo_at = index as u32;
        }
        if value > self.hi {
            self.hi = value;
            self.hi_at = index as u32;
        }
    }

    /// Adds a later run. Ties keep the earlier sample.
    fn merge(&mut self, later: &Self) {
        if later.lo < self.lo {
            self.lo = later.lo;
            self.lo_at = later.lo_at;
        }
        if later.hi > self.hi {
            self.hi = later.hi;
            self.hi_at = later.hi_at;
        }
    }
}

/// One column and its min/max pyramid.
#[derive(Default)]
struct Column {
    values: VecDeque<f32>,
    levels: [VecDeque<Extremes>; 2],
}

impl Column {
    fn push(&mut self, value: f32) {
        let index = self.values.len();
        self.values.push_back(value);
        for (level, &size) in self.levels.iter_mut().zip(&LEVEL_SIZES) {
            if index.is_multiple_of(size) {
                level.push_back(Extremes::EMPTY);
            }
            if let Some(bucket) = level.back_mut() {
                bucket.add(index, value);
            }
        }
    }

    /// Drops the oldest `n` samples, `n` a multiple of every bucket size (so the buckets stay
    /// aligned); the kept extremes' indices move down by `n`.
    fn drop_oldest(&mut self, n: usize) {
        debug_assert!(LEVEL_SIZES.iter().all(|&size| n.is_multiple_of(size)));
        self.values.drain(..n.min(self.values.len()));
        for (level, &size) in self.levels.iter_mut().zip(&LEVEL_SIZES) {
            level.drain(..(n / size).min(level.len()));
            for bucket in level.iter_mut().filter(|b| !b.is_empty()) {
                bucket.lo_at -= n as u32;
                bucket.hi_at -= n as u32;
            }
        }
    }

    /// The extremes of the samples `start..end`: whole stored buckets where they fit, raw
    /// values at the ragged ends.
    fn extremes(&self, start: usize, end: usize) -> Extremes {
        let mut out = Extremes::EMPTY;
        let mut i = start;
        while i < end {
            let stored = (0..LEVEL_SIZES.len())
                .rev()
                .find(|&l| i.is_multiple_of(LEVEL_SIZES[l]) && i + LEVEL_SIZES[l] <= end);
            match stored {
                Some(l) => {
                    out.merge(&self.levels[l][i / LEVEL_SIZES[l]]);
                    i += LEVEL_SIZES[l];
                }
                None => {
                    out.add(i, self.values[i]);
                    i += 1;
                }
            }
        }
        out
    }
}

/// A sampled channel: time and values, decimated to at most about `max_points` points, split
/// into segments where the channel has no data (a fault stop) or the samples stop (a link that
/// delivered none), so a plot draws a gap there instead of a line across it.
pub struct Series {
    pub segments: Vec<Vec<[f64; 2]>>,
}

impl Series {
    #[cfg(test)]
    pub fn points(&self) -> impl Iterator<Item = &[f64; 2]> + '_ {
        self.segments.iter().flatten()
    }
}

/// A longer pause between two samples than this splits a line.
const GAP_S: f64 = 0.05;

/// What a sample of a fault stop shows. In a fault stop the controller holds and its own terms
/// are zeros (the safe state's), which would draw x_m, x_d, Φ, B̂_d dropping to 0. Instead, the
/// controller's channels have no data (NaN: a gap in the plots), and position, velocity and F_h
/// are the measured ones (x = J q, the raw F/T reading), so the robot is still seen.
pub fn for_display(sample: &Sample, transmission_m_per_rad: &Axes) -> Sample {
    let c = &sample.controller;
    // B̂_d ≥ B_min > 0 whenever the controller ran; the sample that tripped keeps its diagnostics.
    let holding = sample.fault.is_some() && c.damping_ns_per_m == Axes::zeros();
    if !holding {
        return *sample;
    }
    let nan = Axes::repeat(f64::NAN);
    let m = &sample.measurement;
    Sample {
        controller: Diagnostics {
            phi: f64::NAN,
            target_mode: c.target_mode,
            switched: false,
            position_m: m.joint_position_rad.component_mul(transmission_m_per_rad),
            velocity_m_per_s: m.joint_velocity_rad_per_s.component_mul(transmission_m_per_rad),
            human_force_n: m.human_force_n,
            external_force_n: nan,
            environment_force_n: nan,
            desired_position_m: nan,
            desired_force_n: nan,
            damping_ns_per_m: nan,
            target_force_n: nan,
            command_position_m: nan,
            command_velocity_m_per_s: nan,
            torque_nm: nan,
            adaptive_parameters: [[f64::NAN; 2]; 3],
            payload_estimate_kg: c.payload_estimate_kg,
            payload_tare_under_way: c.payload_tare_under_way,
            payload_tare_progress: c.payload_tare_progress,
            payload_tare_failure: c.payload_tare_failure,
            command_speed_cap_m_per_s: f64::NAN,
            port_energy_j: f64::NAN,
            environment_port_energy_j: f64::NAN,
            actuator_port_energy_j: f64::NAN,
            passivity_feedback_kept: nan,
            drive_energy_j: nan,
        },
        ..*sample
    }
}

/// What the hand views read that the CSV does not carry: the plant's true hand force (not the
/// controller's filtered F_h), whether the tool touches the platform, and the joint speeds the
/// speed gauge reads. Without them a paused or scrubbed view would show "hand 0.0 N (no
/// contact)" and a still robot.
#[derive(Default)]
struct Readouts {
    true_hand_force_n: [VecDeque<f32>; 3],
    in_contact: VecDeque<bool>,
    joint_velocity_rad_per_s: [VecDeque<f32>; 3],
}

impl Readouts {
    fn push(&mut self, sample: &Sample) {
        let truth = sample.truth.as_ref();
        for axis in 0..3 {
            let hand = truth.map_or(f32::NAN, |t| t.human_force_n[axis] as f32);
            self.true_hand_force_n[axis].push_back(hand);
            let speed = sample.measurement.joint_velocity_rad_per_s[axis] as f32;
            self.joint_velocity_rad_per_s[axis].push_back(speed);
        }
        self.in_contact.push_back(truth.is_some_and(|t| t.in_contact));
    }

    fn drop_oldest(&mut self, n: usize) {
        self.in_contact.drain(..n);
        for column in self
            .true_hand_force_n
            .iter_mut()
            .chain(&mut self.joint_velocity_rad_per_s)
        {
            column.drain(..n);
        }
    }

    fn true_hand_force_n(&self, index: usize) -> Axes {
        Axes::from_fn(|axis, _| self.true_hand_force_n[axis][index] as f64)
    }

    fn joint_velocity_rad_per_s(&self, index: usize) -> Axes {
        Axes::from_fn(|axis, _| self.joint_velocity_rad_per_s[axis][index] as f64)
    }
}

#[derive(Default)]
pub struct History {
    time_s: VecDeque<f64>,
    phi: Column,
    autonomous: VecDeque<bool>,
    axes: Vec<[Column; CHANNELS]>,
    /// [`Channel::PressingTarget`] per axis.
    pressing_target: [Column; 3],
    readouts: Readouts,
    /// Sample index and target mode of every switch still in the history.
    pub switches: Vec<(usize, Mode)>,
    /// Whether the samples carry ground truth (a simulation).
    pub has_truth: bool,
    /// Samples dropped from the front ([`MAX_HISTORY_S`]), and the time they spanned.
    dropped: usize,
    dropped_s: f64,
}

impl History {
    pub fn new() -> Self {
        Self {
            axes: (0..3).map(|_| Default::default()).collect(),
            ..Default::default()
        }
    }

    pub fn len(&self) -> usize {
        self.time_s.len()
    }

    #[allow(dead_code)]
    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }

    pub fn duration_s(&self) -> f64 {
        match (self.time_s.front(), self.time_s.back()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    pub fn first_time_s(&self) -> Option<f64> {
        self.time_s.front().copied()
    }

    pub fn last_time_s(&self) -> Option<f64> {
        self.time_s.back().copied()
    }

    /// Samples dropped so far to keep the history at [`MAX_HISTORY_S`], and the time they spanned.
    pub fn dropped(&self) -> (usize, f64) {
        (self.dropped, self.dropped_s)
    }

    pub fn push(&mut self, sample: &Sample) {
        let c = &sample.controller;
        let truth = sample.truth.as_ref();
        self.has_truth |= truth.is_some();
        if c.switched {
            self.switches.push((self.time_s.len(), c.target_mode));
        }
        self.time_s.push_back(sample.time_s);
        self.phi.push(c.phi as f32);
        self.autonomous.push_back(c.target_mode == Mode::Autonomous);
        self.readouts.push(sample);
        for (axis, columns) in self.axes.iter_mut().enumerate() {
            let values = axis_channels(sample, axis).map(|v| v.map_or(f32::NAN, |v| v as f32));
            for (column, value) in columns.iter_mut().zip(values) {
                column.push(value);
            }
            // NaN in a fault stop (both terms have no data).
            let target = c.environment_force_n[axis] - c.target_force_n[axis];
            self.pressing_target[axis].push(target as f32);
        }
        if self.duration_s() > MAX_HISTORY_S + DROP_STEP_S {
            self.drop_before(sample.time_s - MAX_HISTORY_S);
        }
    }

    /// Drops the samples older than `t_s`, rounded down to whole top-level buckets.
    fn drop_before(&mut self, t_s: f64) {
        let bucket = LEVEL_SIZES[LEVEL_SIZES.len() - 1];
        let n = self.time_s.partition_point(|&t| t < t_s) / bucket * bucket;
        if n == 0 {
            return;
        }
        // n < len: the history holds more than MAX_HISTORY_S after t_s.
        self.dropped_s += self.time_s[n] - self.time_s[0];
        self.dropped += n;
        self.time_s.drain(..n);
        self.autonomous.drain(..n);
        self.readouts.drop_oldest(n);
        self.phi.drop_oldest(n);
        for columns in &mut self.axes {
            for column in columns.iter_mut() {
                column.drop_oldest(n);
            }
        }
        for column in &mut self.pressing_target {
            column.drop_oldest(n);
        }
        self.switches.retain(|&(i, _)| i >= n);
        for (i, _) in &mut self.switches {
            *i -= n;
        }
    }

    /// Index range of the samples with `from_s <= t <= to_s`.
    pub fn index_range(&self, from_s: f64, to_s: f64) -> std::ops::Range<usize> {
        let start = self.time_s.partition_point(|&t| t < from_s);
        let end = self.time_s.partition_point(|&t| t <= to_s);
        start..end.max(start)
    }

    /// The sample at `index` rebuilt from the columns (the channels the export, the metrics and
    /// the hand views read; the raw measurement is not kept).
    pub fn sample(&self, index: usize) -> Sample {
        let axis_value =
            |channel: AxisChannel| Axes::from_fn(|axis, _| self.axes[axis][channel as usize].values[index] as f64);
        let true_position = axis_value(AxisChannel::TruePosition);
        let truth = (self.has_truth && true_position.x.is_finite()).then(|| PlantTruth {
            position_m: true_position,
            contact_force_n: axis_value(AxisChannel::TrueContactForce),
            human_force_n: self.readouts.true_hand_force_n(index),
            in_contact: self.readouts.in_contact[index],
            ..PlantTruth::default()
        });
        let mut adaptive = [[0.0; 2]; 3];
        for (axis, a) in adaptive.iter_mut().enumerate() {
            a[0] = self.axes[axis][AxisChannel::Adaptive1 as usize].values[index] as f64;
            a[1] = self.axes[axis][AxisChannel::Adaptive2 as usize].values[index] as f64;
        }
        Sample {
            time_s: self.time_s[index],
            truth,
            controller: Diagnostics {
                phi: self.phi.values[index] as f64,
                target_mode: if self.autonomous[index] {
                    Mode::Autonomous
                } else {
                    Mode::Augmentation
                },
                switched: self.switches.iter().any(|&(i, _)| i == index),
                position_m: axis_value(AxisChannel::Position),
                velocity_m_per_s: axis_value(AxisChannel::Velocity),
                human_force_n: axis_value(AxisChannel::HumanForce),
                environment_force_n: axis_value(AxisChannel::EnvironmentForceEstimate),
                desired_position_m: axis_value(AxisChannel::DesiredPosition),
                desired_force_n: axis_value(AxisChannel::DesiredForce),
                damping_ns_per_m: axis_value(AxisChannel::Damping),
                target_force_n: axis_value(AxisChannel::TargetForce),
                command_position_m: axis_value(AxisChannel::CommandPosition),
                command_velocity_m_per_s: axis_value(AxisChannel::CommandVelocity),
                torque_nm: axis_value(AxisChannel::Torque),
                adaptive_parameters: adaptive,
                ..Diagnostics::default()
            },
            measurement: Measurement {
                joint_velocity_rad_per_s: self.readouts.joint_velocity_rad_per_s(index),
                ..Measurement::default()
            },
            ..Sample::default()
        }
    }

    /// The samples of an index range, rebuilt (for the transition metrics).
    pub fn samples(&self, range: std::ops::Range<usize>) -> Vec<Sample> {
        range.map(|i| self.sample(i)).collect()
    }

    fn series_of(&self, column: &Column, from_s: f64, to_s: f64, max_points: usize, scale: f64) -> Series {
        let range = self.index_range(from_s, to_s);
        let count = range.len();
        let mut segments: Vec<Vec<[f64; 2]>> = Vec::new();
        let mut current: Vec<[f64; 2]> = Vec::new();
        let mut close = |current: &mut Vec<[f64; 2]>| {
            if !current.is_empty() {
                segments.push(std::mem::take(current));
            }
        };
        if count <= max_points {
            current.reserve(count);
            let mut previous_t = f64::NEG_INFINITY;
            for i in range {
                let v = column.values[i];
                let t = self.time_s[i];
                if !v.is_finite() || t - previous_t > GAP_S {
                    close(&mut current);
                }
                if v.is_finite() {
                    current.push([t, v as f64 * scale]);
                }
                previous_t = t;
            }
            close(&mut current);
            return Series { segments };
        }
        // The finest buckets that fit: `size` samples each, aligned to multiples of `size` in
        // the whole history so a scrolling window does not reshuffle them. Each bucket draws its
        // min and its max at their own times, in time order: a ramp stays a ramp. A bucket with
        // no data at all (every sample NaN) ends a segment, as does a pause in the samples.
        // One bucket less than the points allow: the window's ragged ends may add one.
        let size = count.div_ceil((max_points / 2).saturating_sub(1).max(1));
        let mut bucket_start = range.start;
        let mut previous_end: Option<usize> = None;
        current.reserve(2 * count.div_ceil(size) + 2);
        while bucket_start < range.end {
            let bucket_end = ((bucket_start / size + 1) * size).min(range.end);
            let e = column.extremes(bucket_start, bucket_end);
            let paused = previous_end.is_some_and(|p| self.time_s[bucket_start] - self.time_s[p - 1] > GAP_S);
            if e.is_empty() || paused {
                close(&mut current);
            }
            if !e.is_empty() {
                let (lo_at, hi_at) = (e.lo_at as usize, e.hi_at as usize);
                let lo = [self.time_s[lo_at], e.lo as f64 * scale];
                let hi = [self.time_s[hi_at], e.hi as f64 * scale];
                match lo_at.cmp(&hi_at) {
                    std::cmp::Ordering::Less => current.extend([lo, hi]),
                    std::cmp::Ordering::Greater => current.extend([hi, lo]),
                    std::cmp::Ordering::Equal => current.push(lo),
                }
            }
            previous_end = Some(bucket_end);
            bucket_start = bucket_end;
        }
        close(&mut current);
        Series { segments }
    }

    fn column(&self, channel: Channel, axis: usize) -> &Column {
        match channel {
            Channel::Phi => &self.phi,
            Channel::PressingTarget => &self.pressing_target[axis],
            Channel::Axis(channel) => &self.axes[axis][channel as usize],
        }
    }

    /// The sample nearest to `t_s`, if one lies within a pause's length ([`GAP_S`]) of it.
    pub fn nearest_index(&self, t_s: f64) -> Option<usize> {
        let after = self.time_s.partition_point(|&t| t < t_s);
        let candidates = [after.checked_sub(1), (after < self.len()).then_some(after)];
        candidates
            .into_iter()
            .flatten()
            .min_by(|&a, &b| (self.time_s[a] - t_s).abs().total_cmp(&(self.time_s[b] - t_s).abs()))
            .filter(|&i| (self.time_s[i] - t_s).abs() <= GAP_S)
    }

    /// One channel's value at sample `index` (NaN where it has no data).
    pub fn value(&self, channel: Channel, axis: usize, index: usize) -> f64 {
        self.column(channel, axis).values[index] as f64
    }

    /// A per-axis channel over a time window, scaled (e.g. m → mm).
    pub fn series(
        &self,
        channel: Channel,
        axis: usize,
        from_s: f64,
        to_s: f64,
        max_points: usize,
        scale: f64,
    ) -> Series {
        self.series_of(self.column(channel, axis), from_s, to_s, max_points, scale)
    }

    /// The smallest and largest value of a channel over `from_s..=to_s` (scaled), if it has
    /// data there: for fitting a plot's y range to part of what it shows.
    pub fn value_range(&self, channel: Channel, axis: usize, from_s: f64, to_s: f64, scale: f64) -> Option<(f64, f64)> {
        let range = self.index_range(from_s, to_s);
        let e = self.column(channel, axis).extremes(range.start, range.end);
        if e.is_empty() {
            return None;
        }
        let (a, b) = (e.lo as f64 * scale, e.hi as f64 * scale);
        Some((a.min(b), a.max(b)))
    }

    pub fn phi_series(&self, from_s: f64, to_s: f64, max_points: usize) -> Series {
        self.series_of(&self.phi, from_s, to_s, max_points, 1.0)
    }

    /// The sample within half a sample period of `t_s`, if there is one (the sample period
    /// taken from the two nearest samples).
    pub fn sample_at(&self, t_s: f64) -> Option<Sample> {
        let i = self.nearest_index(t_s)?;
        let neighbour = if i + 1 < self.len() { i + 1 } else { i.checked_sub(1)? };
        let half_period = (self.time_s[neighbour] - self.time_s[i]).abs() / 2.0;
        ((self.time_s[i] - t_s).abs() < half_period).then(|| self.sample(i))
    }

    /// Switch times with their target modes.
    pub fn switch_times(&self) -> impl Iterator<Item = (f64, Mode)> + '_ {
        self.switches.iter().map(|&(i, mode)| (self.time_s[i], mode))
    }

    /// Writes the samples with `from_s <= t < to_s` (all of them without a range) as CSV, in the
    /// library's format (units in the header), and the event log's entries in that range as
    /// `# event` lines (as `crate::eval::record::Record` writes them), atomically: a temporary file, then a rename.
    pub fn write_csv(&self, path: &Path, range_s: Option<(f64, f64)>, events: &[Event]) -> std::io::Result<usize> {
        self.write_csv_compared(path, range_s, events, &[])
    }

    /// [`write_csv`](Self::write_csv) with the columns of compared runs (their name and
    /// history) after this one's: each row carries every run's sample at its time, or empty
    /// fields where a run has none within half a sample (a fault stop, or a run that began
    /// later), so the comparison can be plotted again from the file.
    pub fn write_csv_compared(
        &self,
        path: &Path,
        range_s: Option<(f64, f64)>,
        events: &[Event],
        compared: &[(&str, &History)],
    ) -> std::io::Result<usize> {
        let in_range = |t: f64| !range_s.is_some_and(|(from, to)| t < from || t >= to);
        let names: Vec<&str> = compared.iter().map(|(name, _)| *name).collect();
        // The library's writer: atomic, keeps a replaced file's mode, refuses a device.
        let mut csv = crate::eval::record::CsvWriter::create_compared(path, &names)?;
        let mut twins: Vec<Option<Sample>> = vec![None; compared.len()];
        for i in (0..self.len()).filter(|&i| in_range(self.time_s[i])) {
            let t = self.time_s[i];
            for (slot, (_, history)) in twins.iter_mut().zip(compared) {
                *slot = history.sample_at(t);
            }
            csv.write_compared(&self.sample(i), &twins)?;
        }
        let kept: Vec<Event> = events.iter().filter(|e| in_range(e.time_s)).cloned().collect();
        csv.finish(&kept)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(i: usize) -> Sample {
        let mut s = Sample {
            time_s: i as f64 * 0.002,
            ..Sample::default()
        };
        s.controller.position_m.x = i as f64;
        s
    }

    #[test]
    fn a_long_window_is_decimated_with_its_extremes_kept() {
        let mut h = History::new();
        for i in 0..100_000 {
            h.push(&sample(i));
        }
        let s = h.series(Channel::Axis(AxisChannel::Position), 0, 0.0, 1e9, 4000, 1.0);
        assert!(s.points().count() <= 4000, "{}", s.points().count());
        let max = s.points().map(|p| p[1]).fold(f64::MIN, f64::max);
        assert_eq!(max, 99_999.0);
        let short = h.series(Channel::Axis(AxisChannel::Position), 0, 0.0, 1.0, 4000, 1.0);
        assert_eq!(short.points().count(), 501, "raw samples in a short window");
        assert_eq!(short.segments.len(), 1);
    }

    /// A history of one X-position channel from `values`, one sample per 2 ms.
    fn history_of(values: impl Iterator<Item = f64>) -> History {
        let mut h = History::new();
        for (i, v) in values.enumerate() {
            let mut s = sample(i);
            s.controller.position_m.x = v;
            h.push(&s);
        }
        h
    }

    /// A rough signal: a slow sine, a 0.2 s transition at 4 s and deterministic noise (an LCG).
    fn rough(i: usize) -> f64 {
        let t = i as f64 * 0.002;
        let noise = ((i as u64)
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407)
            >> 40) as f64
            / (1u64 << 24) as f64;
        (t * 0.7).sin() + ((t - 4.0) / 0.2).clamp(0.0, 1.0) * 5.0 + 0.3 * (noise - 0.5)
    }

    /// Range of the polyline of `points` over `from..=to` (vertices inside and the line's values
    /// at both ends).
    fn drawn_range(points: &[[f64; 2]], from: f64, to: f64) -> (f64, f64) {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for pair in points.windows(2) {
            let ([t0, v0], [t1, v1]) = (pair[0], pair[1]);
            if t1 < from || t0 > to {
                continue;
            }
            let at = |t: f64| v0 + (v1 - v0) * ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
            for v in [at(from.max(t0)), at(to.min(t1))] {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        for &[t, v] in points {
            if (from..=to).contains(&t) {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        (lo, hi)
    }

    #[test]
    fn the_drawn_envelope_holds_every_raw_sample_and_nothing_beyond_its_bucket() {
        const MAX: usize = 4000;
        let h = history_of((0..100_000).map(rough));
        // A 10 s window (5000 samples, the default) and the whole run (200 s).
        for (from, to) in [(0.0, 10.0), (1.0, 11.0), (0.0, 1e9)] {
            let series = h.series(Channel::Axis(AxisChannel::Position), 0, from, to, MAX, 1.0);
            let range = h.index_range(from, to);
            let count = range.len();
            // The finest buckets that fit the points: the test's bucket width.
            let size = count.div_ceil(MAX / 2 - 1);
            let w = size as f64 * 0.002;
            let drawn: Vec<[f64; 2]> = series.points().copied().collect();
            assert!(drawn.len() <= MAX, "{} points", drawn.len());
            assert!(
                drawn.len() >= MAX * 3 / 4,
                "the finest level that fits: {} of {MAX} points",
                drawn.len()
            );
            assert_eq!(series.segments.len(), 1);
            assert!(drawn.windows(2).all(|p| p[0][0] < p[1][0]), "drawn in time order");
            for i in range.clone() {
                let (t, v) = (h.time_s[i], h.axes[0][0].values[i] as f64);
                let (lo, hi) = drawn_range(&drawn, t - w, t + w);
                assert!(lo <= v && v <= hi, "raw sample {i} = {v} at {t} s outside {lo}..{hi}");
            }
            for &[t, v] in &drawn {
                let near = h.index_range(t - w, t + w);
                let raw = near.map(|i| h.axes[0][0].values[i] as f64);
                let (lo, hi) = raw.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
                assert!(lo <= v && v <= hi, "drawn {v} at {t} s outside the raw {lo}..{hi}");
            }
        }
        // The 0.2 s transition at 4 s in a 10 s window: drawn by its samples, not three buckets.
        let series = h.series(Channel::Axis(AxisChannel::Position), 0, 0.0, 10.0, MAX, 1.0);
        let in_transition = series.points().filter(|p| (4.0..=4.2).contains(&p[0])).count();
        assert!(in_transition >= 60, "{in_transition} points in the transition");
    }

    #[test]
    fn a_monotone_ramp_is_drawn_monotone() {
        for sign in [1.0, -1.0] {
            let h = history_of((0..100_000).map(|i| sign * i as f64));
            for (from, to) in [(0.0, 10.0), (3.0, 60.0), (0.0, 1e9)] {
                let series = h.series(Channel::Axis(AxisChannel::Position), 0, from, to, 4000, 1.0);
                let drawn: Vec<[f64; 2]> = series.points().copied().collect();
                assert!(drawn.len() > 2000, "decimated: {}", drawn.len());
                assert!(
                    drawn
                        .windows(2)
                        .all(|p| p[0][0] < p[1][0] && sign * (p[1][1] - p[0][1]) >= 0.0),
                    "a sawtooth in {from}..{to} s (sign {sign})"
                );
            }
        }
    }

    #[test]
    fn a_fault_stop_draws_a_gap_in_the_controller_channels_and_keeps_the_measured_position() {
        use crate::host::safety::{Fault, FaultReason};
        let transmission = Axes::repeat(0.02);
        let mut h = History::new();
        for i in 0..30 {
            let mut s = sample(i);
            s.controller.position_m = Axes::repeat(0.1);
            s.controller.command_position_m = Axes::repeat(0.1);
            s.controller.damping_ns_per_m = Axes::repeat(200.0);
            s.measurement.joint_position_rad = Axes::repeat(5.0);
            if (10..20).contains(&i) {
                // What the loop publishes in a fault stop: the safe state's zero diagnostics.
                s.controller = Diagnostics::default();
                s.fault = Some(Fault {
                    time_s: 0.02,
                    reason: FaultReason::EmergencyStop,
                });
            }
            h.push(&for_display(&s, &transmission));
        }
        let command = h.series(Channel::Axis(AxisChannel::CommandPosition), 0, 0.0, 1.0, 4000, 1.0);
        assert_eq!(command.segments.len(), 2, "x_m has a gap, it does not drop to 0");
        assert!(command.points().all(|p| (p[1] - 0.1).abs() < 1e-6));
        let position = h.series(Channel::Axis(AxisChannel::Position), 0, 0.0, 1.0, 4000, 1.0);
        assert_eq!(position.segments.len(), 1);
        assert!(
            position.points().all(|p| (p[1] - 0.1).abs() < 1e-6),
            "x = J q in the fault stop"
        );
        assert_eq!(h.phi_series(0.0, 1.0, 4000).segments.len(), 2);
    }

    #[test]
    fn samples_that_stop_arriving_split_the_line() {
        let mut h = History::new();
        for i in (0..10).chain(100..110) {
            h.push(&sample(i));
        }
        assert_eq!(
            h.series(Channel::Axis(AxisChannel::Position), 0, 0.0, 1.0, 4000, 1.0)
                .segments
                .len(),
            2
        );
    }

    #[test]
    fn the_history_keeps_the_latest_30_minutes_and_drops_the_oldest() {
        // 50 Hz for two hours: a top-level bucket is 20.48 s here (2.048 s at 500 Hz).
        let dt = 0.02;
        let mut h = History::new();
        let switch_at = |i: usize| i == 1000 || i == 300_000;
        let total = 360_000;
        for i in 0..total {
            let mut s = sample(i);
            s.time_s = i as f64 * dt;
            s.controller.switched = switch_at(i);
            s.controller.target_mode = Mode::Autonomous;
            h.push(&s);
            if i % 10_000 == 0 {
                assert!(
                    h.duration_s() <= MAX_HISTORY_S + DROP_STEP_S + 1024.0 * dt,
                    "{}",
                    h.duration_s()
                );
            }
        }
        let newest = (total - 1) as f64 * dt;
        assert_eq!(h.last_time_s(), Some(newest));
        assert!(
            h.duration_s() >= MAX_HISTORY_S,
            "at least 30 minutes kept: {}",
            h.duration_s()
        );
        let (dropped, dropped_s) = h.dropped();
        assert_eq!(
            dropped + h.len(),
            total,
            "every sample is either kept or counted as dropped"
        );
        assert!(
            (h.first_time_s().unwrap() - dropped_s).abs() < 1e-6,
            "the dropped time is the gap before the first kept"
        );
        let switches: Vec<f64> = h.switch_times().map(|(t, _)| t).collect();
        assert_eq!(switches, [300_000.0 * dt], "the early switch went with its samples");
        // The pyramid still points at the right samples: the whole kept run's extremes are the
        // first and the newest kept values (x = i rises).
        let s = h.series(Channel::Axis(AxisChannel::Position), 0, 0.0, 1e9, 4000, 1.0);
        let (lo, hi) = s
            .points()
            .fold((f64::MAX, f64::MIN), |(lo, hi), p| (lo.min(p[1]), hi.max(p[1])));
        assert_eq!((lo, hi), (dropped as f64, (total - 1) as f64));
        assert!(s.points().all(|p| p[0] >= h.first_time_s().unwrap() && p[0] <= newest));
    }

    #[test]
    fn a_sample_rebuilt_from_the_columns_keeps_the_exported_channels() {
        let mut h = History::new();
        let mut s = sample(3);
        s.controller.switched = true;
        s.controller.target_mode = Mode::Autonomous;
        s.controller.damping_ns_per_m = Axes::new(1.0, 2.0, 3.0);
        h.push(&s);
        let back = h.sample(0);
        assert_eq!(back.controller.damping_ns_per_m, s.controller.damping_ns_per_m);
        assert!(back.controller.switched);
        assert_eq!(back.truth, None);
    }

    #[test]
    fn a_rebuilt_sample_keeps_what_the_hand_views_read_the_hand_force_the_contact_and_the_speed() {
        let mut h = History::new();
        let mut s = sample(0);
        s.truth = Some(PlantTruth {
            position_m: Axes::new(0.1, 0.2, 0.05),
            human_force_n: Axes::new(1.5, -2.0, -18.25),
            contact_force_n: Axes::new(0.0, 0.0, 30.0),
            in_contact: true,
            ..PlantTruth::default()
        });
        s.measurement.joint_velocity_rad_per_s = Axes::new(0.5, 0.0, -1.25);
        h.push(&s);
        let back = h.sample(0);
        let truth = back.truth.expect("the truth is kept");
        assert_eq!(truth.human_force_n, Axes::new(1.5, -2.0, -18.25));
        assert_eq!(truth.contact_force_n, Axes::new(0.0, 0.0, 30.0));
        assert!(truth.in_contact);
        assert_eq!(back.measurement.joint_velocity_rad_per_s, Axes::new(0.5, 0.0, -1.25));
    }

    #[test]
    fn a_compared_csv_row_holds_each_runs_sample_at_its_time_and_empty_fields_where_a_run_has_none() {
        let main = history_of((0..10).map(|i| i as f64));
        // The twin's samples stop after 5 (a fault stop, say): its later rows are empty.
        let twin = history_of((0..5).map(|i| 100.0 + i as f64));
        let path = std::env::temp_dir().join(format!("handoff-history-compared-{}.csv", std::process::id()));
        let rows = main.write_csv_compared(&path, None, &[], &[("vac", &twin)]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::remove_file(&path).ok();
        assert_eq!(rows, 10);
        let mut reader = csv::Reader::from_reader(text.as_bytes());
        let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
        let main_x = header.iter().position(|h| h == "x_x [m]").unwrap();
        let twin_x = header.iter().position(|h| h == "vac:x_x [m]").unwrap();
        assert_eq!(header.len(), 1 + 2 * (2 + 3 * crate::eval::record::AXIS_COLUMNS.len()));
        let records: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
        assert_eq!(&records[3][main_x], "3");
        assert_eq!(&records[3][twin_x], "103");
        assert_eq!(&records[7][main_x], "7");
        assert_eq!(&records[7][twin_x], "", "no twin sample at 14 ms");
        assert_eq!(twin.sample_at(0.014).map(|s| s.time_s), None, "past its samples: none");
        assert_eq!(twin.sample_at(0.0081).map(|s| s.time_s), Some(0.008));
    }
}
