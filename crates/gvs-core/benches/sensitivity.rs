//! Sensitivity benchmarks on the paper robot (18 DOF, 6 rods, 18 sensors) at
//! configuration S1 hanging under gravity: one tip-ellipsoid evaluation per
//! variant (analysis set-up and validation included, then a cached second
//! point), and a 36-point direction sweep of dS (2 N in the nu_1-nu_3 plane,
//! warm-started nonlinear solves).

use criterion::{criterion_group, criterion_main, Criterion};
use gvs_core::sensitivity::{Frame, SensitivityAnalysis, SensitivityVariant};
use gvs_core::{Model, SolveOptions};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let model = Model::paper();
    let act = model.actuation_from_rod_lengths(&[0.15, 0.16, 0.16, 0.29, 0.32, 0.29]).unwrap();
    let sol = model.solve(&act, &[], None, None, &SolveOptions::default()).unwrap();
    let tip = model.length;
    for v in SensitivityVariant::ALL {
        c.bench_function(&format!("sensitivity_{v}_tip"), |b| {
            b.iter(|| {
                let mut an = SensitivityAnalysis::new(&model, &sol, &[]).unwrap();
                an.sensitivity(black_box(tip), v, Frame::Local).unwrap()
            })
        });
    }
    let mut an = SensitivityAnalysis::new(&model, &sol, &[]).unwrap();
    for v in SensitivityVariant::ALL {
        an.sensitivity(tip, v, Frame::Local).unwrap();
        c.bench_function(&format!("sensitivity_{v}_cached_point"), |b| {
            b.iter(|| an.sensitivity(black_box(0.25), v, Frame::Local).unwrap())
        });
    }
    let s = an.sensitivity(tip, SensitivityVariant::Exact, Frame::Local).unwrap();
    let plane = [s.axis(0), s.axis(2)];
    c.bench_function("strain_sensitivity_sweep_36_directions_2N", |b| {
        b.iter(|| {
            let mut an = SensitivityAnalysis::new(&model, &sol, &[]).unwrap();
            an.sweep_direction(black_box(tip), Frame::Local, plane, 2.0, 36).unwrap()
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
