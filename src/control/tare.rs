//! The payload tare: the payload's weight, found while the operator moves the tool in free space,
//! so that it is not read as contact force (see [`PayloadTare`]).

/// Slowest vertical speed at which a tare sample counts: below it the carriage may be stuck, and
/// static friction then carries part of the payload's weight where the observer cannot see it.
pub const TARE_MIN_SPEED_M_PER_S: f64 = 0.005;
/// Largest commanded vertical acceleration at which a tare sample counts: the observer knows the
/// carriage's inertia but not the payload's, so an accelerating payload reads as m ẍ on top of
/// its weight (0.3 m/s² is 3 % of g).
pub const TARE_MAX_ACCELERATION_M_PER_S2: f64 = 0.3;

/// Longest a tare waits for the tool to move up and down before it gives up and says which way
/// it did not see: the shipped tare procedure takes under a second, and an operator told to lift
/// the tool and lower it does so in a few; ten seconds without both means it is not happening (a
/// tool that sags instead of lifting, an operator who did not hear).
pub const TARE_GIVE_UP_S: f64 = 10.0;

/// Time over which a new tare's weight is blended into F̂_en. Until a tare finishes the
/// operator carries the untared weight through the admittance (K_h F_h balances it, eq. 9);
/// removed at once, that weight would leave the operator's whole lifting force unbalanced and
/// the tool would jump up (with 6 kg on the tool the drive's 3 N·m was exceeded within a
/// sample). Over half a second, a few of the operator's reaction times, the hand eases off as
/// the tool gets lighter, as it does with any lift assist.
pub const TARE_BLEND_S: f64 = 0.5;

/// Why a tare ended without a new payload: the old tare stays.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TareFailure {
    /// Not enough samples moving up at the tare's speed and acceleration in AgM within
    /// [`TARE_GIVE_UP_S`] (half the tare time's worth).
    ToolDidNotMoveUp,
    /// Not enough moving down.
    ToolDidNotMoveDown,
    /// Neither.
    ToolDidNotMove,
}

impl TareFailure {
    /// In words, with what to do.
    pub fn reason(self) -> &'static str {
        match self {
            TareFailure::ToolDidNotMoveUp => "the tool did not move up: lift the tool and lower it",
            TareFailure::ToolDidNotMoveDown => "the tool did not move down: lift the tool and lower it",
            TareFailure::ToolDidNotMove => "the tool did not move: lift the tool and lower it",
        }
    }
}

/// The payload tare: the untared vertical F̂_en averaged while the tool moves in free space in
/// AgM (the observer's residual with the measured operator force removed, eq. 4), then
/// subtracted from F̂_en so that the payload's weight is not read as contact force.
///
/// While the tool slides, F̂_en is the payload's weight −m g plus the friction the observer's
/// model does not know, which points against the motion: one direction alone cannot tell the
/// two apart (on the shipped gantry the unknown friction is 3-6 N, the weight of half a kilogram
/// or more). So the tare averages the samples moving up and those moving down separately, half
/// the tare time each, and takes the mean of the two averages: a friction that is the same both
/// ways cancels, the weight stays. Samples at rest (the carriage may be stuck on static friction,
/// which hides the weight), at more than [`TARE_MAX_ACCELERATION_M_PER_S2`] or outside AgM do not
/// count: a tare asked for at rest waits until the operator has moved the tool up and down.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PayloadTare {
    /// The payload's force on the tool that is removed from F̂_en, N (−m g on the vertical axis).
    pub force_n: f64,
    /// Samples still to average in a tare under way, per direction (up, down).
    pub remaining_samples: [u32; 2],
    sum_n: [f64; 2],
    count: [u32; 2],
    /// Samples per direction of the tare under way.
    per_direction: u32,
    /// Samples left before a tare under way gives up.
    give_up_in_samples: u32,
    /// Why the latest tare gave up, if it did (cleared by the next request).
    pub failure: Option<TareFailure>,
    /// The force removed before the latest tare finished, N: blended out over [`TARE_BLEND_S`].
    blend_from_n: f64,
    /// Samples of the blend still to go, and its length.
    blend_left_samples: u32,
    blend_samples: u32,
}

