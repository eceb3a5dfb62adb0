//! Where a log's channels are: Handoff's own column names by default, or a map for a log that
//! another tool wrote (`--columns time=t[ms],x.x=pos_x[mm],tau.y=-torque_y,...`).
//!
//! A channel is `time` or `CHANNEL.AXIS` with CHANNEL one of `x` (position), `tau` (commanded
//! torque), `F_h_raw` (the F/T reading) and AXIS one of `x`, `y`, `z`. Each entry names the
//! column (its header, with or without a trailing ` [unit]`), optionally with a leading `-` (the
//! axis counts the other way), a unit in brackets, and a factor `*NUMBER` for anything else (an
//! encoder count's length, say). Channels not in the map keep Handoff's names.

use super::IdentifyError;
use crate::common::axes::AXIS_NAMES;

/// The per-axis channels a fit needs, their quantity, and what each means (for messages).
pub const AXIS_CHANNELS: [(&str, Quantity, &str); 3] = [
    ("x", Quantity::Length, "the measured carriage position"),
    ("tau", Quantity::Torque, "the commanded motor torque"),
    ("F_h_raw", Quantity::Force, "the F/T reading"),
];

/// What a channel measures, for the units it accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    Time,
    Length,
    Torque,
    Force,
}

impl Quantity {
    /// The factor of `unit` to SI, `None` for a unit this quantity does not take.
    fn factor(self, unit: &str) -> Option<f64> {
        let table: &[(&str, f64)] = match self {
            Quantity::Time => &[("s", 1.0), ("ms", 1e-3), ("us", 1e-6), ("µs", 1e-6)],
            Quantity::Length => &[("m", 1.0), ("mm", 1e-3), ("um", 1e-6), ("µm", 1e-6)],
            Quantity::Torque => &[("N·m", 1.0), ("Nm", 1.0), ("N*m", 1.0), ("mN·m", 1e-3), ("mNm", 1e-3)],
            Quantity::Force => &[("N", 1.0), ("mN", 1e-3), ("kN", 1e3)],
        };
        table.iter().find(|(name, _)| *name == unit).map(|(_, f)| *f)
    }

    fn units(self) -> &'static str {
        match self {
            Quantity::Time => "s, ms, us",
            Quantity::Length => "m, mm, um",
            Quantity::Torque => "N·m (Nm), mN·m (mNm)",
            Quantity::Force => "N, mN, kN",
        }
    }
}

/// One channel's column and the factor (unit and sign) that takes it to Handoff's SI value.
#[derive(Clone, Debug, PartialEq)]
pub struct ColumnSource {
    pub column: String,
    pub factor: f64,
    /// Whether `--columns` named it (for the message when it is missing).
    pub mapped: bool,
}

/// The column of every channel: `time` first, then `x`, `tau`, `F_h_raw` per axis.
#[derive(Clone, Debug, PartialEq)]
pub struct ColumnMap {
    pub time: ColumnSource,
    /// Per entry of [`AXIS_CHANNELS`], per axis.
    pub axes: [[ColumnSource; 3]; 3],
}

impl Default for ColumnMap {
    /// Handoff's own names (`time`, `x_x`, `tau_y`, `F_h_raw_z`, ...), in SI units.
    fn default() -> Self {
        let own = |column: String| ColumnSource {
            column,
            factor: 1.0,
            mapped: false,
        };
        Self {
            time: own("time".into()),
            axes: AXIS_CHANNELS.map(|(channel, _, _)| AXIS_NAMES.map(|axis| own(format!("{channel}_{axis}")))),
        }
    }
}

