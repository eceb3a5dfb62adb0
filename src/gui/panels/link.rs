//! The UDP link to a machine (or to `handoff gantry-sim`): the address form, the Connect button
//! and the link's health.
//!
//! Connect builds [`UdpBackend::connect`] from the form and the running sample time; the app
//! hands it to the same runtime and control loop as the simulated gantry. The machine is the
//! clock, so the runtime does no pacing on this path.

use std::net::SocketAddr;
use std::path::Path;

use eframe::egui;
use egui::{Color32, RichText, Ui};
use handoff::host::backend::LinkHealth;
use handoff::link::auth::LinkKey;
use handoff::link::netft::NetFtConfig;
use handoff::link::tuner_client::TunerClientConfig;
use handoff::link::udp::{HumanForceSource, UdpLinkConfig};
use serde::{Deserialize, Serialize};

/// Where F_h comes from, as the form offers it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ForceSource {
    StatePacket,
    NetFt,
}

/// The form, persisted.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LinkSettings {
    /// The machine's target, `HOST:PORT` (or `udp://HOST:PORT`).
    pub machine: String,
    /// The host address the machine sends its state packets to.
    pub local: String,
    pub watchdog_samples: u32,
    /// More state packets missing at once than this: fault stop.
    pub max_sequence_gap: u32,
    /// A state-packet F/T reading older than this (machine time): fault stop.
    pub force_max_age_ms: f64,
    pub force_source: ForceSource,
    /// The Net F/T, `HOST:49152`.
    pub netft_sensor: String,
    /// Where its records come to.
    pub netft_local: String,
    /// The sensor's calibration, from its configuration page (`cfgcpf`, `cfgcpt`, converted to
    /// counts per N and per N·m).
    pub netft_counts_per_force: f64,
    pub netft_counts_per_torque: f64,
    /// A Net F/T reading older than this: fault stop.
    pub netft_max_age_ms: f64,
    /// How long the first state packet may take.
    pub startup_timeout_s: f64,
    /// A pre-shared key file (hex) that authenticates every packet; empty for none. The machine
    /// needs the same key (`gantry-sim --key`).
    pub key_file: String,
    /// Attach to a machine that runs the controller itself (tuner mode, `gantry-sim
    /// --controller`) instead of running the loop here.
    pub attach: bool,
}

impl Default for LinkSettings {
    fn default() -> Self {
        Self {
            machine: "127.0.0.1:5005".into(),
            local: "127.0.0.1:5006".into(),
            watchdog_samples: handoff::link::udp::DEFAULT_WATCHDOG_SAMPLES,
            max_sequence_gap: handoff::link::udp::DEFAULT_WATCHDOG_SAMPLES - 1,
            force_max_age_ms: f64::from(handoff::link::udp::DEFAULT_WATCHDOG_SAMPLES) * 2.0,
            force_source: ForceSource::StatePacket,
            netft_sensor: "192.168.1.1:49152".into(),
            netft_local: "192.168.1.100:49153".into(),
            netft_counts_per_force: 1e6,
            netft_counts_per_torque: 1e6,
            netft_max_age_ms: handoff::link::netft::DEFAULT_MAX_AGE_S * 1e3,
            startup_timeout_s: UdpLinkConfig::new(UNSPECIFIED, UNSPECIFIED, 0.002).startup_timeout_s,
            key_file: String::new(),
            attach: false,
        }
    }
}

const UNSPECIFIED: SocketAddr = SocketAddr::V4(std::net::SocketAddrV4::new(std::net::Ipv4Addr::LOCALHOST, 0));

fn address(what: &str, text: &str) -> Result<SocketAddr, String> {
    let text = text.trim();
    let bare = text.strip_prefix("udp://").unwrap_or(text);
    bare.parse()
        .or_else(|_| handoff::link::udp::parse_udp_url(&format!("udp://{bare}")).map_err(|e| e.to_string()))
        .map_err(|e| format!("{what} `{text}`: {e} (expected HOST:PORT, e.g. 192.168.10.2:5005)"))
}

