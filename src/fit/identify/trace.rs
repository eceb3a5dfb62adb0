//! The trace a fit replays: the channels identification uses, read from a CSV.

use super::IdentifyError;
use super::columns::{AXIS_CHANNELS, ColumnMap, ColumnSource};
use crate::common::axes::{AXIS_NAMES, Axes};
use crate::eval::record::Record;

/// The channels of a trace that identification uses, one entry per sample.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    pub time_s: Vec<f64>,
    /// Measured position x (encoder).
    pub position_m: Vec<Axes>,
    /// Commanded motor torque τ of the sample (the plant applies it after its actuation delay).
    pub torque_nm: Vec<Axes>,
    /// The F/T reading of the sample as the machine reported it (`F_h_raw`).
    pub human_force_n: Vec<Axes>,
}

/// The CSV columns a trace must have, per axis `x`, `y`, `z` (see docs/identify-tune.md).
pub const REQUIRED_COLUMNS: [&str; 3] = ["x", "tau", "F_h_raw"];

/// A channel's field index in the rows and the factor that takes it to SI.
type ColumnAt = (usize, f64);

/// Where each channel of `map` is in the header (its index and factor): the field as written, or
/// its name without the ` [unit]`; a missing one is an error naming it.
fn resolve_columns(
    header: &csv::StringRecord,
    names: &[&str],
    map: &ColumnMap,
    error: &dyn Fn(String) -> IdentifyError,
) -> Result<(ColumnAt, [[ColumnAt; 3]; 3]), IdentifyError> {
    let column = |source: &ColumnSource, channel: &str, meaning: &str| {
        let found = header
            .iter()
            .position(|f| f == source.column)
            .or_else(|| names.iter().position(|n| *n == source.column));
        found.map(|i| (i, source.factor)).ok_or_else(|| {
            let how = if source.mapped {
                format!("given for `{channel}` by --columns")
            } else {
                format!("Handoff's name for `{channel}`; map another column with --columns {channel}=NAME")
            };
            error(format!(
                "no column `{}` ({meaning}, which the fit needs; {how}; see docs/identify-tune.md)",
                source.column
            ))
        })
    };
    let time = column(&map.time, "time", "the time of the sample")?;
    let mut axis_columns = [[(0, 1.0); 3]; 3];
    for (c, (channel, _, meaning)) in AXIS_CHANNELS.iter().enumerate() {
        for (a, axis) in AXIS_NAMES.iter().enumerate() {
            axis_columns[c][a] = column(&map.axes[c][a], &format!("{channel}.{axis}"), meaning)?;
        }
    }
    Ok((time, axis_columns))
}