impl ColumnMap {
    /// Parses `CHANNEL=[-]COLUMN[[UNIT]][*FACTOR],...` (see the module documentation).
    pub fn parse(text: &str) -> Result<Self, IdentifyError> {
        let mut map = Self::default();
        for entry in text.split(',').map(str::trim).filter(|e| !e.is_empty()) {
            let error = |message: String| IdentifyError::Columns {
                entry: entry.into(),
                message,
            };
            let (channel, source) = entry
                .split_once('=')
                .ok_or_else(|| error("expected CHANNEL=COLUMN".into()))?;
            let (slot, quantity) = map.slot(channel.trim()).ok_or_else(|| {
                error(format!(
                    "unknown channel `{}`: time, or x.AXIS, tau.AXIS, F_h_raw.AXIS with AXIS x, y or z",
                    channel.trim()
                ))
            })?;
            *slot = parse_source(source.trim(), quantity).map_err(error)?;
        }
        Ok(map)
    }

    fn slot(&mut self, channel: &str) -> Option<(&mut ColumnSource, Quantity)> {
        if channel == "time" {
            return Some((&mut self.time, Quantity::Time));
        }
        let (name, axis) = channel.rsplit_once('.')?;
        let c = AXIS_CHANNELS.iter().position(|(n, _, _)| *n == name)?;
        let a = AXIS_NAMES.iter().position(|n| *n == axis)?;
        Some((&mut self.axes[c][a], AXIS_CHANNELS[c].1))
    }
}

/// `[-]COLUMN[[UNIT]][*FACTOR]`.
fn parse_source(text: &str, quantity: Quantity) -> Result<ColumnSource, String> {
    let (negated, rest) = match text.strip_prefix('-') {
        Some(rest) => (true, rest.trim()),
        None => (false, text),
    };
    let (rest, extra) = match rest.rsplit_once('*') {
        Some((rest, factor)) => {
            let factor: f64 = factor
                .trim()
                .parse()
                .ok()
                .filter(|f: &f64| f.is_finite() && *f != 0.0)
                .ok_or_else(|| format!("factor `{}` is not a finite, non-zero number", factor.trim()))?;
            (rest.trim(), factor)
        }
        None => (rest, 1.0),
    };
    let (column, unit_factor) = match rest.strip_suffix(']').and_then(|r| r.rsplit_once('[')) {
        Some((column, unit)) => {
            let factor = quantity
                .factor(unit.trim())
                .ok_or_else(|| format!("unit `{}`: this channel takes {}", unit.trim(), quantity.units()))?;
            (column.trim(), factor)
        }
        None => (rest, 1.0),
    };
    if column.is_empty() {
        return Err("no column name".into());
    }
    Ok(ColumnSource {
        column: column.into(),
        factor: if negated { -1.0 } else { 1.0 } * unit_factor * extra,
        mapped: true,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_column_map_takes_units_signs_and_factors_and_keeps_handoffs_names_for_the_rest() {
        let map = ColumnMap::parse("time=t [ms], x.x=pos_x[mm], tau.y=-torque_y, F_h_raw.z=-fz[mN]*2").unwrap();
        assert_eq!((map.time.column.as_str(), map.time.factor), ("t", 1e-3));
        assert_eq!((map.axes[0][0].column.as_str(), map.axes[0][0].factor), ("pos_x", 1e-3));
        assert_eq!(
            (map.axes[1][1].column.as_str(), map.axes[1][1].factor),
            ("torque_y", -1.0)
        );
        assert_eq!((map.axes[2][2].column.as_str(), map.axes[2][2].factor), ("fz", -2e-3));
        assert_eq!(map.axes[0][1], ColumnMap::default().axes[0][1], "x.y keeps `x_y`");
    }

    #[test]
    fn a_bad_entry_is_refused_naming_it() {
        for (text, expected) in [
            ("x.w=pos", "unknown channel `x.w`"),
            ("x.x=pos[N]", "unit `N`"),
            ("tau.x", "expected CHANNEL=COLUMN"),
            ("F_h_raw.x=f*zero", "factor `zero`"),
            ("time=", "no column name"),
        ] {
            let message = ColumnMap::parse(text).unwrap_err().to_string();
            assert!(
                message.contains(text) && message.contains(expected),
                "{text}: {message}"
            );
        }
    }
}
