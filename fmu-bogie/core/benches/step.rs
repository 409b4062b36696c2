//! Kernels of BogieTrack, from the inside out (`cargo bench -p bogie-core`):
//! - `discrete_step`: one modal sub-step (12 states, the 4 hold inputs at its start);
//! - `eta_pair`: η under both axles (Hermite), as the readers' slow path gives it;
//! - `eta_slope_pair`: η and dη/dx under both axles (the hold input of one sub-step);
//! - `model_step_and_accel`: `BogieTrack::step` over 1/2048 s plus a_b1, a_b2 (what the
//!   plumbing asks after a step), through the Rust API;
//! - `model_outputs_all`: every output (the full output computation);
//! - `track_new`: the synthesis of the paper's track over [0, L] (most of an
//!   instantiation);
//! - `track_chunk`: one extension chunk beyond L (1024 grid intervals, ≈96 m).
//!
//! The FMI instance on top is `cargo bench -p fmu-bogie`; the C API (pointer checks, the
//! busy flag, catch_unwind) is what `bogie bench` measures through the packed FMU.

use bogie_core::discrete::{Basis, Discrete};
use bogie_core::dynamics::Bogie;
use bogie_core::track::{Track, TrackReader, TrackSpec};
use bogie_core::variables::MODEL;
use bogie_core::BogieTrack;
use bogie_core::Inputs;
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use model_description::Store;
use std::sync::Arc;

const H: f64 = 1.0 / 2048.0;
const V: f64 = 137.0 / 3.6;

fn kernels(c: &mut Criterion) {
    let (a, b) = Bogie::NOMINAL.state_space();
    let basis = Basis::new(&a);
    let d = Discrete::new(&a, &b, &basis, H);
    let mut z = [1e-3; 12];
    c.bench_function("discrete_step", |bch| {
        bch.iter(|| {
            d.step_in_place(&mut z, black_box(&[1e-3, 2e-3, 1.1e-2, 2.1e-2]));
            // Keep the state bounded (the step is stable, but stay far from denormals).
            if z[0].abs() < 1e-200 {
                z = [1e-3; 12];
            }
        })
    });
    black_box(z);

    let track = Arc::new(Track::new(TrackSpec::paper(1)).unwrap());
    let mut r = TrackReader::new(track);
    let mut x = 10.0;
    c.bench_function("eta_pair", |bch| {
        bch.iter(|| {
            x += V * H;
            if x > 1900.0 {
                x = 10.0;
            }
            black_box(r.eta(x + 2.5) + r.eta(x))
        })
    });
    c.bench_function("eta_slope_pair", |bch| {
        bch.iter(|| {
            x += V * H;
            if x > 1900.0 {
                x = 10.0;
            }
            let (a, b) = (r.eta_and_slope(x + 2.5), r.eta_and_slope(x));
            black_box(a.0 + a.1 + b.0 + b.1)
        })
    });
}

fn model(c: &mut Criterion) {
    let store = Store::from_start(&MODEL);
    let inp = Inputs::from_store(&store);
    let mut m = BogieTrack::new(&bogie_core::Params::DEFAULT, &inp).unwrap();
    let start = m.clone();
    let mut t = 0.0;
    c.bench_function("model_step_and_accel", |bch| {
        bch.iter(|| {
            if t > 40.0 {
                m = start.clone();
                t = 0.0;
            }
            m.step(&inp, H).unwrap();
            t += H;
            black_box(m.measured(&inp).a_b1)
        })
    });
    c.bench_function("model_outputs_all", |bch| bch.iter(|| black_box(m.outputs(black_box(&inp)))));
}

fn track(c: &mut Criterion) {
    let mut seed = 0;
    c.bench_function("track_new", |bch| {
        bch.iter(|| {
            seed += 1;
            black_box(Track::new(TrackSpec::paper(seed)).unwrap())
        })
    });
    let t = Arc::new(Track::new(TrackSpec::paper(7)).unwrap());
    let mut r = TrackReader::new(t.clone());
    let xb = t.base_intervals() as f64 * t.dx;
    let mut chunk = 0u64;
    c.bench_function("track_chunk", |bch| {
        bch.iter(|| {
            // One read per chunk, forward: every read computes a new chunk.
            chunk += 1;
            black_box(r.eta(xb + (chunk as f64 + 0.5) * 1024.0 * t.dx))
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = kernels, model, track
}
criterion_main!(benches);
