//! The whole-run history and its CSV export.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use crate::common::axes::AXIS_NAMES;
use crate::common::files::AtomicFile;
use crate::host::control_loop::{EventLog, LoopEvent, Sample};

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

/// The per-axis channels of a sample: what the CSV writes (in this order, as [`AXIS_COLUMNS`])
/// and the GUI's history keeps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AxisChannel {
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
    /// The F/T reading as the machine reported it, before the controller's filter and
    /// saturation (which `HumanForce` has been through).
    RawHumanForce,
    /// The torque the drives report having applied.
    MeasuredTorque,
}

impl AxisChannel {
    /// Every channel, in declaration (and column) order: `ALL[c as usize] == c`.
    pub const ALL: [AxisChannel; 17] = [
        AxisChannel::Position,
        AxisChannel::TruePosition,
        AxisChannel::Velocity,
        AxisChannel::CommandPosition,
        AxisChannel::CommandVelocity,
        AxisChannel::DesiredPosition,
        AxisChannel::HumanForce,
        AxisChannel::EnvironmentForceEstimate,
        AxisChannel::TrueContactForce,
        AxisChannel::DesiredForce,
        AxisChannel::Damping,
        AxisChannel::TargetForce,
        AxisChannel::Torque,
        AxisChannel::Adaptive1,
        AxisChannel::Adaptive2,
        AxisChannel::RawHumanForce,
        AxisChannel::MeasuredTorque,
    ];

    /// The CSV column's name (suffixed `_x`, `_y`, `_z`) and unit.
    pub const fn column(self) -> (&'static str, &'static str) {
        match self {
            AxisChannel::Position => ("x", "m"),
            AxisChannel::TruePosition => ("x_true", "m"),
            AxisChannel::Velocity => ("xdot", "m/s"),
            AxisChannel::CommandPosition => ("x_m", "m"),
            AxisChannel::CommandVelocity => ("xdot_m", "m/s"),
            AxisChannel::DesiredPosition => ("x_d", "m"),
            AxisChannel::HumanForce => ("F_h", "N"),
            AxisChannel::EnvironmentForceEstimate => ("F_en_hat", "N"),
            AxisChannel::TrueContactForce => ("F_en_true", "N"),
            AxisChannel::DesiredForce => ("F_d", "N"),
            AxisChannel::Damping => ("B_d", "N*s/m"),
            AxisChannel::TargetForce => ("F_ta", "N"),
            AxisChannel::Torque => ("tau", "N*m"),
            AxisChannel::Adaptive1 => ("a_hat_1", "joint"),
            AxisChannel::Adaptive2 => ("a_hat_2", "joint"),
            AxisChannel::RawHumanForce => ("F_h_raw", "N"),
            AxisChannel::MeasuredTorque => ("tau_meas", "N*m"),
        }
    }

    /// This channel of `sample` on `axis`; `None` for a truth a real machine does not report.
    pub fn of(self, sample: &Sample, axis: usize) -> Option<f64> {
        let c = &sample.controller;
        let truth = sample.truth.as_ref();
        match self {
            AxisChannel::Position => Some(c.position_m[axis]),
            AxisChannel::TruePosition => truth.map(|t| t.position_m[axis]),
            AxisChannel::Velocity => Some(c.velocity_m_per_s[axis]),
            AxisChannel::CommandPosition => Some(c.command_position_m[axis]),
            AxisChannel::CommandVelocity => Some(c.command_velocity_m_per_s[axis]),
            AxisChannel::DesiredPosition => Some(c.desired_position_m[axis]),
            AxisChannel::HumanForce => Some(c.human_force_n[axis]),
            AxisChannel::EnvironmentForceEstimate => Some(c.environment_force_n[axis]),
            AxisChannel::TrueContactForce => truth.map(|t| t.contact_force_n[axis]),
            AxisChannel::DesiredForce => Some(c.desired_force_n[axis]),
            AxisChannel::Damping => Some(c.damping_ns_per_m[axis]),
            AxisChannel::TargetForce => Some(c.target_force_n[axis]),
            AxisChannel::Torque => Some(c.torque_nm[axis]),
            AxisChannel::Adaptive1 => Some(c.adaptive_parameters[axis][0]),
            AxisChannel::Adaptive2 => Some(c.adaptive_parameters[axis][1]),
            AxisChannel::RawHumanForce => Some(sample.measurement.human_force_n[axis]),
            AxisChannel::MeasuredTorque => Some(sample.measurement.joint_torque_nm[axis]),
        }
    }
}

