//! The verdict of a run: `stable` only when nothing went wrong, and the reasons when something did.
//!
//! A run is judged on the true plant signals when the backend has them (the simulated gantry)
//! and on the controller's own estimates otherwise (a real machine over the link). Each finding
//! carries the time it was first seen. The thresholds are named constants below, each with the
//! reason for its value.

use serde::Serialize;

use crate::common::axes::{AXIS_NAMES, AxisRole};
use crate::control::{Mode, TareFailure};
use crate::eval::metrics::{self, RoleValues, SOURCES, SignalSource};
use crate::host::control_loop::Sample;
use crate::host::safety::Fault;
use crate::params::ControllerParams;

/// Judged on the estimate (F̂_en), an axis is in contact from this force on: in free space the
/// estimate carries the friction the observer does not know (up to the static level plus the
/// model's Coulomb term, a few newtons on the simulated gantry), which must not read as contact.
pub const CONTACT_MADE_ABOVE_N: f64 = 10.0;
/// ... and out of contact again below this one (hysteresis, so the estimate's ripple around one
/// level is no bounce). One newton is far below any pressing force the scheme is used for.
pub const CONTACT_LOST_BELOW_N: f64 = 1.0;
/// A contact loss followed by a new contact within this time is a bounce: chatter is a contact
/// that cannot stay made, and a bounce at this speed is no operator lifting the tool on purpose.
pub const BOUNCE_REGAIN_S: f64 = 0.1;
/// Bounces that make chatter: one or two can come from a hard touch-down.
pub const CHATTER_BOUNCES: u32 = 3;
/// The stretch at the end of each AutM window in which an undamped oscillation is looked for.
pub const LIMIT_CYCLE_WINDOW_S: f64 = 1.0;
/// Swings through the band (half periods) that make an oscillation: two full periods within the
/// last second, so a single overshoot that settles is never one.
pub const LIMIT_CYCLE_MIN_SWINGS: u32 = 4;
/// An oscillation is not decaying when the amplitude in the second half of the window is at
/// least this fraction of the first half's (a decay to half within half a second is damped).
pub const LIMIT_CYCLE_MIN_AMPLITUDE_RATIO: f64 = 0.5;
/// Force band of the oscillation test: 0.5 N is five times the estimate's noise and a tenth of
/// the smallest force error the paper reports.
pub const LIMIT_CYCLE_FORCE_BAND_N: f64 = 0.5;
/// Position band of the oscillation test: 0.05 mm is fifty encoder counts of the simulated drive
/// and half the smallest overshoot the paper reports (0.1 mm).
pub const LIMIT_CYCLE_POSITION_BAND_M: f64 = 5.0e-5;
/// An impact train (bounces each made again within [`BOUNCE_REGAIN_S`]) that has stopped within
/// this time of its first bounce is a touch-down that settled, not chatter: a hard contact through
/// a delayed loop bounces a few times within 50 ms and then holds (1e6 N/m with a 3-sample
/// delay), while a contact that cannot stay made keeps bouncing for as long as it is pressed.
pub const IMPACT_SETTLES_WITHIN_S: f64 = 0.2;
/// A periodic oscillation of the contact force is reported from this peak to peak on, throughout
/// a [`LIMIT_CYCLE_WINDOW_S`] of an AutM window (each whole second from the switch, and its
/// last), inside the stability band or not: 1 N is
/// twice the limit-cycle band and the size of the 65 Hz cycle a friction-free Z keeps at 5e5 N/m
/// with the sensor noise off.
pub const SUSTAINED_OSCILLATION_FORCE_N: f64 = 1.0;
/// ... and of a held position from this one: 0.05 mm, the limit-cycle position band.
pub const SUSTAINED_OSCILLATION_POSITION_M: f64 = 5.0e-5;
/// On target: the settled true contact force (its mean over the last [`LIMIT_CYCLE_WINDOW_S`] of
/// an AutM window, like the metrics' settled force) within this fraction of |F_d|. 5 % is the
/// metrics' settling band and twice the paper's own steady-state error (2.63 %, Exp3).
pub const ON_TARGET_FORCE_FRACTION: f64 = 0.05;
/// ... and never tighter than this: 1 N is the metrics' contact threshold, so a target of no
/// force is met by no contact.
pub const ON_TARGET_FORCE_MIN_N: f64 = 1.0;
/// On target: the held true position (mean over the same stretch) within this distance of x_d
/// on a position-maintaining axis. 0.5 mm is five times the paper's overshoot of the proposed
/// scheme (0.1 mm, Exp3) and under a tenth of the baseline's (5.82 mm, Exp1).
pub const ON_TARGET_POSITION_M: f64 = 5.0e-4;
/// The largest |settled true force − |F_d|| that is on target, N.
pub fn force_tolerance_n(desired_force_n: f64) -> f64 {
    ON_TARGET_FORCE_MIN_N.max(ON_TARGET_FORCE_FRACTION * desired_force_n.abs())
}