/// Standard gravity, for reading a tared force as a mass.
pub(super) const STANDARD_GRAVITY_M_PER_S2: f64 = 9.80665;

/// What one sample offers a tare on the vertical axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TareSample {
    /// F̂_en before any tare, N.
    pub untared_environment_force_n: f64,
    /// Measured speed ẋ, m/s.
    pub velocity_m_per_s: f64,
    /// Commanded acceleration ẍ_m, m/s².
    pub command_acceleration_m_per_s2: f64,
    /// True in AgM with Φ = 0 (the operator drives; no latched contact force).
    pub augmentation: bool,
}

impl TareSample {
    /// Whether the sample shows the payload's weight: moving, not accelerating, in AgM.
    pub fn shows_the_weight(&self) -> bool {
        self.augmentation
            && self.velocity_m_per_s.abs() >= TARE_MIN_SPEED_M_PER_S
            && self.command_acceleration_m_per_s2.abs() <= TARE_MAX_ACCELERATION_M_PER_S2
    }
}

impl PayloadTare {
    /// A tare requested by the operator, to start at the next sample.
    pub(super) const REQUESTED: [u32; 2] = [u32::MAX; 2];

    pub(super) fn start(&mut self, duration_s: f64, dt_s: f64) {
        let per_direction = ((0.5 * duration_s / dt_s).round() as u32).max(1);
        self.remaining_samples = [per_direction; 2];
        self.sum_n = [0.0; 2];
        self.count = [0; 2];
        self.per_direction = per_direction;
        self.give_up_in_samples = ((TARE_GIVE_UP_S / dt_s).round() as u32).max(1);
        self.blend_samples = ((TARE_BLEND_S / dt_s).round() as u32).max(1);
        self.failure = None;
    }

    /// The force removed from F̂_en this sample, N: the tare's `force_n`, reached along a
    /// linear blend over [`TARE_BLEND_S`] from the one before it.
    pub fn removed_force_n(&self) -> f64 {
        if self.blend_left_samples == 0 {
            return self.force_n;
        }
        let left = f64::from(self.blend_left_samples) / f64::from(self.blend_samples);
        self.force_n + (self.blend_from_n - self.force_n) * left
    }

    /// True while a tare is collecting samples.
    pub fn under_way(&self) -> bool {
        self.remaining_samples != [0, 0]
    }

    /// Adds one sample to a tare under way, if it shows the weight.
    pub(super) fn observe(&mut self, sample: &TareSample) {
        self.blend_left_samples = self.blend_left_samples.saturating_sub(1);
        if !self.under_way() {
            return;
        }
        if self.give_up_in_samples == 0 {
            // A direction is missing when its half did not fill (a few samples are not enough).
            self.failure = Some(match self.remaining_samples.map(|left| left > 0) {
                [true, false] => TareFailure::ToolDidNotMoveUp,
                [false, true] => TareFailure::ToolDidNotMoveDown,
                _ => TareFailure::ToolDidNotMove,
            });
            self.remaining_samples = [0, 0];
            return;
        }
        self.give_up_in_samples -= 1;
        if !sample.shows_the_weight() {
            return;
        }
        let direction = usize::from(sample.velocity_m_per_s < 0.0);
        if self.remaining_samples[direction] == 0 {
            return;
        }
        self.sum_n[direction] += sample.untared_environment_force_n;
        self.count[direction] += 1;
        self.remaining_samples[direction] -= 1;
        if !self.under_way() {
            let mean = |d: usize| self.sum_n[d] / f64::from(self.count[d]);
            self.blend_from_n = self.removed_force_n();
            self.blend_left_samples = self.blend_samples;
            self.force_n = 0.5 * (mean(0) + mean(1));
        }
    }

    /// How much of a tare under way is done, 0 ..= 1 (each direction half); 1 when none is.
    pub fn progress(&self) -> f64 {
        if !self.under_way() || self.per_direction == 0 {
            return if self.under_way() { 0.0 } else { 1.0 };
        }
        let done: u32 = self.count.iter().sum();
        f64::from(done) / f64::from(2 * self.per_direction)
    }

