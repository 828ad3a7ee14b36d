//! A solve into a reused workspace allocates nothing after the first call, and
//! neither does an estimate into a reused `Estimate` (a tracker sample, a warm
//! estimate), so a controller can loop on them: a counting global allocator
//! proves it. Runs without the optional features (the robots are built in code).

use gvs_core::estimation::{Estimate, EstimateStatus, Estimator, EstimatorSettings, ForceModel, Tracker};
use gvs_core::kinematics::PointLoad;
use gvs_core::{solve_statics, LoadSpec, Model, SolveOptions, StaticSolution, StaticsInput, Workspace};
use nalgebra::Vector3;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Counts the allocations of each thread (the tests of this file run in parallel).
struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    // `try_with`: no count (and no panic) while the thread's locals are torn down.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

fn allocated() -> usize {
    ALLOCATIONS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn warm_solves_allocate_nothing() {
    let model = Model::paper();
    let mut ws = Workspace::new(&model);
    let loads = [PointLoad::at(&model, model.length, Vector3::new(0.0, 1.0, 2.0), Vector3::zeros()).unwrap()];
    let opts = SolveOptions::default();
    let mut act = model.actuation_from_rod_lengths(&[0.15, 0.163, 0.163, 0.319, 0.313, 0.319]).unwrap();
    // First call: cold, may size internal buffers.
    solve_statics(
        &model,
        &mut ws,
        &StaticsInput { actuation: &act, loads: &loads, gravity: model.gravity },
        false,
        &opts,
    )
    .unwrap();
    let mut counts = Vec::new();
    for step in 0..20 {
        act[0] += 2e-4;
        act[4] -= 1e-4;
        let input = StaticsInput { actuation: &act, loads: &loads, gravity: model.gravity };
        let before = allocated();
        let report = solve_statics(&model, &mut ws, &input, true, &opts).unwrap();
        let after = allocated();
        counts.push(after - before);
        assert!(report.iterations >= 1, "step {step} did no work");
    }
    // A cold solve into the same workspace allocates nothing either.
    let input = StaticsInput { actuation: &act, loads: &loads, gravity: model.gravity };
    let before = allocated();
    solve_statics(&model, &mut ws, &input, false, &opts).unwrap();
    counts.push(allocated() - before);
    assert!(counts.iter().all(|&c| c == 0), "allocations per solve: {counts:?}");
}

/// The paper robot with all six strains active (torsion, shear and elongation
/// quadratic, bending cubic: 2 x 20 DOF).
fn six_strains() -> Model {
    let mut spec = gvs_core::robots::rdsr_2module();
    for link in spec.links.iter_mut().filter(|l| l.kind == "soft") {
        let orders = [("torsion", 2), ("bend_y", 3), ("bend_z", 3), ("elongation", 2), ("shear_y", 2), ("shear_z", 2)];
        link.strain = Some(orders.into_iter().map(|(k, v)| (k.to_string(), v)).collect());
    }
    let m = Model::from_spec(&spec).unwrap();
    assert_eq!(m.n_dof, 40);
    m
}

/// Configuration S7 with a growing tip force (0.5 to 1.1 N), sample `i` of `n`:
/// the measured rod and sensor length changes.
fn sample(model: &Model, i: usize, n: usize) -> (StaticSolution, Vector3<f64>) {
    let act = model.actuation_from_rod_lengths(&[0.15, 0.163, 0.163, 0.319, 0.313, 0.319]).unwrap();
    let f = Vector3::new(0.3, -0.6, 0.8) * (0.5 + 0.5 * i as f64 / (n - 1) as f64);
    let loads = [LoadSpec { at: model.length, force: f, moment: Vector3::zeros() }];
    (model.solve(&act, &loads, None, None, &SolveOptions::default()).unwrap(), f)
}

fn allocations<T>(f: impl FnOnce() -> T) -> (usize, T) {
    let before = allocated();
    let out = f();
    (allocated() - before, out)
}

#[test]
fn tracker_samples_and_warm_estimates_allocate_nothing() {
    for (name, model) in [("paper", Model::paper()), ("six strains", six_strains())] {
        let n = 24;
        let samples: Vec<_> = (0..n).map(|i| sample(&model, i, n)).collect();
        // Free tip force; and a variant through the other code paths: an orthogonal
        // force model at mid-body and tip, actuator length errors and a force prior.
        let variants = [
            EstimatorSettings { force_points: vec![model.length], ..Default::default() },
            EstimatorSettings {
                force_points: vec![0.5 * model.length, model.length],
                force_model: ForceModel::Orthogonal,
                actuator_sigma: Some(1e-4),
                force_prior_sigma: Some(5.0),
                ..Default::default()
            },
        ];
        for (v, settings) in variants.into_iter().enumerate() {
            let free = v == 0;
            // The tracker: each sample warm-starts from the last; the first two fill
            // the storage (the estimator's and the caller's `out`).
            let mut tracker = Tracker::new(Estimator::new(&model, settings.clone()).unwrap());
            let mut out = Estimate::default();
            let mut counts = Vec::new();
            for (i, (truth, f)) in samples.iter().enumerate() {
                let (c, r) =
                    allocations(|| tracker.update_into(&truth.actuator_lengths, &truth.sensor_lengths, &mut out));
                r.unwrap();
                assert_eq!(out.status, EstimateStatus::Ok, "{name} variant {v} sample {i}");
                assert!(out.converged);
                if free {
                    // Noise-free data: the force back to the forward solves' tolerance.
                    assert!((out.forces[0] - f).norm() < 1e-6, "{name} sample {i}: {:?}", out.forces[0]);
                }
                if i >= 2 {
                    counts.push(c);
                }
            }
            assert!(counts.iter().all(|&c| c == 0), "{name} variant {v}: allocations per tracker sample {counts:?}");
            // The owned form allocates only the estimate it returns.
            let (truth, _) = &samples[n / 2];
            let (c_owned, e) = allocations(|| tracker.update(&truth.actuator_lengths, &truth.sensor_lengths).unwrap());
            assert_eq!(e.status, EstimateStatus::Ok);
            assert!(c_owned <= 16, "{name} variant {v}: Tracker::update allocated {c_owned} times");

            // Warm estimates from the previous sample's estimate.
            let mut est = Estimator::new(&model, settings).unwrap();
            let mut start = est.estimate(&samples[0].0.actuator_lengths, &samples[0].0.sensor_lengths, None).unwrap();
            let mut out = Estimate::default();
            let mut counts = Vec::new();
            for (i, (truth, _)) in samples.iter().enumerate().skip(1) {
                let (c, r) = allocations(|| {
                    est.estimate_into(&truth.actuator_lengths, &truth.sensor_lengths, Some(&start), &mut out)
                });
                r.unwrap();
                assert_eq!(out.status, EstimateStatus::Ok, "{name} variant {v} sample {i}");
                assert_eq!(out.start, gvs_core::estimation::StartPoint::Warm);
                if i >= 3 {
                    counts.push(c);
                }
                let (c_copy, ()) = allocations(|| start.clone_from(&out));
                assert_eq!(c_copy, 0, "clone_from into an estimate of the same shape");
            }
            assert!(counts.iter().all(|&c| c == 0), "{name} variant {v}: allocations per warm estimate {counts:?}");
            let (truth, _) = &samples[n - 1];
            let (c_owned, e) =
                allocations(|| est.estimate(&truth.actuator_lengths, &truth.sensor_lengths, Some(&start)).unwrap());
            assert_eq!(e.status, EstimateStatus::Ok);
            assert!(c_owned <= 16, "{name} variant {v}: Estimator::estimate allocated {c_owned} times");
            println!(
                "{name} variant {v}: owned Tracker::update / Estimator::estimate allocate only the result: {c_owned}"
            );
        }
    }
}