/// Time the loop is given to act on a switch press (it acts in the next sample; the rest is the
/// link's latency).
pub const SWITCH_TAKE_EFFECT_S: f64 = 0.1;

/// One thing that went wrong, at the time it was first seen.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Finding {
    pub time_s: f64,
    pub kind: FindingKind,
    /// In words, with the values.
    pub detail: String,
}

/// What went wrong.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FindingKind {
    /// A fault stop latched (a limit, the watchdog, the emergency stop).
    FaultStop,
    /// A carriage touched an end stop.
    EndStopTouched,
    /// A signal became NaN or infinite.
    NonFinite,
    /// The contact made before a switch to AutM was lost while AutM held it.
    ContactLost,
    /// The contact bounced: lost and made again, repeatedly.
    ContactChatter,
    /// An oscillation in force or position that does not decay over the window's last second.
    LimitCycle,
    /// The scenario pressed the switch and the loop never switched.
    SwitchNotTaken,
}

/// The verdict of a whole run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Verdict {
    /// True only when `reasons` is empty.
    pub stable: bool,
    /// Which signals the verdict was judged on.
    pub judged_on: SignalSource,
    pub reasons: Vec<Finding>,
    /// Whether the part got what the controller believes it gives, from the truth: `unknown`
    /// where there is none (a real machine over the link) or no AutM window settled.
    pub on_target: OnTarget,
    /// Each settled AutM window's checks, on every contacting and position-maintaining axis.
    pub targets: Vec<TargetCheck>,
    /// Sustained periodic oscillations, whether or not they broke the stability band (those that
    /// did are also a [`FindingKind::LimitCycle`] reason).
    pub oscillations: Vec<Oscillation>,
    /// How each payload tare of the run ended.
    pub tares: Vec<TareOutcome>,
    /// From the truth: the payload on the tool is heavier than the vertical drive can lift
    /// (whatever the tare says, with or without one).
    pub payload_beyond_lift: Option<PayloadLift>,
}

/// A payload and what the vertical drive can lift (from the plant's torque limit, pulley,
/// moving mass and friction, `PlantParams::liftable_payload_kg`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PayloadLift {
    pub payload_kg: f64,
    pub liftable_kg: f64,
}

impl PayloadLift {
    pub fn exceeds(&self) -> bool {
        self.payload_kg > self.liftable_kg
    }

    /// In words.
    pub fn detail(&self) -> String {
        format!(
            "the payload ({:.2} kg) exceeds what Z can lift ({:.2} kg from its torque limit, pulley, moving mass and friction)",
            self.payload_kg, self.liftable_kg
        )
    }
}

/// How a payload tare ended: with the payload it found, or with the reason it gave up, or cut
/// short by the end of the run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TareOutcome {
    /// When it ended (the run's last sample when the run ended first).
    pub time_s: f64,
    /// The payload it found, kg, when it finished.
    pub payload_kg: Option<f64>,
    pub failure: Option<TareFailure>,
    /// In words.
    pub detail: String,
}

/// Whether the part got what the controller aimed at.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OnTarget {
    /// Every settled AutM window met its targets on the truth.
    OnTarget,
    /// At least one missed a target on the truth.
    OffTarget,
    /// No truth to judge by, or no AutM window that settled.
    Unknown,
}

/// One target of a settled AutM window: F_d on a contacting axis, x_d on a position-maintaining one.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TargetCheck {
    /// The switch to AutM that opened the window.
    pub switch_time_s: f64,
    pub axis: &'static str,
    /// `contact force` (N) or `position` (m).
    pub quantity: &'static str,
    /// |F_d| or x_d.
    pub target: f64,
    /// What the controller believes: the mean |F̂_en| or measured x over the settled stretch.
    pub estimate: f64,
    /// What the part got (the plant's truth), if known.
    pub truth: Option<f64>,
    /// The largest |truth − target| that is on target.
    pub tolerance: f64,
    /// `None` without truth.
    pub met: Option<bool>,
    /// In words, with the figures.
    pub detail: String,
}

/// A sustained periodic oscillation at the end of an AutM window.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Oscillation {
    /// The start of the stretch it was found in.
    pub time_s: f64,
    pub axis: &'static str,
    /// `contact force` (N) or `position` (m).
    pub quantity: &'static str,
    /// The signal it was found in.
    pub source: SignalSource,
    pub frequency_hz: f64,
    /// Peak to peak, the smaller of the stretch's two halves (N or m).
    pub peak_to_peak: f64,
    /// In words, with the figures.
    pub detail: String,
}

