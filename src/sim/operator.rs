//! The scripted operator: a human model for repeatable runs.
//!
//! The hand is a spring-damper between a hand reference point and the holder ([`HandInput`]).
//! The script moves the reference along minimum-jerk paths, or regulates the press force the
//! operator reads on the F/T display (as the paper's operator did, looking at F_h on a monitor),
//! with a reaction delay. It presses the mode switch, lets go as a force ramp over a release
//! time, and grabs the holder again.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::common::axes::{Axes, AxisName};
use crate::common::signals::HandInput;

/// One timed action of the operator's script.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "action", rename_all = "snake_case", deny_unknown_fields)]
pub enum OperatorAction {
    /// Move the hand along `axis` to `to_m` over `duration_s` (minimum jerk). Ends a press on that axis.
    Move {
        at_s: f64,
        axis: AxisName,
        to_m: f64,
        duration_s: f64,
    },
    /// Lift the holder by `by_m` along `axis` over `duration_s` (minimum jerk), as hard as it
    /// takes: unlike [`OperatorAction::Move`], which moves the hand, the operator watches the
    /// holder and keeps raising the hand while the holder lags the path (a heavy tool is lifted
    /// until it comes up, not by a fixed hand stroke). Ends a press on that axis.
    Lift {
        at_s: f64,
        axis: AxisName,
        by_m: f64,
        duration_s: f64,
    },
    /// Press toward −`axis` and regulate the read force to `force_n`, reached over `ramp_s`.
    Press {
        at_s: f64,
        axis: AxisName,
        force_n: f64,
        ramp_s: f64,
    },
    /// Press the mode switch. With `release`, let go once the reaction delay has passed.
    Switch {
        at_s: f64,
        #[serde(default)]
        release: bool,
    },
    /// Press the payload-tare button (with the tool in free space).
    Tare { at_s: f64 },
    /// Let go of the holder, the force fading over the release time.
    Release { at_s: f64 },
    /// Take hold of the holder again, the grip building up over the release time.
    Grab { at_s: f64 },
}

impl OperatorAction {
    pub fn at_s(&self) -> f64 {
        match *self {
            OperatorAction::Move { at_s, .. }
            | OperatorAction::Lift { at_s, .. }
            | OperatorAction::Press { at_s, .. }
            | OperatorAction::Switch { at_s, .. }
            | OperatorAction::Tare { at_s }
            | OperatorAction::Release { at_s }
            | OperatorAction::Grab { at_s } => at_s,
        }
    }
}

/// The operator's body and habits, and the script.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorScript {
    /// Stiffness of the arm holding the holder.
    pub hand_stiffness_n_per_m: f64,
    /// Damping of the arm.
    pub hand_damping_ns_per_m: f64,
    /// Largest force the arm applies.
    pub max_force_n: f64,
    /// Delay between what happens and the operator's reaction (press regulation, release after a switch).
    pub reaction_delay_s: f64,
    /// Time over which the hand force fades on release (and builds up on a grab).
    pub release_time_s: f64,
    /// Hand speed per newton of press-force error while regulating.
    pub press_gain_m_per_s_per_n: f64,
    /// Fastest the hand moves while regulating a press.
    pub max_hand_speed_m_per_s: f64,
    /// Whether the hand holds the holder at the start.
    pub holding_at_start: bool,
    /// How the grip fades over the release time (and builds up on a grab); linear by default.
    #[serde(default)]
    pub release_shape: ReleaseShape,
    /// How far the hand's reference point moves, per axis, while it lets go (the small motion of
    /// an opening hand), reached at the end of the release along the release's shape; within
    /// ±[`MAX_RELEASE_DRIFT_M`]. Zero by default.
    #[serde(default = "Axes::zeros")]
    pub release_drift_m: Axes,
    /// The timed actions, in any order.
    pub actions: Vec<OperatorAction>,
}