impl LinkSettings {
    /// The link configuration the form describes, or what is wrong with it.
    pub fn config(&self, sample_time_s: f64) -> Result<UdpLinkConfig, String> {
        let machine = address("machine address", &self.machine)?;
        let local = address("local address", &self.local)?;
        let mut config = UdpLinkConfig::new(machine, local, sample_time_s);
        config.watchdog_samples = self.watchdog_samples;
        config.max_sequence_gap = self.max_sequence_gap;
        config.force_max_age_s = self.force_max_age_ms * 1e-3;
        config.startup_timeout_s = self.startup_timeout_s;
        if self.force_source == ForceSource::NetFt {
            let sensor = address("Net F/T address", &self.netft_sensor)?;
            let local = address("Net F/T local address", &self.netft_local)?;
            let mut netft = NetFtConfig::new(sensor, local);
            netft.counts_per_force = self.netft_counts_per_force;
            netft.counts_per_torque = self.netft_counts_per_torque;
            netft.max_age_s = self.netft_max_age_ms * 1e-3;
            netft.validate().map_err(|e| format!("Net F/T: {e}"))?;
            config.human_force_source = HumanForceSource::NetFt(netft);
        }
        Ok(config)
    }

    /// The tuner client's configuration the form describes (its addresses, start-up time and
    /// key), or what is wrong with it.
    pub fn tuner_config(&self) -> Result<TunerClientConfig, String> {
        let machine = address("machine address", &self.machine)?;
        let local = address("local address", &self.local)?;
        let mut config = TunerClientConfig::new(machine, local);
        config.startup_timeout = std::time::Duration::from_secs_f64(self.startup_timeout_s.clamp(0.1, 3600.0));
        config.key = self.key()?;
        Ok(config)
    }

    /// The key the form names, read from its file, or none when the field is empty.
    pub fn key(&self) -> Result<Option<LinkKey>, String> {
        let path = self.key_file.trim();
        if path.is_empty() {
            return Ok(None);
        }
        LinkKey::load(Path::new(path)).map(Some).map_err(|e| e.to_string())
    }
}

/// What the form asks for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LinkRequest {
    Connect,
    Disconnect,
    /// Tare the F/T sensor (Net F/T bias, or a host-side tare of the state packet's force).
    Tare,
}

/// What the form shows of the current link.
pub struct LinkView<'a> {
    /// `Some(description)` while a link is the running backend.
    pub connected: Option<&'a str>,
    /// While attached to a controller on the machine: what it runs, in one line.
    pub tuner: Option<&'a str>,
    pub health: Option<LinkHealth>,
    /// Why the last connect failed.
    pub error: Option<&'a str>,
    pub sample_time_s: f64,
}

pub const ERROR_COLOR: Color32 = Color32::from_rgb(240, 90, 80);

/// The link form (shown below the top bar while "UDP link…" is selected).
pub fn form(ui: &mut Ui, settings: &mut LinkSettings, view: &LinkView) -> Option<LinkRequest> {
    let mut request = None;
    let editable = view.connected.is_none();
    ui.horizontal_wrapped(|ui| {
        ui.add_enabled_ui(editable, |ui| {
            ui.checkbox(&mut settings.attach, "Attach to controller on machine")
                .on_hover_text(
                    "Tuner mode: the machine runs the controller (`handoff gantry-sim --controller`, or a \
                 target with the C library); the window shows its telemetry and sends gain edits, the \
                 mode switch, tare and e-stop. A slow window then costs plot samples, never a control step",
                );
            link_fields(ui, settings, view);
            if !settings.attach {
                force_source_fields(ui, settings);
            }
        });
        request = link_buttons(ui, view);
    });
    if let Some(error) = view.error {
        ui.colored_label(ERROR_COLOR, format!("not connected: {error}"));
    }
    if let (Some(description), Some(tuner)) = (view.connected, view.tuner) {
        ui.horizontal_wrapped(|ui| {
            ui.label(RichText::new(format!("attached to {description}")).strong());
            ui.separator();
            ui.label(tuner);
        });
    }
    if let (Some(description), Some(health)) = (view.connected, view.health) {
        ui.horizontal_wrapped(|ui| {
            // Open is not connected: say so only once the machine's packets arrive.
            let state = if health.packets_received > 0 {
                format!("connected to {description}")
            } else {
                format!("waiting for the machine at {description}: no packets yet")
            };
            ui.label(RichText::new(state).strong());
            ui.separator();
            health_line(ui, &health);
        });
    }
    request
}