impl Verdict {
    /// The first missed target in words, if any.
    pub fn off_target_summary(&self) -> Option<String> {
        let missed = self.targets.iter().filter(|t| t.met == Some(false));
        let count = missed.clone().count();
        missed.into_iter().next().map(|first| match count {
            1 => first.detail.clone(),
            _ => format!("{} (+{} more)", first.detail, count - 1),
        })
    }

    /// The first reason in words, for a table cell.
    pub fn summary(&self) -> String {
        match self.reasons.first() {
            None => "stable".to_string(),
            Some(first) if self.reasons.len() == 1 => format!("{} at {:.3} s", first.detail, first.time_s),
            Some(first) => format!(
                "{} at {:.3} s (+{} more)",
                first.detail,
                first.time_s,
                self.reasons.len() - 1
            ),
        }
    }
}

/// What the run was expected to do, besides staying stable.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Expectations {
    /// Times at which the scenario presses the mode switch.
    pub switch_presses_s: Vec<f64>,
    /// The simulated payload and what Z can lift, judged only where the run has the truth.
    pub payload_lift: Option<PayloadLift>,
}

/// Judges a run. `end_fault` is a fault stop that ended the run without a recorded sample (the
/// link's watchdog); a fault recorded in the samples is found there. (A [`Judge`] fed with the
/// samples.)
pub fn judge(
    samples: &[Sample],
    params: &ControllerParams,
    expected: &Expectations,
    end_fault: Option<Fault>,
) -> Verdict {
    let mut judge = Judge::new(params, expected.clone());
    for sample in samples {
        judge.push(sample);
    }
    judge.finish(end_fault)
}

/// The verdict of a run reached as its samples arrive. It keeps the last
/// [`LIMIT_CYCLE_WINDOW_S`] of samples (six numbers each, for the oscillation test at the end of
/// each AutM window), the times of the loop's switches and the findings; nothing grows with the
/// length of the run itself. Both measures are followed until the end, which decides the one
/// judged on: the truth when any sample had it.
#[derive(Clone, Debug)]
pub struct Judge {
    params: ControllerParams,
    expected: Expectations,
    any_truth: bool,
    first_fault: Option<Fault>,
    end_stop_at_s: Option<f64>,
    non_finite: Option<(f64, &'static str)>,
    /// No fault stop yet: the controller's behaviour is still being judged.
    active: bool,
    /// Per measure and axis (the contacting axes are used).
    contact: [[ContactTracker; 3]; 2],
    /// The latest active samples' oscillation-test values, at most `tail_len` of them.
    tail: std::collections::VecDeque<TailRow>,
    tail_len: usize,
    /// Samples so far in the open AutM window, if one is open.
    autonomous_window_len: Option<usize>,
    /// The switch that opened it.
    autonomous_window_start_s: f64,
    limit_cycles: [Vec<Finding>; 2],
    oscillations: [Vec<Oscillation>; 2],
    targets: Vec<TargetCheck>,
    tare_under_way: bool,
    tares: Vec<TareOutcome>,
    switch_times_s: Vec<f64>,
    last_time_s: f64,
}

/// One sample's values for the oscillation test: per measure and axis, the contact force on a
/// contacting axis, the position on a position-maintaining one.
#[derive(Clone, Copy, Debug)]
struct TailRow {
    time_s: f64,
    values: RoleValues,
    /// Per axis, the target of that value: |F_d| or x_d.
    targets: [f64; 3],
    has_truth: bool,
}

impl Judge {
    pub fn new(params: &ControllerParams, expected: Expectations) -> Self {
        let tail_len = ((LIMIT_CYCLE_WINDOW_S / params.sample_time_s).round() as usize).max(8);
        Self {
            params: *params,
            expected,
            any_truth: false,
            first_fault: None,
            end_stop_at_s: None,
            non_finite: None,
            active: true,
            contact: Default::default(),
            tail: std::collections::VecDeque::with_capacity(tail_len),
            tail_len,
            autonomous_window_len: None,
            autonomous_window_start_s: 0.0,
            limit_cycles: [Vec::new(), Vec::new()],
            oscillations: [Vec::new(), Vec::new()],
            targets: Vec::new(),
            tare_under_way: false,
            tares: Vec::new(),
            switch_times_s: Vec::new(),
            last_time_s: 0.0,
        }
    }

    /// Adds the next sample of the run.
    pub fn push(&mut self, s: &Sample) {
        self.push_with_values(s, &metrics::role_values(s, &self.params.transition.axis_roles));
    }

