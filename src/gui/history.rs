//! The whole session's samples, compact and columnar.
//!
//! A full `Sample` is about 600 bytes; 30 minutes at 500 Hz would be half a gigabyte. The history
//! keeps the channels the CSV export and the plots use as `f32` columns (time stays `f64`), about
//! 190 bytes per sample, and a min/max pyramid (buckets of 32 and 1024 samples) per column so a
//! plot of the whole run draws a few thousand points, not a million.

use std::io::Write as _;
use std::path::Path;

use handoff::axes::Axes;
use handoff::control::{Diagnostics, Mode};
use handoff::control_loop::Sample;
use handoff::plant::PlantTruth;
use handoff::record::Record;

/// Per-axis channels, in the order of the CSV export's columns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    Position,
    TruePosition,
    Velocity,
    CommandPosition,
    CommandVelocity,
    DesiredPosition,
    HumanForce,
    EnvironmentForceEstimate,
    TrueContactForce,
    DesiredForce,
    Damping,
    TargetForce,
    Torque,
    Adaptive1,
    Adaptive2,
}

const CHANNELS: usize = 15;

/// Bucket sizes of the decimation levels.
const LEVEL_SIZES: [usize; 2] = [32, 1024];

/// One column and its min/max pyramid.
#[derive(Default)]
struct Column {
    values: Vec<f32>,
    levels: [Vec<[f32; 2]>; 2],
}

impl Column {
    fn push(&mut self, value: f32) {
        let index = self.values.len();
        self.values.push(value);
        for (level, &size) in self.levels.iter_mut().zip(&LEVEL_SIZES) {
            if index.is_multiple_of(size) {
                level.push([value, value]);
            } else if let Some(bucket) = level.last_mut() {
                // NaN (a channel without data) never wins a comparison, so it stays out.
                bucket[0] = bucket[0].min(value);
                bucket[1] = bucket[1].max(value);
            }
        }
    }
}

/// A sampled channel: time and values, decimated to at most about `max_points` points.
pub struct Series {
    pub points: Vec<[f64; 2]>,
}

#[derive(Default)]
pub struct History {
    time_s: Vec<f64>,
    phi: Column,
    autonomous: Vec<bool>,
    axes: Vec<[Column; CHANNELS]>,
    /// Sample index and target mode of every switch.
    pub switches: Vec<(usize, Mode)>,
    /// Whether the samples carry ground truth (a simulation).
    pub has_truth: bool,
}