    /// The tare as it stands, with any averaging and blend under way abandoned.
    pub fn finished(self) -> Self {
        Self {
            force_n: self.force_n,
            ..Self::default()
        }
    }

    /// The tared payload as a mass (its weight is −m g on the tool).
    pub fn payload_kg(&self) -> f64 {
        -self.force_n / STANDARD_GRAVITY_M_PER_S2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(force_n: f64, velocity_m_per_s: f64) -> TareSample {
        TareSample {
            untared_environment_force_n: force_n,
            velocity_m_per_s,
            command_acceleration_m_per_s2: 0.0,
            augmentation: true,
        }
    }

    #[test]
    fn a_tare_up_and_down_cancels_a_friction_that_is_the_same_both_ways() {
        // 2 kg of payload (−19.6 N) and 4 N of friction the model does not know, against the motion.
        let (weight, friction) = (-2.0 * STANDARD_GRAVITY_M_PER_S2, 4.0);
        let mut tare = PayloadTare::default();
        tare.start(0.2, 0.002);
        // Three times as long down as up: the averages are per direction, so that does not matter.
        for _ in 0..150 {
            tare.observe(&sample(weight + friction, -0.03));
        }
        assert!(tare.under_way(), "not yet seen moving up");
        for _ in 0..50 {
            tare.observe(&sample(weight - friction, 0.05));
        }
        assert!(!tare.under_way());
        assert!((tare.payload_kg() - 2.0).abs() < 1e-12, "{}", tare.payload_kg());
    }

    #[test]
    fn a_finished_tare_is_blended_into_the_force_over_half_a_second() {
        let (weight, dt) = (-60.0, 0.002);
        let mut tare = PayloadTare::default();
        tare.start(0.2, dt);
        for v in [0.05, -0.05] {
            for _ in 0..50 {
                tare.observe(&sample(weight, v));
            }
        }
        assert!(!tare.under_way());
        assert_eq!(tare.force_n, weight, "the tare's value is whole at once");
        assert_eq!(tare.removed_force_n(), 0.0, "but nothing is removed yet");
        let blend = (TARE_BLEND_S / dt) as usize;
        for _ in 0..blend / 2 {
            tare.observe(&sample(0.0, 0.0));
        }
        assert!(
            (tare.removed_force_n() - 0.5 * weight).abs() < 1e-9,
            "{}",
            tare.removed_force_n()
        );
        for _ in 0..blend / 2 {
            tare.observe(&sample(0.0, 0.0));
        }
        assert_eq!(tare.removed_force_n(), weight);
    }

    #[test]
    fn samples_at_rest_accelerating_or_outside_agm_do_not_count() {
        let mut tare = PayloadTare::default();
        tare.start(0.2, 0.002);
        let mut accelerating = sample(-100.0, 0.05);
        accelerating.command_acceleration_m_per_s2 = 1.0;
        let mut autonomous = sample(-100.0, -0.05);
        autonomous.augmentation = false;
        for s in [sample(-100.0, 0.001), accelerating, autonomous] {
            for _ in 0..1000 {
                tare.observe(&s);
            }
        }
        assert_eq!(tare.remaining_samples, [50, 50]);
        assert_eq!(tare.force_n, 0.0);
    }

    #[test]
    fn a_tare_that_never_sees_the_tool_move_up_gives_up_after_ten_seconds_and_says_so() {
        let mut tare = PayloadTare::default();
        tare.start(0.2, 0.002);
        let give_up = (TARE_GIVE_UP_S / 0.002) as usize;
        for _ in 0..give_up {
            tare.observe(&sample(-60.0, -0.03));
        }
        assert!(tare.under_way() && tare.failure.is_none());
        assert!(
            (tare.progress() - 0.5).abs() < 1e-12,
            "the down half is done: {}",
            tare.progress()
        );
        tare.observe(&sample(-60.0, -0.03));
        assert!(!tare.under_way());
        assert_eq!(tare.failure, Some(TareFailure::ToolDidNotMoveUp));
        assert_eq!(tare.force_n, 0.0, "the old tare stays");
        assert!(tare.failure.unwrap().reason().contains("lift the tool and lower it"));
    }
}