/// How the hand's grip fades as it lets go: engagement 1 → 0 over the release time `T` as a
/// function of the fraction `s = t / T` (a grab builds up along the mirror image).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReleaseShape {
    /// 1 − s: a constant rate of release, the fastest start.
    #[default]
    Linear,
    /// 1 − (10 s³ − 15 s⁴ + 6 s⁵): the smooth opening of a practised hand, slow at both ends
    /// (Flash & Hogan 1985).
    MinimumJerk,
    /// (e^(−3 s) − e^(−3)) / (1 − e^(−3)): most of the force gone early (95 % of the first-order
    /// fall in the first third), as when a hand snaps open and then lifts off.
    Exponential,
}

impl ReleaseShape {
    /// The grip left at fraction `s` of the release (clamped to 0 ..= 1): 1 at the start, 0 at the end.
    pub fn engagement(self, fraction: f64) -> f64 {
        let s = fraction.clamp(0.0, 1.0);
        match self {
            ReleaseShape::Linear => 1.0 - s,
            ReleaseShape::MinimumJerk => 1.0 - minimum_jerk(s),
            ReleaseShape::Exponential => {
                let end = (-3.0f64).exp();
                ((-3.0 * s).exp() - end) / (1.0 - end)
            }
        }
    }

    /// The grip built up at fraction `s` of a grab (clamped to 0 ..= 1): 0 at the start, 1 at
    /// the end, the release's mirror image.
    pub fn grip_built(self, fraction: f64) -> f64 {
        let s = fraction.clamp(0.0, 1.0);
        match self {
            ReleaseShape::Linear => s,
            ReleaseShape::MinimumJerk => minimum_jerk(s),
            ReleaseShape::Exponential => 1.0 - self.engagement(s),
        }
    }
}

/// Largest hand motion while letting go, per axis: a hand opening moves by millimetres, not
/// centimetres.
pub const MAX_RELEASE_DRIFT_M: f64 = 0.02;

/// A scripted action the machine cannot carry out: the field, its value with unit, and the rule.
#[derive(Clone, Debug, PartialEq, Error)]
#[error("{field} = {value:?} {unit} {rule}")]
pub struct ActionError {
    /// The path of the field in the scenario, e.g. `operator.actions[2].to_m`.
    pub field: String,
    pub value: f64,
    pub unit: &'static str,
    pub rule: String,
}

/// Longest time an action may last or start after the run's start (a day, the longest run).
pub const MAX_ACTION_TIME_S: f64 = 24.0 * 3600.0;

impl OperatorScript {
    /// Checks every scripted action against the machine it will drive: times and durations
    /// finite and within a day, a press the arm can apply (0 ..= `max_force_n`), a move that
    /// ends inside the travel, a lift within it. Returns the offending field, its value and the
    /// rule it breaks.
    pub fn validate_actions(&self, travel_min_m: &Axes, travel_max_m: &Axes) -> Result<(), ActionError> {
        // The hand's drift belongs to its habits, but is checked here, beside the other limits
        // of what the hand can do that the scenario's range table does not hold.
        for (axis, name) in crate::common::axes::AXIS_NAMES.iter().enumerate() {
            let drift = self.release_drift_m[axis];
            if !(drift.is_finite() && drift.abs() <= MAX_RELEASE_DRIFT_M) {
                return Err(ActionError {
                    field: format!("operator.release_drift_m.{name}"),
                    value: drift,
                    unit: "m",
                    rule: format!("must lie in -{MAX_RELEASE_DRIFT_M} ..= {MAX_RELEASE_DRIFT_M} m"),
                });
            }
        }
        for (index, action) in self.actions.iter().enumerate() {
            self.validate_action(index, action, travel_min_m, travel_max_m)?;
        }
        Ok(())
    }