    /// [`Judge::push`] with the sample's [`metrics::role_values`] already worked out (a run's
    /// summary shares them with its metrics).
    #[inline(always)]
    pub fn push_with_values(&mut self, s: &Sample, values: &RoleValues) {
        // A link run joined with a stand-in's truth may miss the truth of a few samples; those
        // fall back to the estimates sample by sample.
        self.any_truth |= s.truth.is_some();
        self.last_time_s = s.time_s;
        if s.controller.switched {
            self.switch_times_s.push(s.time_s);
        }
        if self.first_fault.is_none() {
            self.first_fault = s.fault;
        }
        self.follow_the_tare(s);
        if self.end_stop_at_s.is_none() && s.truth.is_some_and(|t| t.end_stop_hit) {
            self.end_stop_at_s = Some(s.time_s);
        }
        if self.non_finite.is_none() {
            self.non_finite = first_non_finite(s).map(|signal| (s.time_s, signal));
        }
        // The remaining checks are about the controller's behaviour: a fault stop ends it.
        if !self.active {
            return;
        }
        if s.fault.is_some() {
            self.active = false;
            self.close_window();
            return;
        }
        let roles = self.params.transition.axis_roles;
        for (source_index, source) in SOURCES.into_iter().enumerate() {
            for axis in (0..3).filter(|&a| roles[a] == AxisRole::Contacting) {
                self.contact[source_index][axis].push(s, source, axis);
            }
        }
        if s.controller.switched {
            self.close_window();
            if s.controller.target_mode == Mode::Autonomous {
                self.autonomous_window_len = Some(0);
                self.autonomous_window_start_s = s.time_s;
            }
        }
        if let Some(len) = &mut self.autonomous_window_len {
            *len += 1;
        }
        if self.tail.len() == self.tail_len {
            self.tail.pop_front();
        }
        let target = |axis: usize| match roles[axis] {
            AxisRole::Contacting => s.controller.desired_force_n[axis].abs(),
            AxisRole::PositionMaintaining => s.controller.desired_position_m[axis],
        };
        self.tail.push_back(TailRow {
            time_s: s.time_s,
            values: *values,
            targets: [0, 1, 2].map(target),
            has_truth: s.truth.is_some(),
        });
        // Every full second of an AutM window, not only its last: an oscillation that lasts a
        // second and fades before the window ends is reported too.
        if self
            .autonomous_window_len
            .is_some_and(|len| len >= self.tail_len && len % self.tail_len == 0)
        {
            self.scan_oscillations();
        }
    }

    /// Ends the open AutM window: the oscillation test over its last second.
    fn close_window(&mut self) {
        if let Some(len) = self.autonomous_window_len.take()
            && len >= self.tail_len
        {
            let roles = self.params.transition.axis_roles;
            let start_s = self.tail[0].time_s;
            for (source_index, findings) in self.limit_cycles.iter_mut().enumerate() {
                let values = |axis: usize| self.tail.iter().map(|row| row.values[source_index][axis]).collect();
                findings.extend(limit_cycles_in_tail(start_s, roles, values));
            }
            self.scan_oscillations();
            let switch_time_s = self.autonomous_window_start_s;
            self.targets.extend(target_checks(switch_time_s, roles, &self.tail));
        }
    }

    /// Notes the end of a payload tare, with what it found or why it gave up.
    #[inline(always)]
    fn follow_the_tare(&mut self, s: &Sample) {
        if s.controller.payload_tare_under_way {
            self.tare_under_way = true;
        } else if std::mem::take(&mut self.tare_under_way) {
            self.record_tare_end(s);
        }
    }

    /// The outcome of the tare that ended at `s` (a few times a run at most).
    #[cold]
    fn record_tare_end(&mut self, s: &Sample) {
        let c = &s.controller;
        self.tares.push(match c.payload_tare_failure {
            Some(failure) => TareOutcome {
                time_s: s.time_s,
                payload_kg: None,
                failure: Some(failure),
                detail: format!("the payload tare gave up: {}", failure.reason()),
            },
            None => TareOutcome {
                time_s: s.time_s,
                payload_kg: Some(c.payload_estimate_kg),
                failure: None,
                detail: format!("the payload tare finished: {:.3} kg", c.payload_estimate_kg),
            },
        });
    }

