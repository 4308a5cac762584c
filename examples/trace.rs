use tandem::sim::Simulation;
use tandem_missions::Mission;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let m = Mission::load(&args[1], &args[3..].to_vec()).unwrap();
    let every: u64 = args[2].parse().unwrap();
    let names: Vec<String> = m.tasks.iter().map(|t| t.name.clone()).collect();
    let mut sim = Simulation::new(m).unwrap();
    let s = sim.run(|t| {
        let k = t.state.header.tick;
        if k % every == 0 {
            let mut line = format!("t={:6.2} a={} stress={:.5}", k as f64 * 0.005, t.phase.action, t.state.object.stress_position_m);
            if let Some(c) = t.coop { line += &format!(" mu=[{:.3},{:.3}] valid={}", c.weights[0], c.weights[1], c.valid); }
            for (i, o) in t.outcomes.iter().enumerate() {
                if o.activation > 0.0 { line += &format!(" {}:a{:.2}e{:.3}", names[i], o.activation, o.error); }
            }
            println!("{line}");
        }
    });
    println!("{:?}", s.completed);
}
