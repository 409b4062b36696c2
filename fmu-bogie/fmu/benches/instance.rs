//! The FMI instance of BogieTrack without the C ABI (`cargo bench -p fmu-bogie`):
//! - `instance_2048`: the state machine, value checks and the store around
//!   `bogie_core::BogieTrack::step`: set V, doStep over 1/2048 s, get a_b1, a_b2.

use bogie_core::variables::vr;
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use fmi2_slave::{Instance, Logger, Value};
use fmu_bogie::BogieTrack;
use model_description::VarType;

const H: f64 = 1.0 / 2048.0;
const V: f64 = 137.0 / 3.6;

fn instance(c: &mut Criterion) {
    let mut inst: Instance<BogieTrack> = Instance::new(Logger::silent());
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    // Rewind through an FMU state (re-initialising would rebuild the track, ~50 ms).
    let start = inst.get_fmu_state(std::ptr::null_mut()).unwrap();
    let mut t = 0.0;
    let mut out = [0.0; 2];
    let v = [Value::Real(V)];
    c.bench_function("instance_2048", |bch| {
        bch.iter(|| {
            if t > 40.0 {
                inst.set_fmu_state(start).unwrap();
                t = 0.0;
            }
            inst.set("fmi2SetReal", VarType::Real, &[vr::V], &v).unwrap();
            inst.do_step(t, H).unwrap();
            t += H;
            inst.get("fmi2GetReal", VarType::Real, &[vr::A_B1, vr::A_B2], &mut |k, x| {
                if let Value::Real(r) = x {
                    out[k] = *r
                }
            })
            .unwrap();
            black_box(out)
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = instance
}
criterion_main!(benches);
