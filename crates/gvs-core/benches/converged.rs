//! Benchmarks on the bundled robot with the "converged" basis (all six strains,
//! order 7, 8 sixth-order intervals per link: 96 coordinates): one residual + Jacobian,
//! a cold and a warm forward solve, a cold estimate and a tracker step, on the
//! same cases as the `statics` and `estimation` benchmarks of the paper basis,
//! with a 1 N tip load (the 3 N load of the paper-basis cases has no stable
//! equilibrium connected to the straight arm on this basis).

use criterion::{criterion_group, criterion_main, Criterion};
use gvs_core::estimation::{Estimator, EstimatorSettings, Tracker};
use gvs_core::kinematics::PointLoad;
use gvs_core::robot_file::{with_basis, BasisChoice};
use gvs_core::robots::RDSR_2MODULE_TOML;
use gvs_core::solver::evaluate_system;
use gvs_core::{solve_statics, LoadSpec, Model, SolveOptions, StaticsInput, Workspace};
use nalgebra::Vector3;
use std::hint::black_box;

mod common;

fn bench(c: &mut Criterion) {
    let text = with_basis(RDSR_2MODULE_TOML, &BasisChoice::bundled_converged()).unwrap();
    let model = Model::from_toml_str(&text).unwrap();
    let opts = SolveOptions::default();
    let force = Vector3::new(0.5, -0.5, 0.7);
    let loads = [PointLoad::at(&model, model.length, force, Vector3::zeros()).unwrap()];
    let rods = [0.15, 0.163, 0.163, 0.319, 0.313, 0.319];
    let act = model.actuation_from_rod_lengths(&rods).unwrap();
    let mut near = act.clone();
    for (k, v) in near.iter_mut().enumerate() {
        *v += if k % 2 == 0 { 1e-3 } else { -1e-3 };
    }
    let input = StaticsInput { actuation: &act, loads: &loads, gravity: model.gravity };
    let input_near = StaticsInput { actuation: &near, loads: &loads, gravity: model.gravity };
    let mut ws = Workspace::new(&model);
    solve_statics(&model, &mut ws, &input, false, &opts).unwrap();
    let solved = ws.z.clone();

    // Each evaluation is at a new state (the first coordinate moves by 1e-12
    // back and forth): an evaluation at the state just evaluated reuses its record.
    let mut flip = false;
    c.bench_function("converged/residual_and_jacobian", |b| {
        b.iter(|| {
            flip = !flip;
            ws.z[0] = solved[0] + if flip { 1e-12 } else { 0.0 };
            evaluate_system(&model, &mut ws, black_box(&input), true).unwrap()
        })
    });
    c.bench_function("converged/cold_solve_1N_tip", |b| {
        b.iter(|| solve_statics(&model, &mut ws, black_box(&input), false, &opts).unwrap())
    });
    solve_statics(&model, &mut ws, &input, false, &opts).unwrap();
    c.bench_function("converged/warm_solve_1mm_neighbour", |b| {
        b.iter(|| {
            ws.z.copy_from_slice(&solved);
            solve_statics(&model, &mut ws, black_box(&input_near), true, &opts).unwrap()
        })
    });

    let load = [LoadSpec { at: model.length, force, moment: Vector3::zeros() }];
    let truth = model.solve(&act, &load, None, None, &opts).unwrap();
    let settings = EstimatorSettings { force_points: vec![model.length], ..Default::default() };
    let mut est = Estimator::new(&model, settings.clone()).unwrap();
    c.bench_function("converged/estimate_cold_tip_force", |b| {
        b.iter(|| est.estimate(black_box(&truth.actuator_lengths), black_box(&truth.sensor_lengths), None).unwrap())
    });
    // A slow trajectory: rod 1 moves 0.1 mm and the force turns slightly per sample.
    let samples = common::slow_trajectory(&model, &act, force, 0.2, 100, &opts);
    let mut tracker = Tracker::new(Estimator::new(&model, settings).unwrap());
    let mut i = 0;
    c.bench_function("converged/tracker_step_slow_trajectory", |b| {
        b.iter(|| {
            let (a, s) = &samples[i % samples.len()];
            i += 1;
            tracker.update(black_box(a), black_box(s)).unwrap()
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