    /// Looks for a sustained oscillation in the tail (the latest second of the open AutM window),
    /// keeping per window, measure and axis the largest found.
    fn scan_oscillations(&mut self) {
        let roles = self.params.transition.axis_roles;
        let start_s = self.tail[0].time_s;
        for (source_index, kept) in self.oscillations.iter_mut().enumerate() {
            let values = |axis: usize| self.tail.iter().map(|row| row.values[source_index][axis]).collect();
            let found =
                sustained_oscillations(start_s, roles, SOURCES[source_index], self.params.sample_time_s, values);
            for oscillation in found {
                let same = kept
                    .iter_mut()
                    .find(|o| o.axis == oscillation.axis && o.time_s >= self.autonomous_window_start_s);
                match same {
                    Some(o) if o.peak_to_peak < oscillation.peak_to_peak => *o = oscillation,
                    Some(_) => {}
                    None => kept.push(oscillation),
                }
            }
        }
    }

    /// Samples held for the oscillation test (at most [`LIMIT_CYCLE_WINDOW_S`] of them).
    pub fn kept_samples(&self) -> usize {
        self.tail.len()
    }

    /// The fault stop, the end stop and the first non-finite signal, as findings.
    fn stops_and_non_finite(&self, end_fault: Option<Fault>) -> Vec<Finding> {
        let mut found = Vec::new();
        if let Some(fault) = self.first_fault.or(end_fault) {
            found.push(Finding {
                time_s: fault.time_s,
                kind: FindingKind::FaultStop,
                detail: format!("fault stop: {}", fault.reason),
            });
        }
        if let Some(time_s) = self.end_stop_at_s {
            found.push(Finding {
                time_s,
                kind: FindingKind::EndStopTouched,
                detail: "an end stop was touched".to_string(),
            });
        }
        if let Some((time_s, signal)) = self.non_finite {
            found.push(Finding {
                time_s,
                kind: FindingKind::NonFinite,
                detail: format!("{signal} is not finite"),
            });
        }
        found
    }

    /// The verdict. `end_fault` is a fault stop that ended the run without a sample of its own.
    pub fn finish(mut self, end_fault: Option<Fault>) -> Verdict {
        self.close_window();
        if self.tare_under_way {
            self.tares.push(TareOutcome {
                time_s: self.last_time_s,
                payload_kg: None,
                failure: None,
                detail: "the payload tare was still under way when the run ended".to_string(),
            });
        }
        let payload_beyond_lift = self
            .expected
            .payload_lift
            .filter(|lift| self.any_truth && lift.exceeds());
        if let Some(lift) = payload_beyond_lift {
            for tare in &mut self.tares {
                tare.detail = format!("{}; {}", tare.detail, lift.detail());
            }
        }
        let source = if self.any_truth {
            SignalSource::Truth
        } else {
            SignalSource::Estimate
        };
        let source_index = metrics::source_index(source);
        let mut reasons = self.stops_and_non_finite(end_fault);
        let [contact_truth, contact_estimate] = self.contact;
        let contact = if source_index == 0 {
            contact_truth
        } else {
            contact_estimate
        };
        for tracker in contact {
            reasons.extend(tracker.findings);
        }
        let [cycles_truth, cycles_estimate] = self.limit_cycles;
        reasons.extend(if source_index == 0 {
            cycles_truth
        } else {
            cycles_estimate
        });
        reasons.extend(switches_not_taken(
            &self.switch_times_s,
            self.last_time_s,
            &self.expected,
        ));
        reasons.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
        let [oscillations_truth, oscillations_estimate] = self.oscillations;
        Verdict {
            stable: reasons.is_empty(),
            judged_on: source,
            reasons,
            on_target: on_target_of(&self.targets),
            targets: self.targets,
            oscillations: if source_index == 0 {
                oscillations_truth
            } else {
                oscillations_estimate
            },
            tares: self.tares,
            payload_beyond_lift,
        }
    }
}

/// Off target when any check missed on the truth, on target when every check had the truth and
/// met it, unknown otherwise (no truth, or no settled AutM window).
fn on_target_of(targets: &[TargetCheck]) -> OnTarget {
    if targets.iter().any(|t| t.met == Some(false)) {
        OnTarget::OffTarget
    } else if !targets.is_empty() && targets.iter().all(|t| t.met == Some(true)) {
        OnTarget::OnTarget
    } else {
        OnTarget::Unknown
    }
}

#[inline(always)]
fn first_non_finite(s: &Sample) -> Option<&'static str> {
    let c = &s.controller;
    // Nearly every sample is finite: one branch-free check first, the names only when it fails.
    use crate::common::axes::all_finite;
    if all_finite([
        &c.position_m,
        &c.torque_nm,
        &c.command_position_m,
        &c.environment_force_n,
        &c.damping_ns_per_m,
    ]) && s
        .truth
        .as_ref()
        .is_none_or(|t| all_finite([&t.position_m, &t.contact_force_n]))
    {
        return None;
    }
    let checks: [(&'static str, &crate::common::axes::Axes); 5] = [
        ("x", &c.position_m),
        ("τ", &c.torque_nm),
        ("x_m", &c.command_position_m),
        ("F̂_en", &c.environment_force_n),
        ("B̂_d", &c.damping_ns_per_m),
    ];
    if let Some((name, _)) = checks.iter().find(|(_, v)| !v.iter().all(|x| x.is_finite())) {
        return Some(name);
    }
    let truth = s.truth?;
    if !truth
        .position_m
        .iter()
        .chain(truth.contact_force_n.iter())
        .all(|v| v.is_finite())
    {
        return Some("the true position or contact force");
    }
    None
}

/// Contact this sample, given the previous sample's: the plant's own flag when judged on the truth,
/// the estimate with hysteresis otherwise.
fn in_contact(s: &Sample, source: SignalSource, axis: usize, was_in_contact: bool) -> bool {
    match (source, &s.truth) {
        (SignalSource::Truth, Some(t)) => t.in_contact,
        _ => {
            let force = s.controller.environment_force_n[axis].abs();
            if was_in_contact {
                force >= CONTACT_LOST_BELOW_N
            } else {
                force >= CONTACT_MADE_ABOVE_N
            }
        }
    }
}

/// Contact lost while AutM holds it, and bounces anywhere, on one axis and measure.
#[derive(Clone, Debug, Default)]
struct ContactTracker {
    holding_since: Option<f64>,
    lost_reported: bool,
    was_in_contact: bool,
    lost_at: Option<f64>,
    /// Since when the contact has been made without a break.
    made_since: Option<f64>,
    /// Bounces of the current impact train, and when its first contact loss was.
    bounces: u32,
    train_started_s: f64,
    chatter_reported: bool,
    findings: Vec<Finding>,
}

impl ContactTracker {
    #[inline(always)]
    fn push(&mut self, s: &Sample, source: SignalSource, axis: usize) {
        let contact = in_contact(s, source, axis, self.was_in_contact);
        if s.controller.switched {
            self.holding_since = (s.controller.target_mode == Mode::Autonomous && contact).then_some(s.time_s);
        }
        if self.holding_since.is_some() && !contact && !self.lost_reported {
            self.lost_reported = true;
            self.findings.push(Finding {
                time_s: s.time_s,
                kind: FindingKind::ContactLost,
                detail: format!(
                    "contact on {} lost in AutM (held since the switch at {:.3} s)",
                    AXIS_NAMES[axis],
                    self.holding_since.unwrap_or_default()
                ),
            });
        }
        if self.was_in_contact && !contact {
            self.lost_at = Some(s.time_s);
            self.made_since = None;
        } else if !self.was_in_contact && contact {
            self.made_since = Some(s.time_s);
            if let Some(t) = self.lost_at.take()
                && s.time_s - t <= BOUNCE_REGAIN_S
            {
                self.bounce(s.time_s, t, axis);
            }
        }
        // A contact held for longer than an impact takes to settle ends the impact train.
        if self
            .made_since
            .is_some_and(|since| s.time_s - since > IMPACT_SETTLES_WITHIN_S)
        {
            self.bounces = 0;
        }
        self.was_in_contact = contact;
    }

