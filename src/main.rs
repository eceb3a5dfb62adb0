fn main() {
    let preset = handoff::params::Preset::paper();
    let rows = handoff::experiments::table1(&preset).unwrap();
    for row in rows {
        println!(
            "{} proposed: {}",
            row.experiment,
            serde_json::to_string(&row.proposed.transitions).unwrap()
        );
        println!(
            "{} baseline: {}",
            row.experiment,
            serde_json::to_string(&row.baseline.transitions).unwrap()
        );
        println!(
            "stable {} {} wall {} {}",
            row.proposed.stable,
            row.baseline.stable,
            row.proposed.wall_time_s,
            row.baseline.wall_time_s
        );
    }
}
