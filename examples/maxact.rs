use tandem::sim::Simulation;
use tandem_missions::Mission;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let from: u32 = args[2].parse().unwrap();
    let m = Mission::load(&args[1], &args[3..].to_vec()).unwrap();
    let names: Vec<String> = m.tasks.iter().map(|t| t.name.clone()).collect();
    let mut maxa = vec![0.0f64; names.len()];
    let mut sim = Simulation::new(m).unwrap();
    let s = sim.run(|t| { for (i, o) in t.outcomes.iter().enumerate() { if t.phase.action >= from { maxa[i] = maxa[i].max(o.activation); } } });
    for (n, a) in names.iter().zip(&maxa) { if n.starts_with("joint") || n.contains("alt") { print!("{n}={a:.3} "); } }
    println!("completed={} stress={:?} t={} obj_err={:?}", s.completed, s.grasp_stress.map(|g| g.max_position_m), s.sim_time_s, s.final_.object_position_error_m);
}
