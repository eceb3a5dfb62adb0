//! The whole-run history and its CSV export.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use crate::axes::AXIS_NAMES;
use crate::control_loop::{EventLog, LoopEvent, Sample};
use crate::files::AtomicFile;

/// A timestamped entry of the event log (mode changes, faults, resets).
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    pub time_s: f64,
    pub text: String,
}

impl From<&LoopEvent> for Event {
    /// The entry as the CSV writes it (allocates; not for the real-time path).
    fn from(event: &LoopEvent) -> Self {
        Event {
            time_s: event.time_s,
            text: event.kind.to_string(),
        }
    }
}

impl Event {
    /// The kept entries of a loop's event log, for the CSV export.
    pub fn all_of(log: &EventLog) -> Vec<Event> {
        log.iter().map(Event::from).collect()
    }
}

/// Every sample of a run, and its event log.
#[derive(Clone, Debug, Default)]
pub struct Record {
    pub samples: Vec<Sample>,
    pub events: Vec<Event>,
}

/// The per-axis channels of a sample, in the order of [`AXIS_COLUMNS`]: what the CSV writes and
/// the GUI's history keeps. Truths a real machine does not report are `None`.
pub fn axis_channels(sample: &Sample, axis: usize) -> [Option<f64>; AXIS_COLUMNS.len()] {
    let c = &sample.controller;
    let truth = sample.truth.as_ref();
    [
        Some(c.position_m[axis]),
        truth.map(|t| t.position_m[axis]),
        Some(c.velocity_m_per_s[axis]),
        Some(c.command_position_m[axis]),
        Some(c.command_velocity_m_per_s[axis]),
        Some(c.desired_position_m[axis]),
        Some(c.human_force_n[axis]),
        Some(c.environment_force_n[axis]),
        truth.map(|t| t.contact_force_n[axis]),
        Some(c.desired_force_n[axis]),
        Some(c.damping_ns_per_m[axis]),
        Some(c.target_force_n[axis]),
        Some(c.torque_nm[axis]),
        Some(c.adaptive_parameters[axis][0]),
        Some(c.adaptive_parameters[axis][1]),
        Some(sample.measurement.human_force_n[axis]),
        Some(sample.measurement.joint_torque_nm[axis]),
    ]
}

/// Per-axis columns of the CSV: (name, unit).
/// `F_h_raw` is the F/T reading as the machine reported it (before the controller's filter and
/// saturation, which `F_h` has been through) and `tau_meas` the torque the drives report having
/// applied; with `x` and `tau` they are what `handoff identify` replays (docs/identify.md).
pub const AXIS_COLUMNS: [(&str, &str); 17] = [
    ("x", "m"),
    ("x_true", "m"),
    ("xdot", "m/s"),
    ("x_m", "m"),
    ("xdot_m", "m/s"),
    ("x_d", "m"),
    ("F_h", "N"),
    ("F_en_hat", "N"),
    ("F_en_true", "N"),
    ("F_d", "N"),
    ("B_d", "N*s/m"),
    ("F_ta", "N"),
    ("tau", "N*m"),
    ("a_hat_1", "joint"),
    ("a_hat_2", "joint"),
    ("F_h_raw", "N"),
    ("tau_meas", "N*m"),
];

impl Record {
    pub fn with_capacity(samples: usize) -> Self {
        Self {
            samples: Vec::with_capacity(samples),
            events: Vec::new(),
        }
    }

    /// The CSV header: `time [s],mode,phi [-],x_x [m],...`.
    pub fn csv_header() -> String {
        let mut header = String::from("time [s],mode,phi [-]");
        for axis in AXIS_NAMES {
            for (name, unit) in AXIS_COLUMNS {
                let _ = write!(header, ",{name}_{axis} [{unit}]");
            }
        }
        header
    }

    /// One CSV row. Unknown truths (a real machine) are written as empty fields.
    pub fn csv_row(sample: &Sample, out: &mut String) {
        let c = &sample.controller;
        let _ = write!(out, "{},{},{}", sample.time_s, c.target_mode.short_name(), c.phi);
        for axis in 0..3 {
            for value in axis_channels(sample, axis) {
                match value {
                    Some(v) => {
                        let _ = write!(out, ",{v}");
                    }
                    None => out.push(','),
                }
            }
        }
        out.push('\n');
    }

    /// The samples with `from_s <= time < to_s` (all of them for `None`) as CSV text, followed
    /// by the event log as comment lines.
    pub fn to_csv(&self, range_s: Option<(f64, f64)>) -> String {
        let mut text = Self::csv_header();
        text.push('\n');
        for sample in &self.samples {
            if range_s.is_none_or(|(from, to)| sample.time_s >= from && sample.time_s < to) {
                Self::csv_row(sample, &mut text);
            }
        }
        for event in &self.events {
            let _ = writeln!(text, "# event {:.3} s: {}", event.time_s, event.text);
        }
        text
    }

    /// Writes the CSV atomically, streamed row by row (see [`CsvWriter`]).
    pub fn write_csv(&self, path: &Path, range_s: Option<(f64, f64)>) -> std::io::Result<()> {
        let in_range = |time_s: f64| range_s.is_none_or(|(from, to)| time_s >= from && time_s < to);
        let mut csv = CsvWriter::create(path)?;
        for sample in self.samples.iter().filter(|s| in_range(s.time_s)) {
            csv.write_sample(sample)?;
        }
        csv.finish(&self.events)?;
        Ok(())
    }

    /// Times at which the operator's switch changed the requested mode, with the new mode.
    pub fn switches(&self) -> Vec<(usize, crate::control::Mode)> {
        self.samples
            .iter()
            .enumerate()
            .filter(|(_, s)| s.controller.switched)
            .map(|(i, s)| (i, s.controller.target_mode))
            .collect()
    }
}

/// A CSV trace written as the run produces it: the header when created, one row per sample, the
/// event log when finished. Memory does not grow with the run. The file appears complete or not
/// at all: it is written to a temporary file next to the target and renamed on [`finish`]
/// (see [`AtomicFile`]); a replaced file keeps its mode.
///
/// [`finish`]: CsvWriter::finish
pub struct CsvWriter {
    file: AtomicFile,
    row: String,
    rows: usize,
}

impl CsvWriter {
    /// Starts the trace at `path` and writes its header.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let mut file = AtomicFile::create(path)?;
        writeln!(file, "{}", Record::csv_header())?;
        Ok(Self {
            file,
            row: String::new(),
            rows: 0,
        })
    }

    /// Appends one sample's row.
    pub fn write_sample(&mut self, sample: &Sample) -> std::io::Result<()> {
        self.row.clear();
        Record::csv_row(sample, &mut self.row);
        self.file.write_all(self.row.as_bytes())?;
        self.rows += 1;
        Ok(())
    }

    /// Appends the event log as `# event` lines and renames the file into place; returns the
    /// number of sample rows.
    pub fn finish(mut self, events: &[Event]) -> std::io::Result<usize> {
        for event in events {
            writeln!(self.file, "# event {:.3} s: {}", event.time_s, event.text)?;
        }
        self.file.commit()?;
        Ok(self.rows)
    }
}
