//! Print the cycles of a simulated session (development aid).
use fesd::config::Config;
use fesd::telemetry::VecSink;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cfg = Config::load(std::path::Path::new(&args[1]), &args[2..]).expect("config");
    let mut sink = VecSink::default();
    let out = fesd::rt::simulate(&cfg, cfg.session.duration_s, &mut sink).expect("sim");
    let mut energy = 0.0; let mut sq = 0.0; let mut n = 0.0;
    for r in &sink.records { energy += r.active_moment_nm.abs() * cfg.loop_.period_s();
        if r.reference_deg.is_finite() && r.t_ns as f64 * 1e-9 > 10.0 { sq += (r.knee_angle_deg - r.reference_deg).powi(2); n += 1.0; } }
    for c in &out.summary.cycles { println!("{:3} flex {:6.1} ext {:6.2} err {:6.2} burst {:.3} next {:.3} trend {:.4}", c.cycle, c.max_flexion_deg, c.max_extension_deg, c.error_deg, c.burst_s, c.next_burst_s, c.t_on_trend_s_per_cycle); }
    let flags = sink.records.iter().fold(0u32, |a, r| a | r.controller_flags);
    let sev = sink.records.iter().fold(0u32, |a, r| a | r.safety_events);
    let fit = sink.records.last().map(|r| r.fitness).unwrap_or(f64::NAN);
    println!("state {:?} faults {:#x} ctrl flags {:#x} safety events {:#x} energy {:.2} Nms rms(after 10 s) {:.3} fitness_end {:.3}", out.state, out.summary.fault_flags, flags, sev, energy, (sq / n).sqrt(), fit);
}
