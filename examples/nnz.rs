use rotorscope::model::presets;
use rotorscope::solver::newmark::{Integrator, SpeedProfile};
fn main() {
    let m = presets::load("paper-study", &[]).unwrap();
    let mut i = Integrator::new(&m, SpeedProfile::Constant { rpm: 3000.0 }).unwrap();
    for _ in 0..4000 { i.step().unwrap(); }
    let sub = |v: &nalgebra::DVector<f64>| v.iter().filter(|x| x.is_subnormal()).count();
    println!("subnormal q {} v {} a {}", sub(i.q()), sub(i.v()), sub(i.a()));
    let t = std::time::Instant::now();
    let n: u32 = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(100000); for _ in 0..n { i.step().unwrap(); }
    println!("{:.2} us/step", t.elapsed().as_secs_f64() * 1e6 / n as f64);
}