/// The addresses, the watchdog limits and the key file.
fn link_fields(ui: &mut Ui, settings: &mut LinkSettings, view: &LinkView) {
    ui.label("machine")
        .on_hover_text("The real-time target: state packets are accepted only from here");
    ui.add(
        egui::TextEdit::singleline(&mut settings.machine)
            .desired_width(150.0)
            .hint_text("HOST:PORT"),
    );
    ui.label("local")
        .on_hover_text("This host's address on the machine's network (never 0.0.0.0)");
    ui.add(
        egui::TextEdit::singleline(&mut settings.local)
            .desired_width(150.0)
            .hint_text("HOST:PORT"),
    );
    ui.label("watchdog").on_hover_text(format!(
        "Fault stop when no state packet arrives for this many samples ({:.0} ms)",
        settings.watchdog_samples as f64 * view.sample_time_s * 1e3
    ));
    ui.add(
        egui::DragValue::new(&mut settings.watchdog_samples)
            .range(1..=500)
            .suffix(" samples"),
    );
    ui.label("gap")
        .on_hover_text("Fault stop when more state packets than this are missing at once");
    ui.add(egui::DragValue::new(&mut settings.max_sequence_gap).range(0..=500));
    ui.label("F/T age")
        .on_hover_text("Fault stop when the state packet's F/T reading is older than this (machine time)");
    ui.add(
        egui::DragValue::new(&mut settings.force_max_age_ms)
            .range(1.0..=1000.0)
            .suffix(" ms"),
    );
    ui.label("start-up")
        .on_hover_text("Fault stop when the first state packet takes longer than this");
    ui.add(
        egui::DragValue::new(&mut settings.startup_timeout_s)
            .range(0.1..=3600.0)
            .suffix(" s"),
    );
    ui.label("key file").on_hover_text(
        "A pre-shared key (hex, e.g. from `openssl rand -hex 32`) that authenticates every \
         packet; the machine needs the same. Empty: no authentication",
    );
    ui.add(
        egui::TextEdit::singleline(&mut settings.key_file)
            .desired_width(150.0)
            .hint_text("none"),
    );
}

/// Where F_h comes from and, for a Net F/T, the sensor's fields.
fn force_source_fields(ui: &mut Ui, settings: &mut LinkSettings) {
    ui.label("F_h from");
    ui.selectable_value(&mut settings.force_source, ForceSource::StatePacket, "state packet");
    ui.selectable_value(&mut settings.force_source, ForceSource::NetFt, "Net F/T");
    if settings.force_source == ForceSource::NetFt {
        ui.label("sensor");
        ui.add(egui::TextEdit::singleline(&mut settings.netft_sensor).desired_width(150.0));
        ui.label("local");
        ui.add(egui::TextEdit::singleline(&mut settings.netft_local).desired_width(150.0));
        ui.label("counts/N").on_hover_text(
            "Counts per newton: the sensor's cfgcpf over its force unit (configuration page or \
             /netftapi2.xml; `handoff run --ft` reads it itself)",
        );
        ui.add(egui::DragValue::new(&mut settings.netft_counts_per_force).range(1.0..=1e9));
        ui.label("counts/N·m");
        ui.add(egui::DragValue::new(&mut settings.netft_counts_per_torque).range(1.0..=1e9));
        ui.label("max age");
        ui.add(
            egui::DragValue::new(&mut settings.netft_max_age_ms)
                .range(1.0..=1000.0)
                .suffix(" ms"),
        );
    }
}

/// Connect, or Disconnect and Tare F/T while connected.
fn link_buttons(ui: &mut Ui, view: &LinkView) -> Option<LinkRequest> {
    let mut request = None;
    if view.connected.is_some() {
        if ui
            .button("Disconnect")
            .on_hover_text("Back to the simulated gantry")
            .clicked()
        {
            request = Some(LinkRequest::Disconnect);
        }
        // Attached, the machine's controller reads its own sensor: there is no F/T here to tare.
        if view.tuner.is_none()
            && ui
                .button("Tare F/T")
                .on_hover_text("Bias the force sensor (hand off the holder)")
                .clicked()
        {
            request = Some(LinkRequest::Tare);
        }
    } else if ui
        .button(RichText::new("Connect").strong())
        .on_hover_text("Bind the local address and drive the machine from its state packets")
        .clicked()
    {
        request = Some(LinkRequest::Connect);
    }
    request
}

