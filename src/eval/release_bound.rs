//! The part of a handover's force drop that no controller of this gantry can avoid.
//!
//! When the operator lets go in AutM, the robot must take over the force the hand took away. It
//! learns of the release through the wrist F/T sensor (its own first-order filter, time constant
//! `1 / (2π f_c)`), and the torque it computes from a reading acts `d` samples later
//! (`plant.actuation_delay_samples`) and is held for one sample. So the force acting on the tool
//! at time `t` can follow the hand only as it was at `t − τ` at best, with
//!
//! `τ = 1 / (2π f_c) + (d + 1) T`,
//!
//! and whatever the hand let go in the last `τ` is missing from the contact. On a stiff,
//! friction-free contact the part gets that deficit; stiction or a soft contact absorb part of it.
//! The largest such deficit after a switch to AutM,
//!
//! `D_lat = max_t [ P(t − τ) − P(t) ]`,   P = the hand's press along the contacting axis,
//!
//! is the drop the ≤ 1 N handover target cannot beat without predicting the hand (docs/operators.md
//! shows it against the extended scheme's drop over the population). It is taken from the
//! simulated truth (the force the hand really applied), so it exists only in simulation.

use crate::common::axes::AxisRole;
use crate::control::Mode;
use crate::host::control_loop::Sample;
use crate::params::ControllerParams;
use crate::sim::plant::PlantParams;

/// Samples of hand force kept to look `τ` back: enough for a latency of 62 samples.
const HISTORY_LEN: usize = 64;

/// τ, the sensing-to-acting latency of a gantry and its controller (see the module's text).
pub fn release_latency_s(plant: &PlantParams, sample_time_s: f64) -> f64 {
    let sensor_lag_s = 1.0 / (std::f64::consts::TAU * plant.sensor.filter_cutoff_hz);
    sensor_lag_s + (f64::from(plant.actuation_delay_samples) + 1.0) * sample_time_s
}

/// D_lat of a run, computed as its samples arrive, with a fixed history (no allocation).
#[derive(Clone, Debug)]
pub struct ReleaseBoundMeter {
    latency_s: f64,
    /// τ in samples, split into whole samples and the fraction between two (fixed for a run).
    latency_whole_samples: usize,
    latency_fraction: f64,
    /// The contacting axis (the first one with that role), or `None` when there is none.
    axis: Option<usize>,
    /// The hand's force on that axis, newest at `head`.
    history_n: [f64; HISTORY_LEN],
    head: usize,
    filled: usize,
    /// Sign of the press at the switch: +1 or −1 (the press is `sign · F_h`).
    press_sign: Option<f64>,
    largest_deficit_n: Option<f64>,
}

impl ReleaseBoundMeter {
    pub fn new(params: &ControllerParams, plant: &PlantParams) -> Self {
        let max_latency_s = (HISTORY_LEN - 2) as f64 * params.sample_time_s;
        let latency_s = release_latency_s(plant, params.sample_time_s).min(max_latency_s);
        let back = latency_s / params.sample_time_s;
        Self {
            latency_s,
            latency_whole_samples: back.floor() as usize,
            latency_fraction: back - back.floor(),
            axis: params
                .transition
                .axis_roles
                .iter()
                .position(|role| *role == AxisRole::Contacting),
            history_n: [0.0; HISTORY_LEN],
            head: 0,
            filled: 0,
            press_sign: None,
            largest_deficit_n: None,
        }
    }

    /// Adds the next sample (ignored without truth).
    #[inline(always)]
    pub fn push(&mut self, sample: &Sample) {
        let (Some(axis), Some(truth)) = (self.axis, sample.truth.as_ref()) else {
            return;
        };
        let force_n = truth.human_force_n[axis];
        self.head = (self.head + 1) % HISTORY_LEN;
        self.history_n[self.head] = force_n;
        self.filled = (self.filled + 1).min(HISTORY_LEN);
        let d = &sample.controller;
        if d.switched && d.target_mode == Mode::Autonomous {
            self.press_sign = Some(if force_n < 0.0 { -1.0 } else { 1.0 });
        }
        if let (Some(sign), Some(earlier_n)) = (self.press_sign, self.force_latency_ago_n()) {
            let deficit_n = sign * (earlier_n - force_n);
            self.largest_deficit_n = Some(self.largest_deficit_n.map_or(deficit_n, |d| d.max(deficit_n)));
        }
    }

    /// The hand's force `τ` before the newest sample, interpolated between samples.
    fn force_latency_ago_n(&self) -> Option<f64> {
        let (whole, fraction) = (self.latency_whole_samples, self.latency_fraction);
        if whole + 1 >= self.filled {
            return None;
        }
        let at = |k: usize| self.history_n[(self.head + HISTORY_LEN - k) % HISTORY_LEN];
        Some(at(whole) * (1.0 - fraction) + at(whole + 1) * fraction)
    }

    /// τ used, s.
    pub fn latency_s(&self) -> f64 {
        self.latency_s
    }

    /// D_lat in N: `None` without truth or without a switch to AutM.
    pub fn finish(&self) -> Option<f64> {
        self.largest_deficit_n.map(|d| d.max(0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::common::axes::Axes;
    use crate::common::signals::PlantTruth;
    use crate::params::Preset;

    fn sample(time_s: f64, hand_z_n: f64, switched: bool) -> Sample {
        let mut s = Sample {
            time_s,
            measurement: Default::default(),
            controller: Default::default(),
            truth: Some(PlantTruth {
                human_force_n: Axes::new(0.0, 0.0, hand_z_n),
                ..Default::default()
            }),
            fault: None,
        };
        s.controller.switched = switched;
        s.controller.target_mode = if switched { Mode::Autonomous } else { Mode::Augmentation };
        s
    }

    #[test]
    fn a_linear_release_leaves_its_rate_times_the_latency() {
        let params = Preset::paper().controller;
        let plant = PlantParams::default();
        let mut meter = ReleaseBoundMeter::new(&params, &plant);
        let tau = meter.latency_s();
        // 1 + 1 samples of 2 ms and a 200 Hz sensor: 4.80 ms.
        assert!((tau - (0.004 + 1.0 / (std::f64::consts::TAU * 200.0))).abs() < 1e-12);
        let (press_n, release_s, dt) = (-20.0, 0.1, params.sample_time_s);
        for k in 0..200 {
            let t = k as f64 * dt;
            let released = ((t - 0.1) / release_s).clamp(0.0, 1.0);
            meter.push(&sample(t, press_n * (1.0 - released), k == 10));
        }
        let expected = 20.0 / release_s * tau;
        let got = meter.finish().unwrap();
        assert!((got - expected).abs() < 1e-9, "{got} vs {expected}");
    }

    #[test]
    fn a_hand_that_holds_on_leaves_nothing_and_a_run_without_truth_has_no_bound() {
        let params = Preset::paper().controller;
        let mut meter = ReleaseBoundMeter::new(&params, &PlantParams::default());
        for k in 0..100 {
            meter.push(&sample(k as f64 * 0.002, -18.0, k == 5));
        }
        assert_eq!(meter.finish(), Some(0.0));
        let mut blind = ReleaseBoundMeter::new(&params, &PlantParams::default());
        let mut s = sample(0.0, -18.0, true);
        s.truth = None;
        blind.push(&s);
        assert_eq!(blind.finish(), None);
    }
}