    /// The checks of [`validate_actions`](Self::validate_actions) for the `index`-th action.
    fn validate_action(
        &self,
        index: usize,
        action: &OperatorAction,
        travel_min_m: &Axes,
        travel_max_m: &Axes,
    ) -> Result<(), ActionError> {
        let time = |field: String, value: f64| {
            if value.is_finite() && (0.0..=MAX_ACTION_TIME_S).contains(&value) {
                Ok(())
            } else {
                Err(ActionError {
                    field,
                    value,
                    unit: "s",
                    rule: format!("must be a time in 0 ..= {MAX_ACTION_TIME_S} s"),
                })
            }
        };
        let field = |name: &str| format!("operator.actions[{index}].{name}");
        let axis_name = |axis: AxisName| crate::common::axes::AXIS_NAMES[axis.index()];
        time(field("at_s"), action.at_s())?;
        match *action {
            OperatorAction::Move {
                axis, to_m, duration_s, ..
            } => {
                time(field("duration_s"), duration_s)?;
                let (min, max) = (travel_min_m[axis.index()], travel_max_m[axis.index()]);
                if !(to_m.is_finite() && (min..=max).contains(&to_m)) {
                    return Err(ActionError {
                        field: field("to_m"),
                        value: to_m,
                        unit: "m",
                        rule: format!("is outside the travel of axis {}, {min} ..= {max} m", axis_name(axis)),
                    });
                }
            }
            OperatorAction::Lift {
                axis, by_m, duration_s, ..
            } => {
                time(field("duration_s"), duration_s)?;
                let travel = travel_max_m[axis.index()] - travel_min_m[axis.index()];
                if !(by_m.is_finite() && by_m.abs() <= travel) {
                    return Err(ActionError {
                        field: field("by_m"),
                        value: by_m,
                        unit: "m",
                        rule: format!("must lie within ±{travel} m, the travel of axis {}", axis_name(axis)),
                    });
                }
            }
            OperatorAction::Press { force_n, ramp_s, .. } => {
                time(field("ramp_s"), ramp_s)?;
                if !(force_n.is_finite() && (0.0..=self.max_force_n).contains(&force_n)) {
                    return Err(ActionError {
                        field: field("force_n"),
                        value: force_n,
                        unit: "N",
                        rule: format!(
                            "must lie in 0 ..= {} N (operator.max_force_n, what the arm can apply)",
                            self.max_force_n
                        ),
                    });
                }
            }
            OperatorAction::Switch { .. }
            | OperatorAction::Tare { .. }
            | OperatorAction::Release { .. }
            | OperatorAction::Grab { .. } => {}
        }
        Ok(())
    }
}

/// Longest reaction delay the operator model supports.
pub const MAX_REACTION_DELAY_S: f64 = 1.0;

#[derive(Clone, Copy, Debug, Default, PartialEq)]
enum AxisGoal {
    #[default]
    Hold,
    Move {
        from_m: f64,
        to_m: f64,
        start_s: f64,
        duration_s: f64,
    },
    Press {
        target_n: f64,
        start_s: f64,
        ramp_s: f64,
        start_force_n: f64,
    },
    /// The holder's path from where it was at the start: the hand follows it in closed loop.
    Lift {
        from_m: f64,
        by_m: f64,
        start_s: f64,
        duration_s: f64,
    },
}

/// How fast a lifting operator closes the gap between the holder and the path they mean it to
/// follow, 1/s: the hand's reference rises by this fraction of the gap per second on top of the
/// path's own speed. 10 /s closes a gap within a few tenths of a second, the pace of a hand
/// that feels the tool come up (and well inside the loop's own bandwidth).
pub const LIFT_TRACKING_GAIN_PER_S: f64 = 10.0;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Grip {
    Holding,
    /// Letting go since `start_s`; the hand's drift added to its reference so far.
    Releasing {
        start_s: f64,
        drift_applied_m: Axes,
    },
    Released,
    Grabbing {
        start_s: f64,
    },
}

/// The operator's state while a script plays.
#[derive(Clone, Debug)]
pub struct ScriptedOperator {
    script: OperatorScript,
    next_action: usize,
    goals: [AxisGoal; 3],
    reference_m: Axes,
    reference_velocity_m_per_s: Axes,
    grip: Grip,
    pending_release_s: Option<f64>,
    perceived_force_history: Vec<Axes>,
    history_head: usize,
    switch_pressed: bool,
    tare_pressed: bool,
}

fn minimum_jerk(fraction: f64) -> f64 {
    let s = fraction.clamp(0.0, 1.0);
    s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
}