/// The link counters on one line; stale or lossy links in orange.
pub fn health_line(ui: &mut Ui, h: &LinkHealth) {
    let warn = Color32::from_rgb(240, 150, 60);
    let ok = ui.visuals().text_color();
    let rate_color = if h.packets_received == 0 || h.packet_rate_hz < 1.0 {
        warn
    } else {
        ok
    };
    ui.colored_label(rate_color, format!("{:.0} packets/s", h.packet_rate_hz));
    let loss = if h.packets_received + h.packets_lost > 0 {
        100.0 * h.packets_lost as f64 / (h.packets_received + h.packets_lost) as f64
    } else {
        0.0
    };
    ui.colored_label(
        if h.packets_lost > 0 { warn } else { ok },
        format!("received {}, lost {} ({loss:.1} %)", h.packets_received, h.packets_lost),
    );
    ui.label(format!(
        "late {}, malformed {}, foreign {}",
        h.packets_late, h.packets_malformed, h.packets_foreign
    ))
    .on_hover_text("late: not newer than the last (reordered, duplicated); foreign: from another address");
    ui.label(format!("round trip {:.2} ms", h.round_trip_s * 1e3))
        .on_hover_text("Measured by the machine: state sent → its command back");
    ui.label(format!("machine missed {} commands", h.machine_commands_missed));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_form_builds_the_link_config_or_names_the_bad_field() {
        let mut s = LinkSettings::default();
        let c = s.config(0.002).unwrap();
        assert_eq!(c.machine, "127.0.0.1:5005".parse().unwrap());
        assert_eq!(c.local, "127.0.0.1:5006".parse().unwrap());
        assert_eq!(c.human_force_source, HumanForceSource::StatePacket);
        s.machine = "udp://127.0.0.1:7000".into();
        s.watchdog_samples = 10;
        s.max_sequence_gap = 4;
        s.force_max_age_ms = 30.0;
        s.netft_counts_per_force = 4448.0;
        s.force_source = ForceSource::NetFt;
        s.netft_sensor = "127.0.0.1:49152".into();
        s.netft_local = "127.0.0.1:49153".into();
        let c = s.config(0.002).unwrap();
        assert_eq!(c.machine.port(), 7000);
        assert_eq!(c.watchdog_samples, 10);
        assert!(
            matches!(c.human_force_source, HumanForceSource::NetFt(n) if n.sensor.port() == 49152 && n.counts_per_force == 4448.0)
        );
        assert_eq!((c.max_sequence_gap, c.force_max_age_s), (4, 0.03));
        s.netft_counts_per_torque = 0.0;
        assert!(s.config(0.002).unwrap_err().contains("counts_per_torque"));
        s.netft_counts_per_torque = 1e6;
        s.local = "nonsense".into();
        let e = s.config(0.002).unwrap_err();
        assert!(e.contains("local address `nonsense`"), "{e}");
    }

    #[test]
    fn the_key_field_reads_the_key_file_or_names_what_is_wrong_with_it() {
        let mut s = LinkSettings::default();
        assert!(s.key().unwrap().is_none(), "an empty field is no key");
        let dir = tempfile::tempdir().unwrap();
        let good = dir.path().join("link.key");
        std::fs::write(&good, "00112233445566778899aabbccddeeff\n").unwrap();
        s.key_file = good.display().to_string();
        assert!(s.key().unwrap().is_some());
        let short = dir.path().join("short.key");
        std::fs::write(&short, "abcd").unwrap();
        s.key_file = short.display().to_string();
        let e = s.key().unwrap_err();
        assert!(e.contains("short.key") && e.contains("16 to 64"), "{e}");
        s.key_file = dir.path().join("missing.key").display().to_string();
        assert!(s.key().unwrap_err().contains("missing.key"));
    }
}