fn truth_or_nan(truth: Option<&PlantTruth>, f: impl Fn(&PlantTruth) -> f64) -> f32 {
    truth.map_or(f32::NAN, |t| f(t) as f32)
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
        match (self.time_s.first(), self.time_s.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    pub fn last_time_s(&self) -> Option<f64> {
        self.time_s.last().copied()
    }

    pub fn push(&mut self, sample: &Sample) {
        let c = &sample.controller;
        let truth = sample.truth.as_ref();
        self.has_truth |= truth.is_some();
        if c.switched {
            self.switches.push((self.time_s.len(), c.target_mode));
        }
        self.time_s.push(sample.time_s);
        self.phi.push(c.phi as f32);
        self.autonomous.push(c.target_mode == Mode::Autonomous);
        for (axis, columns) in self.axes.iter_mut().enumerate() {
            let values = [
                c.position_m[axis] as f32,
                truth_or_nan(truth, |t| t.position_m[axis]),
                c.velocity_m_per_s[axis] as f32,
                c.command_position_m[axis] as f32,
                c.command_velocity_m_per_s[axis] as f32,
                c.desired_position_m[axis] as f32,
                c.human_force_n[axis] as f32,
                c.environment_force_n[axis] as f32,
                truth_or_nan(truth, |t| t.contact_force_n[axis]),
                c.desired_force_n[axis] as f32,
                c.damping_ns_per_m[axis] as f32,
                c.target_force_n[axis] as f32,
                c.torque_nm[axis] as f32,
                c.adaptive_parameters[axis][0] as f32,
                c.adaptive_parameters[axis][1] as f32,
            ];
            for (column, value) in columns.iter_mut().zip(values) {
                column.push(value);
            }
        }
    }

    /// Index range of the samples with `from_s <= t <= to_s`.
    pub fn index_range(&self, from_s: f64, to_s: f64) -> std::ops::Range<usize> {
        let start = self.time_s.partition_point(|&t| t < from_s);
        let end = self.time_s.partition_point(|&t| t <= to_s);
        start..end.max(start)
    }

    /// The sample at `index` rebuilt from the columns (the channels the export and the metrics
    /// read; the raw measurement is not kept).
    pub fn sample(&self, index: usize) -> Sample {
        let axis_value =
            |channel: Channel| Axes::from_fn(|axis, _| self.axes[axis][channel as usize].values[index] as f64);
        let true_position = axis_value(Channel::TruePosition);
        let truth = (self.has_truth && true_position.x.is_finite()).then(|| PlantTruth {
            position_m: true_position,
            contact_force_n: axis_value(Channel::TrueContactForce),
            ..PlantTruth::default()
        });
        let mut adaptive = [[0.0; 2]; 3];
        for (axis, a) in adaptive.iter_mut().enumerate() {
            a[0] = self.axes[axis][Channel::Adaptive1 as usize].values[index] as f64;
            a[1] = self.axes[axis][Channel::Adaptive2 as usize].values[index] as f64;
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
                position_m: axis_value(Channel::Position),
                velocity_m_per_s: axis_value(Channel::Velocity),
                human_force_n: axis_value(Channel::HumanForce),
                environment_force_n: axis_value(Channel::EnvironmentForceEstimate),
                desired_position_m: axis_value(Channel::DesiredPosition),
                desired_force_n: axis_value(Channel::DesiredForce),
                damping_ns_per_m: axis_value(Channel::Damping),
                target_force_n: axis_value(Channel::TargetForce),
                command_position_m: axis_value(Channel::CommandPosition),
                command_velocity_m_per_s: axis_value(Channel::CommandVelocity),
                torque_nm: axis_value(Channel::Torque),
                adaptive_parameters: adaptive,
                ..Diagnostics::default()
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
        let mut points = Vec::new();
        if count <= max_points {
            points.reserve(count);
            for i in range {
                let v = column.values[i];
                if v.is_finite() {
                    points.push([self.time_s[i], v as f64 * scale]);
                }
            }
            return Series { points };
        }
        // The finest level that fits; each bucket gives its min and its max.
        let level = LEVEL_SIZES
            .iter()
            .position(|&size| count / size * 2 <= max_points)
            .unwrap_or(LEVEL_SIZES.len() - 1);
        let size = LEVEL_SIZES[level];
        let buckets = &column.levels[level];
        let first = range.start / size;
        let last = (range.end - 1) / size;
        points.reserve((last - first + 1) * 2);
        let last = last.min(buckets.len() - 1);
        for (bucket, &[lo, hi]) in buckets.iter().enumerate().take(last + 1).skip(first) {
            if !(lo.is_finite() && hi.is_finite()) {
                continue;
            }
            let start = bucket * size;
            let end = ((bucket + 1) * size).min(self.time_s.len()) - 1;
            points.push([self.time_s[start], lo as f64 * scale]);
            points.push([self.time_s[(start + end) / 2], hi as f64 * scale]);
        }
        Series { points }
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
        self.series_of(&self.axes[axis][channel as usize], from_s, to_s, max_points, scale)
    }

    pub fn phi_series(&self, from_s: f64, to_s: f64, max_points: usize) -> Series {
        self.series_of(&self.phi, from_s, to_s, max_points, 1.0)
    }

    /// Switch times with their target modes.
    pub fn switch_times(&self) -> impl Iterator<Item = (f64, Mode)> + '_ {
        self.switches.iter().map(|&(i, mode)| (self.time_s[i], mode))
    }

    /// Writes the samples with `from_s <= t < to_s` (all of them without a range) as CSV, in the
    /// library's format (units in the header), atomically: a temporary file, then a rename.
    pub fn write_csv(&self, path: &Path, range_s: Option<(f64, f64)>) -> std::io::Result<usize> {
        let folder = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let file = tempfile::NamedTempFile::new_in(folder)?;
        let mut out = std::io::BufWriter::new(file);
        writeln!(out, "{}", Record::csv_header())?;
        let mut row = String::new();
        let mut rows = 0;
        for i in 0..self.len() {
            let t = self.time_s[i];
            if range_s.is_some_and(|(from, to)| t < from || t >= to) {
                continue;
            }
            row.clear();
            Record::csv_row(&self.sample(i), &mut row);
            out.write_all(row.as_bytes())?;
            rows += 1;
        }
        for (t, mode) in self.switch_times() {
            writeln!(out, "# event {t:.3} s: switch to {}", mode.short_name())?;
        }
        let file = out.into_inner().map_err(|e| e.into_error())?;
        file.as_file().sync_all()?;
        file.persist(path).map_err(|e| e.error)?;
        Ok(rows)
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
        let s = h.series(Channel::Position, 0, 0.0, 1e9, 4000, 1.0);
        assert!(s.points.len() <= 4000, "{}", s.points.len());
        let max = s.points.iter().map(|p| p[1]).fold(f64::MIN, f64::max);
        assert_eq!(max, 99_999.0);
        let short = h.series(Channel::Position, 0, 0.0, 1.0, 4000, 1.0);
        assert_eq!(short.points.len(), 501, "raw samples in a short window");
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
}