/// The field separator: a comma, or a semicolon or tab when the first line that is not a
/// comment has no comma but one of those.
fn delimiter(text: &str) -> u8 {
    let header = text
        .lines()
        .find(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
        .unwrap_or("");
    if header.contains(',') {
        b','
    } else if header.contains(';') {
        b';'
    } else if header.contains('\t') {
        b'\t'
    } else {
        b','
    }
}

impl Trace {
    /// The trace of a recorded run.
    pub fn from_record(record: &Record) -> Self {
        let samples = &record.samples;
        Self {
            time_s: samples.iter().map(|s| s.time_s).collect(),
            position_m: samples.iter().map(|s| s.controller.position_m).collect(),
            torque_nm: samples.iter().map(|s| s.controller.torque_nm).collect(),
            human_force_n: samples.iter().map(|s| s.measurement.human_force_n).collect(),
        }
    }

    /// Parses a CSV as `run --csv` writes it: a header of `name [unit]` fields, numbers, `#`
    /// comment lines, read with the `csv` crate (quoted fields, a UTF-8 BOM and blank lines are
    /// fine). Columns other than `time`, `x_*`, `tau_*` and `F_h_raw_*` are ignored; their order
    /// does not matter.
    pub fn from_csv(text: &str, source_name: &str) -> Result<Self, IdentifyError> {
        Self::from_csv_with(text, source_name, &ColumnMap::default())
    }

    /// [`Self::from_csv`] with the columns, units and signs of `map` (a log another tool wrote);
    /// fields separated by commas, or by semicolons or tabs when the header has no comma.
    pub fn from_csv_with(text: &str, source_name: &str, map: &ColumnMap) -> Result<Self, IdentifyError> {
        let error = |message: String| IdentifyError::Trace {
            source_name: source_name.into(),
            message,
        };
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut reader = csv::ReaderBuilder::new()
            .comment(Some(b'#'))
            .delimiter(delimiter(text))
            .flexible(true)
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let header = reader.headers().map_err(|e| error(format!("no header: {e}")))?.clone();
        let names: Vec<&str> = header
            .iter()
            .map(|f| f.split(" [").next().unwrap_or(f).trim())
            .collect();
        if names.iter().all(|n| n.is_empty()) {
            return Err(error("empty file, no header".into()));
        }
        let (time, axis_columns) = resolve_columns(&header, &names, map, &error)?;
        let mut trace = Trace::default();
        for record in reader.records() {
            let record = record.map_err(|e| error(e.to_string()))?;
            if record.iter().all(str::is_empty) {
                continue;
            }
            // The line in the file, worked out only for a message: the reader places a record
            // where it began reading it, before the comment and blank lines it skipped.
            let line = || {
                let byte = (record.position().map_or(0, |p| p.byte()) as usize).min(text.len());
                let (before, after) = text.as_bytes().split_at(byte);
                let skipped = after
                    .split(|&b| b == b'\n')
                    .take_while(|l| l.trim_ascii().is_empty() || l.trim_ascii_start().starts_with(b"#"))
                    .count();
                before.iter().filter(|&&b| b == b'\n').count() + 1 + skipped
            };
            let value = |(i, factor): (usize, f64)| -> Result<f64, IdentifyError> {
                let field = record.get(i).unwrap_or("");
                field
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .map(|v| v * factor)
                    .ok_or_else(|| {
                        error(format!(
                            "line {}: column `{}` = `{field}` is not a finite number",
                            line(),
                            names[i]
                        ))
                    })
            };
            let axes = |channel: usize| -> Result<Axes, IdentifyError> {
                let [a, b, c] = axis_columns[channel];
                Ok(Axes::new(value(a)?, value(b)?, value(c)?))
            };
            trace.time_s.push(value(time)?);
            trace.position_m.push(axes(0)?);
            trace.torque_nm.push(axes(1)?);
            trace.human_force_n.push(axes(2)?);
        }
        trace.check(source_name)?;
        Ok(trace)
    }

    /// Reads and parses a CSV file with the columns of `map`: a regular file (a FIFO or a
    /// device is refused without blocking) of at most
    /// [`MAX_TRACE_BYTES`](crate::common::files::MAX_TRACE_BYTES).
    pub fn load(path: &std::path::Path, map: &ColumnMap) -> Result<(String, Self), IdentifyError> {
        use crate::common::files::{FileError, MAX_TRACE_BYTES, read_input_up_to};
        let (name, text) = read_input_up_to(path, MAX_TRACE_BYTES).map_err(|error| match error {
            FileError::Io { source_name, error } => IdentifyError::Trace {
                source_name,
                message: format!("cannot read: {error}"),
            },
            FileError::Invalid { source_name, message } => IdentifyError::Trace { source_name, message },
            other => IdentifyError::Trace {
                source_name: path.display().to_string(),
                message: other.to_string(),
            },
        })?;
        let trace = Self::from_csv_with(&text, &name, map)?;
        Ok((name, trace))
    }

    pub fn len(&self) -> usize {
        self.time_s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }

    /// The sample time: the median spacing of the time column.
    pub fn sample_time_s(&self) -> f64 {
        let mut steps: Vec<f64> = self.time_s.windows(2).map(|w| w[1] - w[0]).collect();
        steps.sort_by(f64::total_cmp);
        steps.get(steps.len() / 2).copied().unwrap_or(0.0)
    }

    fn check(&self, source_name: &str) -> Result<(), IdentifyError> {
        let error = |message: String| IdentifyError::Trace {
            source_name: source_name.into(),
            message,
        };
        if self.len() < 100 {
            return Err(error(format!(
                "{} samples; a fit needs at least 100 (a few seconds of excitation)",
                self.len()
            )));
        }
        let dt = self.sample_time_s();
        if dt.is_nan() || dt <= 0.0 {
            return Err(error("the time column does not increase".into()));
        }
        if let Some(k) = self
            .time_s
            .windows(2)
            .position(|w| ((w[1] - w[0]) - dt).abs() > 0.01 * dt)
        {
            return Err(error(format!(
                "samples {k} and {} are {:.6} s apart, not the sample time {dt:.6} s: the replay needs an evenly sampled log without gaps",
                k + 1,
                self.time_s[k + 1] - self.time_s[k]
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod csv_tests {
    use super::*;

    /// A trace of 120 samples (a fit needs 100) as `run --csv` would write it, with an extra
    /// column the reader ignores.
    fn trace_text(extra_header: &str, extra_field: &str) -> String {
        let mut header = vec!["time [s]".to_string()];
        for channel in REQUIRED_COLUMNS {
            for axis in AXIS_NAMES {
                header.push(format!("{channel}_{axis} [u]"));
            }
        }
        header.push(extra_header.into());
        let mut text = header.join(",") + "\n# a comment\n";
        for k in 0..120 {
            let mut row = vec![format!("{}", k as f64 * 0.002)];
            row.extend((0..9).map(|i| format!("{}", (k * 9 + i) as f64 * 0.1)));
            row.push(extra_field.into());
            text += &(row.join(",") + "\n");
        }
        text
    }

    #[test]
    fn a_trace_reads_with_a_bom_quoted_fields_and_a_comma_inside_quotes() {
        let plain = Trace::from_csv(&trace_text("note", "ok"), "plain.csv").unwrap();
        let quoted = trace_text("\"note, quoted\"", "\"a, b\"").replace("time [s]", "\"time [s]\"");
        let read = Trace::from_csv(&format!("\u{feff}{quoted}"), "quoted.csv").unwrap();
        assert_eq!(read.time_s, plain.time_s);
        assert_eq!(read.position_m, plain.position_m);
        assert_eq!(read.torque_nm, plain.torque_nm);
        assert_eq!(read.human_force_n, plain.human_force_n);
        assert_eq!(read.time_s.len(), 120);
    }

    #[test]
    fn a_bad_field_is_named_with_its_line_and_column() {
        let text = trace_text("note", "ok").replacen("0.1,", "abc,", 1);
        let message = Trace::from_csv(&text, "bad.csv").unwrap_err().to_string();
        assert!(message.contains("bad.csv"), "{message}");
        assert!(message.contains("line 3"), "{message}");
        assert!(message.contains("`abc`"), "{message}");
    }

    #[test]
    fn the_replay_csv_reads_back_with_the_csv_crate() {
        let trace = Trace::from_csv(&trace_text("note", "ok"), "plain.csv").unwrap();
        let text = super::super::replay_csv(&trace, &trace.position_m);
        let mut reader = csv::Reader::from_reader(text.as_bytes());
        assert_eq!(reader.headers().unwrap().len(), 7);
        let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
        assert_eq!(rows.len(), 120);
        assert_eq!(rows[2][0].parse::<f64>().unwrap(), trace.time_s[2]);
    }
}