    /// A contact lost at `lost_at_s` and made again at `time_s`: chatter once the train has
    /// [`CHATTER_BOUNCES`] bounces and has gone on for longer than an impact settles in.
    fn bounce(&mut self, time_s: f64, lost_at_s: f64, axis: usize) {
        if self.bounces == 0 {
            self.train_started_s = lost_at_s;
        }
        self.bounces += 1;
        let lasting_s = time_s - self.train_started_s;
        if self.bounces >= CHATTER_BOUNCES && lasting_s > IMPACT_SETTLES_WITHIN_S && !self.chatter_reported {
            self.chatter_reported = true;
            self.findings.push(Finding {
                time_s,
                kind: FindingKind::ContactChatter,
                detail: format!(
                    "contact on {} chatters ({} bounces over {lasting_s:.3} s, each made again within {BOUNCE_REGAIN_S} s)",
                    AXIS_NAMES[axis], self.bounces
                ),
            });
        }
    }
}

/// Undamped oscillations in the last second of an AutM window (that second starts at `start_s`);
/// `values(axis)` gives its contact force (a contacting axis) or position.
fn limit_cycles_in_tail(start_s: f64, roles: [AxisRole; 3], values: impl Fn(usize) -> Vec<f64>) -> Vec<Finding> {
    let mut findings = Vec::new();
    for axis in 0..3 {
        let values = values(axis);
        let (band, what) = match roles[axis] {
            AxisRole::Contacting => {
                let mean = values.iter().sum::<f64>() / values.len() as f64;
                (
                    LIMIT_CYCLE_FORCE_BAND_N.max(metrics::OSCILLATION_BAND * mean),
                    "contact force",
                )
            }
            AxisRole::PositionMaintaining => (LIMIT_CYCLE_POSITION_BAND_M, "position"),
        };
        if let Some(amplitude) = undamped_oscillation(&values, band) {
            let unit = if what == "position" { "mm" } else { "N" };
            let shown = if what == "position" { amplitude * 1e3 } else { amplitude };
            findings.push(Finding {
                time_s: start_s,
                kind: FindingKind::LimitCycle,
                detail: format!(
                    "{what} on {} oscillates without decay (amplitude {shown:.3} {unit} over the last {LIMIT_CYCLE_WINDOW_S} s)",
                    AXIS_NAMES[axis]
                ),
            });
        }
    }
    findings
}

/// Periodic oscillations of at least [`SUSTAINED_OSCILLATION_FORCE_N`] or
/// [`SUSTAINED_OSCILLATION_POSITION_M`] peak to peak in both halves of a second of an AutM window
/// (which starts at `start_s`), the second half at least [`LIMIT_CYCLE_MIN_AMPLITUDE_RATIO`] of
/// the first; `values(axis)` as for [`limit_cycles_in_tail`].
fn sustained_oscillations(
    start_s: f64,
    roles: [AxisRole; 3],
    source: SignalSource,
    dt_s: f64,
    values: impl Fn(usize) -> Vec<f64>,
) -> Vec<Oscillation> {
    let mut found = Vec::new();
    for axis in 0..3 {
        let (quantity, least, unit, scale) = match roles[axis] {
            AxisRole::Contacting => ("contact force", SUSTAINED_OSCILLATION_FORCE_N, "N", 1.0),
            AxisRole::PositionMaintaining => ("position", SUSTAINED_OSCILLATION_POSITION_M, "mm", 1e3),
        };
        let values = values(axis);
        // The least-squares line of a signal within a band of width w spans at most 1.5 w, so
        // the detrended residual's peak to peak is at most 2.5 w: a stretch below this needs no
        // search (the search is most of a run's cost otherwise).
        let (lo, hi) = values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
        if 2.5 * (hi - lo) < least {
            continue;
        }
        let Some(periodic) = metrics::periodic_oscillation(&values, dt_s) else {
            continue;
        };
        // Decaying to less than half within half a second is a ring that dies out, as for a
        // limit cycle.
        if periodic.sustained_peak_to_peak < least || periodic.second_half_ratio < LIMIT_CYCLE_MIN_AMPLITUDE_RATIO {
            continue;
        }
        found.push(Oscillation {
            time_s: start_s,
            axis: AXIS_NAMES[axis],
            quantity,
            source,
            frequency_hz: periodic.frequency_hz,
            peak_to_peak: periodic.sustained_peak_to_peak,
            detail: format!(
                "{quantity} on {} oscillates at {:.1} Hz, {:.3} {unit} peak to peak ({}, over {LIMIT_CYCLE_WINDOW_S} s)",
                AXIS_NAMES[axis],
                periodic.frequency_hz,
                periodic.sustained_peak_to_peak * scale,
                match source {
                    SignalSource::Truth => "simulated truth",
                    SignalSource::Estimate => "controller estimate",
                },
            ),
        });
    }
    found
}

/// The targets of a settled AutM window opened at `switch_time_s`, from its last second
/// (`tail`): the mean true value against the target, with the estimate's mean beside it. Without
/// the truth in every sample of the stretch a check is not met or missed but unknown.
fn target_checks(
    switch_time_s: f64,
    roles: [AxisRole; 3],
    tail: &std::collections::VecDeque<TailRow>,
) -> Vec<TargetCheck> {
    let n = tail.len() as f64;
    let mean = |f: &dyn Fn(&TailRow) -> f64| tail.iter().map(f).sum::<f64>() / n;
    let all_truth = tail.iter().all(|row| row.has_truth);
    let (truth_index, estimate_index) = (0, 1);
    (0..3)
        .map(|axis| {
            let target = mean(&|row| row.targets[axis]);
            let estimate = mean(&|row| row.values[estimate_index][axis]);
            let truth = all_truth.then(|| mean(&|row| row.values[truth_index][axis]));
            let (quantity, tolerance) = match roles[axis] {
                AxisRole::Contacting => ("contact force", force_tolerance_n(target)),
                AxisRole::PositionMaintaining => ("position", ON_TARGET_POSITION_M),
            };
            let met = truth.map(|t| (t - target).abs() <= tolerance);
            TargetCheck {
                switch_time_s,
                axis: AXIS_NAMES[axis],
                quantity,
                target,
                estimate,
                truth,
                tolerance,
                met,
                detail: target_detail(axis, roles[axis], target, estimate, truth, tolerance),
            }
        })
        .collect()
}

/// "contact force on z off target: the controller believes 55.1 N; the part gets 150.2 N
/// (F_d 55.0 N, tolerance ±2.8 N)".
fn target_detail(
    axis: usize,
    role: AxisRole,
    target: f64,
    estimate: f64,
    truth: Option<f64>,
    tolerance: f64,
) -> String {
    let (quantity, unit, scale, symbol) = match role {
        AxisRole::Contacting => ("contact force", "N", 1.0, "F_d"),
        AxisRole::PositionMaintaining => ("position", "mm", 1e3, "x_d"),
    };
    let verdict = match truth.map(|t| (t - target).abs() <= tolerance) {
        Some(true) => "on target",
        Some(false) => "off target",
        None => "on target unknown",
    };
    let part = truth.map_or("the part's is not known (no truth)".to_string(), |t| {
        format!("the part gets {:.3} {unit}", t * scale)
    });
    format!(
        "{quantity} on {} {verdict}: the controller believes {:.3} {unit}; {part} ({symbol} {:.3} {unit}, tolerance ±{:.3} {unit})",
        AXIS_NAMES[axis],
        estimate * scale,
        target * scale,
        tolerance * scale,
    )
}

/// The amplitude of an oscillation in `values` (a signal swinging through ±`band` about its mean at
/// least [`LIMIT_CYCLE_MIN_SWINGS`] times whose second half is not much smaller than its first),
/// or `None`.
pub fn undamped_oscillation(values: &[f64], band: f64) -> Option<f64> {
    let n = values.len();
    if n < 8 {
        return None;
    }
    // About the mean: a monotone drift crosses it once, so it never counts as swings.
    let mean = values.iter().sum::<f64>() / n as f64;
    let residual = |i: usize| values[i] - mean;
    let swings = metrics::count_swings((0..n).map(residual), 0.0, band);
    if swings < LIMIT_CYCLE_MIN_SWINGS {
        return None;
    }
    let amplitude = |range: std::ops::Range<usize>| range.map(|i| residual(i).abs()).fold(0.0, f64::max);
    let (first, second) = (amplitude(0..n / 2), amplitude(n / 2..n));
    (second >= LIMIT_CYCLE_MIN_AMPLITUDE_RATIO * first).then_some(second)
}

/// Every switch press of the scenario must be followed by a switch of the loop (`switch_times`,
/// in a run whose last sample is at `end_s`).
fn switches_not_taken(switch_times: &[f64], end_s: f64, expected: &Expectations) -> Vec<Finding> {
    let mut taken = switch_times.iter().peekable();
    let mut findings = Vec::new();
    for &press in &expected.switch_presses_s {
        // Presses after the run's end (or within the loop's reaction time of it) cannot be judged.
        if press + SWITCH_TAKE_EFFECT_S > end_s {
            continue;
        }
        while taken.next_if(|&&t| t < press - SWITCH_TAKE_EFFECT_S).is_some() {}
        match taken.peek() {
            Some(&&t) if t <= press + SWITCH_TAKE_EFFECT_S => {
                taken.next();
            }
            _ => findings.push(Finding {
                time_s: press,
                kind: FindingKind::SwitchNotTaken,
                detail: format!(
                    "the switch pressed at {press:.3} s did not take effect within {SWITCH_TAKE_EFFECT_S} s"
                ),
            }),
        }
    }
    findings
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine(n: usize, amplitude: impl Fn(f64) -> f64) -> Vec<f64> {
        (0..n)
            .map(|i| {
                let t = i as f64 * 0.002;
                10.0 + amplitude(t) * (std::f64::consts::TAU * 5.0 * t).sin()
            })
            .collect()
    }

    #[test]
    fn a_sustained_oscillation_is_a_limit_cycle_and_a_decaying_one_is_not() {
        let sustained = sine(500, |_| 1.0);
        let a = undamped_oscillation(&sustained, 0.5);
        assert!(a.is_some_and(|a| (a - 1.0).abs() < 0.01), "{a:?}");
        let decaying = sine(500, |t| 2.0 * (-4.0 * t).exp());
        assert_eq!(undamped_oscillation(&decaying, 0.1), None);
        let inside_the_band = sine(500, |_| 0.4);
        assert_eq!(undamped_oscillation(&inside_the_band, 0.5), None);
    }

    #[test]
    fn a_slow_drift_is_no_oscillation() {
        let ramp: Vec<f64> = (0..500).map(|i| i as f64 * 0.01).collect();
        assert_eq!(undamped_oscillation(&ramp, 0.5), None);
    }
}