impl ScriptedOperator {
    /// Prepares the script (sorted by time); the hand starts at `holder_position_m`. This is the
    /// only place that allocates.
    pub fn new(mut script: OperatorScript, holder_position_m: Axes, sample_time_s: f64) -> Self {
        script.actions.sort_by(|a, b| a.at_s().total_cmp(&b.at_s()));
        let delay_samples = (script.reaction_delay_s.clamp(0.0, MAX_REACTION_DELAY_S) / sample_time_s).round() as usize;
        let grip = if script.holding_at_start {
            Grip::Holding
        } else {
            Grip::Released
        };
        Self {
            script,
            next_action: 0,
            goals: [AxisGoal::Hold; 3],
            reference_m: holder_position_m,
            reference_velocity_m_per_s: Axes::zeros(),
            grip,
            pending_release_s: None,
            perceived_force_history: vec![Axes::zeros(); delay_samples + 1],
            history_head: 0,
            switch_pressed: false,
            tare_pressed: false,
        }
    }

    pub fn script(&self) -> &OperatorScript {
        &self.script
    }

    /// Level of the mode switch under the operator's finger this sample.
    pub fn switch_pressed(&self) -> bool {
        self.switch_pressed
    }

    /// Level of the payload-tare button under the operator's finger this sample.
    pub fn tare_pressed(&self) -> bool {
        self.tare_pressed
    }

    /// Advances the operator by one sample. `displayed_force_n` is the F/T reading the operator
    /// watches; `holder_position_m` is where the holder is. Returns the hand as the plant feels it.
    // Runs every sample inside the control loop: nothing here allocates (tests/no_allocation.rs).
    pub fn step(&mut self, time_s: f64, dt_s: f64, displayed_force_n: &Axes, holder_position_m: &Axes) -> HandInput {
        let perceived = self.perceive(displayed_force_n);
        self.switch_pressed = false;
        self.tare_pressed = false;
        self.start_due_actions(time_s, &perceived, holder_position_m);
        let previous = self.reference_m;
        self.follow_goals(time_s, dt_s, &perceived, holder_position_m);
        self.reference_velocity_m_per_s = (self.reference_m - previous) / dt_s;
        let engagement = self.advance_grip(time_s, dt_s);
        if engagement == 0.0 {
            // An open hand has no reference of its own: it rests where the holder is.
            self.reference_m = *holder_position_m;
            self.reference_velocity_m_per_s = Axes::zeros();
        }
        HandInput {
            reference_position_m: self.reference_m,
            reference_velocity_m_per_s: self.reference_velocity_m_per_s,
            engagement,
            stiffness_n_per_m: self.script.hand_stiffness_n_per_m,
            damping_ns_per_m: self.script.hand_damping_ns_per_m,
            max_force_n: self.script.max_force_n,
        }
    }

    /// Records this sample's displayed force and returns the one the operator perceives now:
    /// the oldest reading the history holds (the operator's reaction delay).
    fn perceive(&mut self, displayed_force_n: &Axes) -> Axes {
        let history_len = self.perceived_force_history.len();
        self.perceived_force_history[self.history_head] = *displayed_force_n;
        self.history_head = (self.history_head + 1) % history_len;
        self.perceived_force_history[self.history_head % history_len]
    }

    /// Begins every scripted action due by `time_s`, then starts the release whose time has come.
    fn start_due_actions(&mut self, time_s: f64, perceived: &Axes, holder_position_m: &Axes) {
        while let Some(action) = self.script.actions.get(self.next_action).copied() {
            if action.at_s() > time_s {
                break;
            }
            self.next_action += 1;
            self.begin(action, time_s, perceived, holder_position_m);
        }
        if let Some(release_s) = self.pending_release_s
            && time_s >= release_s
        {
            self.pending_release_s = None;
            self.grip = Grip::Releasing {
                start_s: time_s,
                drift_applied_m: Axes::zeros(),
            };
        }
    }

