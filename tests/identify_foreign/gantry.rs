//! An independent little gantry simulator, written for these tests and sharing no code with
//! Handoff's plant: per axis m ẍ = τ/r + F_h − b ẋ − F_c tanh(ẋ / v_reg) (− m g on Z), the
//! rotor inertia reflected into the mass; a first-order F/T filter and white noise; encoder
//! quantisation; a torque limit and an actuation delay; its own admittance controller driven by
//! a hand that follows a sum of sines. Only the geometry (pulley radius, rotor inertia, encoder
//! resolution, torque limit, gravity) is taken from the base scenario: the fitter is given it.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use handoff::sim::plant::PlantParams;

/// One axis of the machine the log comes from.
#[derive(Clone, Copy, Debug)]
pub struct AxisTruth {
    pub mass_kg: f64,
    pub viscous_ns_per_m: f64,
    pub coulomb_n: f64,
}

/// The machine: three axes, its sensor and its drives.
#[derive(Clone, Copy, Debug)]
pub struct Machine {
    pub axes: [AxisTruth; 3],
    /// Cut-off of the F/T sensor's first-order filter.
    pub filter_cutoff_hz: f64,
    pub noise_std_n: f64,
    /// Samples between a command and its effect at the motor.
    pub actuation_delay_samples: usize,
    /// Speed of the tanh regularisation of the Coulomb friction.
    pub coulomb_regularisation_m_per_s: f64,
    pub duration_s: f64,
    pub seed: u64,
}

pub const SAMPLE_TIME_S: f64 = 0.002;
const SUBSTEPS: usize = 20;
/// Where each axis' excitation is centred (mid-travel of the base gantry) and how far it swings.
const CENTRE_M: [f64; 3] = [0.4, 0.3, 0.15];
const AMPLITUDE_M: [f64; 3] = [0.05, 0.04, 0.03];
/// The hand's frequencies per axis (Hz): slow sweeps for friction, quick ones for the mass.
const FREQUENCIES_HZ: [[f64; 3]; 3] = [[0.31, 0.83, 1.9], [0.37, 0.97, 2.3], [0.43, 1.1, 2.7]];
/// The hand on the holder and the controller's admittance and tracking gains.
const HAND_STIFFNESS_N_PER_M: f64 = 400.0;
const HAND_DAMPING_NS_PER_M: f64 = 20.0;
const ADMITTANCE_MASS_KG: f64 = 4.0;
const ADMITTANCE_DAMPING_NS_PER_M: f64 = 25.0;
const TRACKING_STIFFNESS_N_PER_M: f64 = 15000.0;
const TRACKING_DAMPING_NS_PER_M: f64 = 500.0;

/// One logged sample, in SI units and Handoff's signs.
#[derive(Clone, Copy, Debug)]
pub struct Row {
    pub time_s: f64,
    pub position_m: [f64; 3],
    pub torque_nm: [f64; 3],
    pub force_n: [f64; 3],
}

/// The hand's reference on `axis` at `t`: a sum of sines faded in over the first second.
fn hand_reference(axis: usize, t: f64) -> (f64, f64) {
    let fade = (t / 1.0).min(1.0);
    let (mut x, mut v) = (0.0, 0.0);
    for (i, f) in FREQUENCIES_HZ[axis].iter().enumerate() {
        let w = std::f64::consts::TAU * f;
        let a = AMPLITUDE_M[axis] / (1 << i) as f64;
        x += a * (w * t + i as f64).sin();
        v += a * w * (w * t + i as f64).cos();
    }
    (CENTRE_M[axis] + fade * x, fade * v)
}

/// Records the machine's log: one row per control sample.
pub fn record(machine: &Machine, geometry: &PlantParams) -> Vec<Row> {
    let mut rng = ChaCha8Rng::seed_from_u64(machine.seed);
    let samples = (machine.duration_s / SAMPLE_TIME_S).round() as usize;
    let mut rows: Vec<Row> = (0..samples)
        .map(|k| Row {
            time_s: k as f64 * SAMPLE_TIME_S,
            position_m: [0.0; 3],
            torque_nm: [0.0; 3],
            force_n: [0.0; 3],
        })
        .collect();
    for (axis, truth) in machine.axes.iter().enumerate() {
        record_axis(machine, truth, geometry, axis, &mut rng, &mut rows);
    }
    rows
}

