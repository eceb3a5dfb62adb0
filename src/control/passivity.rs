//! A passivity observer (Hannaford and Ryu, 2002) over a sliding window, for the controller's
//! admittance port: the target force F_ta (eq. 9: the amplified human force, the latched desired
//! force and the estimated environment force, the inputs from the human and the environment) in,
//! the motion command ẋ_m out.
//!
//! Per sample, the energy the port dissipated is what flowed in, T F_ta ẋ_m, less what its storage
//! V_s (eq. 15) gained: eq. (17)'s W integrated over the sample. A passive element keeps the sum
//! of these over any window at or above zero once its storage is counted; below zero, the
//! controller put that much energy into the human and the environment beyond what they gave it.
//! The window is the last [`WINDOW_SAMPLES`] samples (1 s at the paper's 2 ms), so an old
//! dissipation cannot hide a new generation for ever, which a plain running sum would.

/// Samples in the sliding window.
pub const WINDOW_SAMPLES: usize = 500;

/// The observer's state: the per-sample dissipated energies of the window and their sum.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PassivityObserver {
    dissipated_j: [f64; WINDOW_SAMPLES],
    next: usize,
    /// Σ of `dissipated_j`, J.
    window_sum_j: f64,
    /// V_s at the end of the previous sample, J (0 before the first: the motion command starts
    /// at rest with x_d on it).
    previous_storage_j: f64,
}

impl Default for PassivityObserver {
    fn default() -> Self {
        Self {
            dissipated_j: [0.0; WINDOW_SAMPLES],
            next: 0,
            window_sum_j: 0.0,
            previous_storage_j: 0.0,
        }
    }
}

impl PassivityObserver {
    /// One sample: `power_in_w` is F_ta · ẋ_m over the sample (the power into the port, with ẋ_m
    /// the mean of its values at either end of the sample) and
    /// `storage_j` the port's V_s at its end. Returns the energy dissipated over the window, J
    /// (negative: generated).
    pub fn update(&mut self, power_in_w: f64, storage_j: f64, dt_s: f64) -> f64 {
        let stored_j = storage_j - self.previous_storage_j;
        self.previous_storage_j = storage_j;
        let dissipated = power_in_w * dt_s - stored_j;
        self.window_sum_j += dissipated - self.dissipated_j[self.next];
        self.dissipated_j[self.next] = dissipated;
        self.next = (self.next + 1) % WINDOW_SAMPLES;
        if self.next == 0 {
            // Re-sum once per window so that rounding cannot accumulate.
            self.window_sum_j = self.dissipated_j.iter().sum();
        }
        self.window_sum_j
    }

    /// The energy dissipated over the window, J (negative: generated).
    pub fn dissipated_j(&self) -> f64 {
        self.window_sum_j
    }

    /// The energy generated over the window, J: the dissipated energy's negative when below
    /// zero, else 0.
    pub fn generated_j(&self) -> f64 {
        (-self.window_sum_j).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.002;

    /// A mass m driven by a force f(t, v); the port is f → v, the storage ½ m v².
    fn drive(mass_kg: f64, force: impl Fn(f64, f64) -> f64, samples: usize) -> PassivityObserver {
        let mut observer = PassivityObserver::default();
        let mut v = 0.0_f64;
        for k in 0..samples {
            let f = force(k as f64 * DT, v);
            // Over the sample the port moves at the mean of its speeds at either end.
            let v_new = v + DT * f / mass_kg;
            observer.update(f * 0.5 * (v + v_new), 0.5 * mass_kg * v_new * v_new, DT);
            v = v_new;
        }
        observer
    }

    #[test]
    fn a_damper_dissipates_and_generates_nothing() {
        // The port is the damper's: f = b v, pushed along at 0.1 m/s, storage 0.
        let mut observer = PassivityObserver::default();
        let (b, v) = (200.0, 0.1);
        for _ in 0..WINDOW_SAMPLES * 2 {
            observer.update(b * v * v, 0.0, DT);
        }
        // A full window of b v² T: 200 · 0.01 · 1 s = 2 J, in joules.
        assert!(
            (observer.dissipated_j() - 2.0).abs() < 1e-9,
            "{}",
            observer.dissipated_j()
        );
        assert_eq!(observer.generated_j(), 0.0);
    }

    #[test]
    fn a_negative_damper_generates_b_v_squared_per_second() {
        let mut observer = PassivityObserver::default();
        let (b, v) = (-50.0, 0.2);
        for _ in 0..WINDOW_SAMPLES {
            observer.update(b * v * v, 0.0, DT);
        }
        let expected = 50.0 * 0.04 * WINDOW_SAMPLES as f64 * DT;
        assert!(
            (observer.generated_j() - expected).abs() < 1e-9,
            "{}",
            observer.generated_j()
        );
    }

    #[test]
    fn a_mass_that_stores_and_gives_back_generates_nothing_once_its_storage_is_counted() {
        // Pushed forward, then braked to rest: all energy in comes back out through the port.
        let observer = drive(
            5.0,
            |t, _| {
                if t < 0.3 {
                    10.0
                } else if t < 0.6 {
                    -10.0
                } else {
                    0.0
                }
            },
            400,
        );
        assert!(observer.dissipated_j().abs() < 1e-9, "{}", observer.dissipated_j());
        assert_eq!(observer.generated_j(), 0.0);
    }

    #[test]
    fn an_energy_source_inside_the_port_shows_as_generated_energy() {
        // The storage gains energy that never came through the port: 1 J appears from inside.
        let mut observer = PassivityObserver::default();
        observer.update(0.0, 0.0, DT);
        observer.update(0.0, 1.0, DT);
        assert!((observer.generated_j() - 1.0).abs() < 1e-12);
        // …and slides out of the window a window later.
        for _ in 0..WINDOW_SAMPLES {
            observer.update(0.0, 1.0, DT);
        }
        assert_eq!(observer.generated_j(), 0.0);
    }
}