    /// Moves each axis's reference toward its goal: held, along a minimum-jerk move, or pushed
    /// at a speed proportional to the perceived force error while pressing, or raised along a
    /// lift's path plus the holder's lag behind it.
    fn follow_goals(&mut self, time_s: f64, dt_s: f64, perceived: &Axes, holder_position_m: &Axes) {
        for axis in 0..3 {
            self.reference_m[axis] = match self.goals[axis] {
                AxisGoal::Hold => self.reference_m[axis],
                AxisGoal::Move {
                    from_m,
                    to_m,
                    start_s,
                    duration_s,
                } => from_m + (to_m - from_m) * minimum_jerk((time_s - start_s) / duration_s.max(dt_s)),
                AxisGoal::Press {
                    target_n,
                    start_s,
                    ramp_s,
                    start_force_n,
                } => {
                    let ramp = ((time_s - start_s) / ramp_s.max(dt_s)).clamp(0.0, 1.0);
                    let wanted = -(start_force_n + (target_n - start_force_n) * ramp);
                    let speed = (self.script.press_gain_m_per_s_per_n * (wanted - perceived[axis]))
                        .clamp(-self.script.max_hand_speed_m_per_s, self.script.max_hand_speed_m_per_s);
                    self.reference_m[axis] + speed * dt_s
                }
                AxisGoal::Lift {
                    from_m,
                    by_m,
                    start_s,
                    duration_s,
                } => {
                    let path = |t: f64| from_m + by_m * minimum_jerk((t - start_s) / duration_s.max(dt_s));
                    let path_speed = (path(time_s) - path(time_s - dt_s)) / dt_s;
                    let speed = (path_speed + LIFT_TRACKING_GAIN_PER_S * (path(time_s) - holder_position_m[axis]))
                        .clamp(-self.script.max_hand_speed_m_per_s, self.script.max_hand_speed_m_per_s);
                    self.reference_m[axis] + speed * dt_s
                }
            };
        }
    }

    /// Advances the grip (opening or closing along the release shape) and returns the hand's
    /// engagement this sample, 0 (open) to 1 (holding).
    fn advance_grip(&mut self, time_s: f64, dt_s: f64) -> f64 {
        match self.grip {
            Grip::Holding => 1.0,
            Grip::Released => 0.0,
            Grip::Releasing {
                start_s,
                drift_applied_m,
            } => {
                let fraction = (time_s - start_s) / self.script.release_time_s.max(dt_s);
                let e = self.script.release_shape.engagement(fraction);
                // The opening hand carries its reference point with it, along the same shape.
                let drift_m = self.script.release_drift_m * (1.0 - e);
                let step_m = drift_m - drift_applied_m;
                self.reference_m += step_m;
                self.reference_velocity_m_per_s += step_m / dt_s;
                self.grip = if fraction >= 1.0 {
                    Grip::Released
                } else {
                    Grip::Releasing {
                        start_s,
                        drift_applied_m: drift_m,
                    }
                };
                if fraction >= 1.0 { 0.0 } else { e }
            }
            Grip::Grabbing { start_s } => {
                let fraction = (time_s - start_s) / self.script.release_time_s.max(dt_s);
                if fraction >= 1.0 {
                    self.grip = Grip::Holding;
                }
                self.script.release_shape.grip_built(fraction)
            }
        }
    }

