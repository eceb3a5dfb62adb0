use handoff::{
    control::ControllerKind,
    experiments,
    params::Preset,
    scenario::{RunSetup, Scenario},
};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let file = &args[1];
    let kind: ControllerKind = args[2].parse().unwrap();
    let every: usize = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(50);
    let setup = RunSetup {
        preset: Preset::paper(),
        scenario: Scenario::shipped(file).unwrap(),
    };
    let out = experiments::run(&setup, kind).unwrap();
    println!("t phi | x y z | xm_z xd_z | Fh_z Fen_hat_z Fen_true_z Fd_z | B_z tau_z | truth Fh_z");
    for s in out.record.samples.iter().step_by(every) {
        let c = &s.controller;
        let t = s.truth.unwrap();
        println!(
            "{:6.3} {:4.2} | {:7.4} {:7.4} {:7.4} | {:7.4} {:7.4} | {:7.2} {:7.2} {:7.2} {:7.2} | {:7.1} {:6.3} | {:7.2} v {:7.4}",
            s.time_s,
            c.phi,
            t.position_m.x,
            t.position_m.y,
            t.position_m.z,
            c.command_position_m.z,
            c.desired_position_m.z,
            c.human_force_n.z,
            c.environment_force_n.z,
            t.contact_force_n.z,
            c.desired_force_n.z,
            c.damping_ns_per_m.z,
            c.torque_nm.z,
            t.human_force_n.z,
            t.velocity_m_per_s.z
        );
    }
}
