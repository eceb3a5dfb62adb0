//! The smoothing factor of a sampled first-order low-pass, y += (u − y)(1 − e^(−ωT)), worked
//! out again only when ωT changes.
//!
//! The controller's filters (the F_h conditioning, the observer's lag of F_h) and the simulated
//! F/T sensor's run every sample with a cutoff and a period that change only on an edit; the
//! controller's exponentials were a tenth of its step. The factor is the same number either
//! way: it is recomputed, not approximated, whenever its argument differs from the last one.

/// 1 − e^(−a) for the last argument a = ω T it was asked for.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SmoothingFactor {
    argument: f64,
    factor: f64,
}

impl SmoothingFactor {
    /// 1 − e^(−`argument`), with `argument` = ω T ≥ 0 (a cutoff in rad/s times the sample time).
    #[inline]
    pub fn of(&mut self, argument: f64) -> f64 {
        // A NaN argument never equals the last one: it is recomputed (to NaN) every time.
        if argument != self.argument {
            self.argument = argument;
            self.factor = 1.0 - (-argument).exp();
        }
        self.factor
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_factor_is_the_exponential_s_whatever_the_order_of_the_arguments() {
        let mut memo = SmoothingFactor::default();
        for argument in [0.0, 0.0628, 0.0628, 1.5, 0.0628, 0.0, 40.0, 1e-12] {
            assert_eq!(memo.of(argument), 1.0 - (-argument).exp(), "{argument}");
        }
        assert!(memo.of(f64::NAN).is_nan());
        assert_eq!(memo.of(0.5), 1.0 - (-0.5_f64).exp());
    }
}