    fn begin(&mut self, action: OperatorAction, time_s: f64, perceived: &Axes, holder_position_m: &Axes) {
        match action {
            OperatorAction::Move {
                axis, to_m, duration_s, ..
            } => {
                let i = axis.index();
                self.goals[i] = AxisGoal::Move {
                    from_m: self.reference_m[i],
                    to_m,
                    start_s: time_s,
                    duration_s,
                };
            }
            OperatorAction::Lift {
                axis, by_m, duration_s, ..
            } => {
                let i = axis.index();
                self.goals[i] = AxisGoal::Lift {
                    from_m: holder_position_m[i],
                    by_m,
                    start_s: time_s,
                    duration_s,
                };
            }
            OperatorAction::Press {
                axis, force_n, ramp_s, ..
            } => {
                let i = axis.index();
                self.goals[i] = AxisGoal::Press {
                    target_n: force_n,
                    start_s: time_s,
                    ramp_s,
                    start_force_n: -perceived[i],
                };
            }
            OperatorAction::Switch { release, .. } => {
                self.switch_pressed = true;
                if release {
                    self.pending_release_s = Some(time_s + self.script.reaction_delay_s);
                }
            }
            OperatorAction::Tare { .. } => self.tare_pressed = true,
            OperatorAction::Release { .. } => {
                self.grip = Grip::Releasing {
                    start_s: time_s,
                    drift_applied_m: Axes::zeros(),
                }
            }
            OperatorAction::Grab { .. } => {
                self.reference_m = *holder_position_m;
                self.goals = [AxisGoal::Hold; 3];
                self.grip = Grip::Grabbing { start_s: time_s };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn script(actions: Vec<OperatorAction>) -> OperatorScript {
        OperatorScript {
            hand_stiffness_n_per_m: 800.0,
            hand_damping_ns_per_m: 40.0,
            max_force_n: 80.0,
            reaction_delay_s: 0.1,
            release_time_s: 0.3,
            press_gain_m_per_s_per_n: 0.002,
            max_hand_speed_m_per_s: 0.2,
            holding_at_start: true,
            release_shape: ReleaseShape::Linear,
            release_drift_m: Axes::zeros(),
            actions,
        }
    }

    #[test]
    fn a_move_follows_a_minimum_jerk_path_to_its_target() {
        let s = script(vec![OperatorAction::Move {
            at_s: 0.0,
            axis: AxisName::X,
            to_m: 0.1,
            duration_s: 1.0,
        }]);
        let mut op = ScriptedOperator::new(s, Axes::zeros(), 0.002);
        let mut hand = HandInput::RELEASED;
        for k in 0..=600 {
            hand = op.step(k as f64 * 0.002, 0.002, &Axes::zeros(), &Axes::zeros());
            if k == 250 {
                assert!(
                    (hand.reference_position_m.x - 0.05).abs() < 1e-3,
                    "half way at half time"
                );
            }
        }
        assert!((hand.reference_position_m.x - 0.1).abs() < 1e-12);
    }

    #[test]
    fn a_lift_keeps_raising_the_hand_while_the_holder_lags_and_stops_once_it_follows() {
        let lift = |holder: &dyn Fn(f64) -> f64| {
            let s = script(vec![OperatorAction::Lift {
                at_s: 0.0,
                axis: AxisName::Z,
                by_m: 0.02,
                duration_s: 0.4,
            }]);
            let mut op = ScriptedOperator::new(s, Axes::new(0.0, 0.0, 0.1), 0.002);
            let mut reference = 0.0;
            for k in 0..=500 {
                let t = k as f64 * 0.002;
                let z = Axes::new(0.0, 0.0, holder(t));
                reference = op.step(t, 0.002, &Axes::zeros(), &z).reference_position_m.z;
            }
            reference
        };
        // A holder that follows the path exactly: the hand moves as a Move would, by 2 cm.
        let follows = |t: f64| 0.1 + 0.02 * minimum_jerk(t / 0.4);
        assert!((lift(&follows) - 0.12).abs() < 1e-3, "{}", lift(&follows));
        // A holder that stays put (a tool too heavy to come up): the hand keeps rising, far past
        // the 2 cm of the path, at up to the hand's top speed.
        let stuck = lift(&|_| 0.1);
        assert!(stuck > 0.1 + 0.1, "{stuck}");
    }

    #[test]
    fn the_operator_lets_go_after_the_reaction_delay_over_the_release_time() {
        let s = script(vec![OperatorAction::Switch {
            at_s: 1.0,
            release: true,
        }]);
        let mut op = ScriptedOperator::new(s, Axes::zeros(), 0.002);
        let mut pressed = false;
        let mut engagement = Vec::new();
        for k in 0..800 {
            let t = k as f64 * 0.002;
            engagement.push((t, op.step(t, 0.002, &Axes::zeros(), &Axes::zeros()).engagement));
            pressed |= op.switch_pressed();
        }
        assert!(pressed);
        let at = |time: f64| engagement.iter().find(|(t, _)| *t >= time - 1e-9).unwrap().1;
        assert_eq!(at(1.09), 1.0, "still holding within the 0.1 s reaction delay");
        assert!(
            (at(1.25) - 0.5).abs() < 0.01,
            "half released half way through the release time: {}",
            at(1.25)
        );
        assert_eq!(at(1.41), 0.0);
    }
}
