use std::time::Instant;
fn main() {
    let (spec, _) = reachbc::load_spec(std::path::Path::new("spec/car.yaml")).unwrap();
    let p = spec.problem("step").unwrap().clone();
    let t = Instant::now();
    for _ in 0..100 {
        let _ = reachbc::model::BarrierModel::build(&spec, &p);
    }
    println!("model build {:.3} ms", t.elapsed().as_secs_f64() * 10.0);
    let m = reachbc::model::BarrierModel::build(&spec, &p);
    let c = &p.certificates[0].coefficients;
    let t = Instant::now();
    for _ in 0..100 {
        let b = m.barrier(c);
        let l = m.lie(c);
        let _ = reachbc::model::conditions::conditions(&spec, &p, &m, &b, &l);
    }
    println!(
        "barrier+lie+conditions {:.3} ms",
        t.elapsed().as_secs_f64() * 10.0
    );
    let o = reachbc::engine::verify::Options::default();
    let t = Instant::now();
    for _ in 0..100 {
        let _ = reachbc::engine::verify::verify(&spec, &p, c, &o);
    }
    println!("verify {:.3} ms", t.elapsed().as_secs_f64() * 10.0);
    let t = Instant::now();
    for _ in 0..100 {
        let _ = spec.clone();
    }
    println!("spec clone {:.3} ms", t.elapsed().as_secs_f64() * 10.0);
}