/// Simulates one axis over the log and fills its columns of `rows`.
fn record_axis(
    machine: &Machine,
    truth: &AxisTruth,
    geometry: &PlantParams,
    axis: usize,
    rng: &mut ChaCha8Rng,
    rows: &mut [Row],
) {
    let noise = Normal::new(0.0, machine.noise_std_n).unwrap();
    let h = SAMPLE_TIME_S / SUBSTEPS as f64;
    let filter = 1.0 - (-std::f64::consts::TAU * machine.filter_cutoff_hz * h).exp();
    let quantum_m = std::f64::consts::TAU / geometry.encoder_counts_per_rev;
    let r = geometry.pulley_radius_m[axis];
    let inertia = truth.mass_kg + geometry.rotor_inertia_kg_m2[axis] / (r * r);
    let gravity = if axis == 2 { geometry.gravity_m_per_s2 } else { 0.0 };
    let encoder = |x: f64| (x / r / quantum_m).round() * quantum_m * r;
    let (mut x, mut v) = (CENTRE_M[axis], 0.0);
    let (mut desired_x, mut desired_v) = (x, 0.0);
    let mut sensor = 0.0;
    let mut previous_encoder = encoder(x);
    let mut commands = vec![0.0; machine.actuation_delay_samples + 1];
    for row in rows.iter_mut() {
        let t = row.time_s;
        let measured_x = encoder(x);
        let measured_v = (measured_x - previous_encoder) / SAMPLE_TIME_S;
        previous_encoder = measured_x;
        let reading = sensor + noise.sample(rng);
        // The admittance: the measured force drives a virtual mass-damper the axis tracks,
        // the controller's own (nominal) weight compensated on Z.
        desired_v += SAMPLE_TIME_S * (reading - ADMITTANCE_DAMPING_NS_PER_M * desired_v) / ADMITTANCE_MASS_KG;
        desired_x += SAMPLE_TIME_S * desired_v;
        let force = TRACKING_STIFFNESS_N_PER_M * (desired_x - measured_x)
            + TRACKING_DAMPING_NS_PER_M * (desired_v - measured_v)
            + geometry.moving_mass_kg[axis] * gravity;
        commands.rotate_right(1);
        commands[0] = force * r;
        let limit = geometry.torque_limit_nm[axis];
        let applied = commands[machine.actuation_delay_samples].clamp(-limit, limit);
        row.position_m[axis] = measured_x;
        row.torque_nm[axis] = commands[0];
        row.force_n[axis] = reading;
        for j in 0..SUBSTEPS {
            let (reference_x, reference_v) = hand_reference(axis, t + j as f64 * h);
            let hand = HAND_STIFFNESS_N_PER_M * (reference_x - x) + HAND_DAMPING_NS_PER_M * (reference_v - v);
            let friction =
                truth.viscous_ns_per_m * v + truth.coulomb_n * (v / machine.coulomb_regularisation_m_per_s).tanh();
            v += h * (applied / r + hand - friction - truth.mass_kg * gravity) / inertia;
            x += h * v;
            sensor += filter * (hand - sensor);
        }
    }
}

/// The log in the columns `handoff run --csv` writes.
pub fn handoff_csv(rows: &[Row]) -> String {
    let mut text = String::from(
        "time [s],x_x [m],x_y [m],x_z [m],tau_x [N·m],tau_y [N·m],tau_z [N·m],F_h_raw_x [N],F_h_raw_y [N],F_h_raw_z [N]\n",
    );
    for row in rows {
        let fields: Vec<String> = std::iter::once(row.time_s)
            .chain(row.position_m)
            .chain(row.torque_nm)
            .chain(row.force_n)
            .map(|v| v.to_string())
            .collect();
        text += &(fields.join(",") + "\n");
    }
    text
}

/// The log as another tool might write it: a BOM, semicolons, time in ms, positions in mm with Y
/// counted the other way, torques in mN·m, forces in N with Z the other way, its own names.
pub fn foreign_csv(rows: &[Row]) -> String {
    let mut text = String::from("\u{feff}t_ms;pos_x_mm;pos_y_mm;pos_z_mm;trq_x;trq_y;trq_z;fx;fy;fz;status\n");
    for row in rows {
        let [x, y, z] = row.position_m.map(|p| p * 1e3);
        let [tx, ty, tz] = row.torque_nm.map(|t| t * 1e3);
        let [fx, fy, fz] = row.force_n;
        text += &format!(
            "{};{x};{};{z};{tx};{ty};{tz};{fx};{fy};{};ok\n",
            row.time_s * 1e3,
            -y,
            -fz
        );
    }
    text
}

/// The `--columns` map of [`foreign_csv`].
pub const FOREIGN_COLUMNS: &str = "time=t_ms[ms],x.x=pos_x_mm[mm],x.y=-pos_y_mm[mm],x.z=pos_z_mm[mm],\
    tau.x=trq_x[mNm],tau.y=trq_y[mNm],tau.z=trq_z[mNm],F_h_raw.x=fx,F_h_raw.y=fy,F_h_raw.z=-fz";