// `ALL` lists every channel at its own index, so an index into a row of channels is the channel.
const _: () = {
    let mut i = 0;
    while i < AxisChannel::ALL.len() {
        assert!(AxisChannel::ALL[i] as usize == i);
        i += 1;
    }
};

/// The per-axis channels of a sample, in the order of [`AXIS_COLUMNS`]. Truths a real machine
/// does not report are `None`.
pub fn axis_channels(sample: &Sample, axis: usize) -> [Option<f64>; AXIS_COLUMNS.len()] {
    AxisChannel::ALL.map(|channel| channel.of(sample, axis))
}

/// Per-axis columns of the CSV: (name, unit), one per [`AxisChannel`]. With `x` and `tau`,
/// `F_h_raw` and `tau_meas` are what `handoff identify` replays (docs/identify.md).
pub const AXIS_COLUMNS: [(&str, &str); 17] = {
    let mut columns = [("", ""); 17];
    let mut i = 0;
    while i < columns.len() {
        columns[i] = AxisChannel::ALL[i].column();
        i += 1;
    }
    columns
};

impl Record {
    pub fn with_capacity(samples: usize) -> Self {
        Self {
            samples: Vec::with_capacity(samples),
            events: Vec::new(),
        }
    }

    /// The CSV header's fields: `time [s]`, `mode`, `phi [-]`, `x_x [m]`, ...
    pub fn csv_header_fields() -> Vec<String> {
        Self::csv_header_fields_compared(&[])
    }

    /// The header's fields with a compared run's columns after the main run's, for each of
    /// `compared` (its name, e.g. `vac`): `vac:mode`, `vac:phi [-]`, `vac:x_x [m]`, ... (the
    /// rows share the time column).
    pub fn csv_header_fields_compared(compared: &[&str]) -> Vec<String> {
        let mut fields = vec!["time [s]".to_string()];
        for prefix in std::iter::once(String::new()).chain(compared.iter().map(|name| format!("{name}:"))) {
            fields.push(format!("{prefix}mode"));
            fields.push(format!("{prefix}phi [-]"));
            for axis in AXIS_NAMES {
                for (name, unit) in AXIS_COLUMNS {
                    fields.push(format!("{prefix}{name}_{axis} [{unit}]"));
                }
            }
        }
        fields
    }

    /// The CSV header line: `time [s],mode,phi [-],x_x [m],...`.
    pub fn csv_header() -> String {
        let mut csv = csv::Writer::from_writer(Vec::new());
        csv.write_record(Self::csv_header_fields()).expect("writing to memory");
        let bytes = csv.into_inner().expect("writing to memory");
        String::from_utf8(bytes)
            .expect("the header is UTF-8")
            .trim_end()
            .to_string()
    }

    /// The samples with `from_s <= time < to_s` (all of them for `None`) as CSV text, followed
    /// by the event log as comment lines.
    pub fn to_csv(&self, range_s: Option<(f64, f64)>) -> String {
        let mut csv = CsvRows::new(Vec::new(), &[]).expect("writing to memory");
        for sample in &self.samples {
            if range_s.is_none_or(|(from, to)| sample.time_s >= from && sample.time_s < to) {
                csv.write_sample(sample, &[]).expect("writing to memory");
            }
        }
        let mut bytes = csv.into_inner().expect("writing to memory");
        for event in &self.events {
            let _ = writeln!(bytes, "# event {:.3} s: {}", event.time_s, event.text);
        }
        String::from_utf8(bytes).expect("the CSV is UTF-8")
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

/// The header and sample rows of a trace through the `csv` crate (a field is quoted when it
/// needs to be), one number formatted at a time into a reused buffer.
struct CsvRows<W: std::io::Write> {
    csv: csv::Writer<W>,
    field: String,
}

impl<W: std::io::Write> CsvRows<W> {
    /// Starts the rows on `out` with the header, and the columns of each `compared` run.
    fn new(out: W, compared: &[&str]) -> csv::Result<Self> {
        let mut csv = csv::Writer::from_writer(out);
        csv.write_record(Record::csv_header_fields_compared(compared))?;
        Ok(Self {
            csv,
            field: String::new(),
        })
    }

    /// One sample's row, then each compared run's sample at that time (empty fields where it
    /// has none). Unknown truths (a real machine) are written as empty fields.
    fn write_sample(&mut self, sample: &Sample, compared: &[Option<Sample>]) -> csv::Result<()> {
        self.number(sample.time_s)?;
        self.sample_fields(Some(sample))?;
        for twin in compared {
            self.sample_fields(twin.as_ref())?;
        }
        self.csv.write_record(None::<&[u8]>)
    }

    /// A sample's fields after the time: mode, Φ and the per-axis channels.
    fn sample_fields(&mut self, sample: Option<&Sample>) -> csv::Result<()> {
        let Some(sample) = sample else {
            for _ in 0..2 + 3 * AXIS_COLUMNS.len() {
                self.csv.write_field("")?;
            }
            return Ok(());
        };
        let c = &sample.controller;
        self.csv.write_field(c.target_mode.short_name())?;
        self.number(c.phi)?;
        for axis in 0..3 {
            for value in axis_channels(sample, axis) {
                match value {
                    Some(v) => self.number(v)?,
                    None => self.csv.write_field("")?,
                }
            }
        }
        Ok(())
    }

    fn number(&mut self, value: f64) -> csv::Result<()> {
        self.field.clear();
        let _ = write!(self.field, "{value}");
        self.csv.write_field(&self.field)
    }

    /// The output, flushed, for what follows the rows (the event log's comment lines).
    fn into_inner(self) -> std::io::Result<W> {
        self.csv.into_inner().map_err(|e| e.into_error())
    }
}

/// A CSV trace written as the run produces it: the header when created, one row per sample, the
/// event log when finished. Memory does not grow with the run. The file appears complete or not
/// at all: it is written to a temporary file next to the target and renamed on [`finish`]
/// (see [`AtomicFile`]); a replaced file keeps its mode.
///
/// [`finish`]: CsvWriter::finish
pub struct CsvWriter {
    rows: CsvRows<AtomicFile>,
    count: usize,
}

impl CsvWriter {
    /// Starts the trace at `path` and writes its header.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        Self::create_compared(path, &[])
    }

    /// Starts a trace whose rows also carry the columns of each `compared` run (named by it,
    /// see [`Record::csv_header_fields_compared`]).
    pub fn create_compared(path: &Path, compared: &[&str]) -> std::io::Result<Self> {
        let file = AtomicFile::create(path)?;
        Ok(Self {
            rows: CsvRows::new(file, compared)?,
            count: 0,
        })
    }

    /// Appends one sample's row.
    pub fn write_sample(&mut self, sample: &Sample) -> std::io::Result<()> {
        self.write_compared(sample, &[])
    }

    /// Appends one sample's row with the compared runs' samples at its time (`None`: that run
    /// has no sample there), in the order of the names given to [`create_compared`].
    ///
    /// [`create_compared`]: CsvWriter::create_compared
    pub fn write_compared(&mut self, sample: &Sample, compared: &[Option<Sample>]) -> std::io::Result<()> {
        self.rows.write_sample(sample, compared)?;
        self.count += 1;
        Ok(())
    }

    /// Appends the event log as `# event` lines and renames the file into place; returns the
    /// number of sample rows.
    pub fn finish(self, events: &[Event]) -> std::io::Result<usize> {
        let mut file = self.rows.into_inner()?;
        for event in events {
            writeln!(file, "# event {:.3} s: {}", event.time_s, event.text)?;
        }
        file.commit()?;
        Ok(self.count)
    }
}
