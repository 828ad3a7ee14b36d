//! Trust of an estimate (issue 8): convergence verified on the exact reduced
//! Jacobian, the chi-square fit status, observability before iterating, the
//! wall-time bound and restarts, on the paper's 18-DOF basis and on a variant
//! with all six strains active.

use gvs_core::estimation::{Estimate, EstimateStatus, Estimator, EstimatorSettings, StartPoint, Tracker};
use gvs_core::{Error, LoadSpec, Model, SolveOptions, StaticSolution};
use nalgebra::Vector3;
use std::time::Instant;

use crate::common;
use crate::common::PAPER;
const S7: [f64; 6] = common::CONFIGURATIONS[6].1;
const S3: [f64; 6] = common::CONFIGURATIONS[2].1;

fn paper() -> Model {
    Model::from_toml_str(PAPER).unwrap()
}

/// The paper robot with all six strains active (torsion, shear and elongation
/// quadratic, bending cubic: 2 x 20 DOF), from the bundled text.
fn six_strains() -> Model {
    let line = "strain = { bend_y = 3, bend_z = 3, elongation = 0 }";
    assert_eq!(PAPER.matches(line).count(), 2);
    let text = PAPER
        .replace(line, "strain = { torsion = 2, bend_y = 3, bend_z = 3, elongation = 2, shear_y = 2, shear_z = 2 }");
    let m = Model::from_toml_str(&text).unwrap();
    assert_eq!(m.n_dof, 40);
    m
}

fn simulate(model: &Model, rods: &[f64; 6], f: Vector3<f64>) -> StaticSolution {
    let act = model.actuation_from_rod_lengths(rods).unwrap();
    let loads = [LoadSpec { at: model.length, force: f, moment: Vector3::zeros() }];
    model.solve(&act, &loads, None, None, &SolveOptions::default()).unwrap()
}

fn estimator(model: &Model, f: impl FnOnce(&mut EstimatorSettings)) -> Estimator {
    let mut s = EstimatorSettings { force_points: vec![model.length], ..Default::default() };
    f(&mut s);
    Estimator::new(model, s).unwrap()
}

#[test]
fn tracker_after_a_jump_converges_to_the_true_minimum() {
    // Found by a seeded search: before the fix the second sample stopped after 2
    // chord steps on the first sample's reduced Jacobian at a point that is no
    // minimum (0.575 N force error, cost 0.894 on noise-free data) and reported
    // converged; refresh_every = 0 gave the right answer.
    let model = paper();
    let f1 = Vector3::new(-0.083582340594609, -0.14055278853578668, -0.41070535666337826);
    let f2 = Vector3::new(-1.2625410472238654, 1.9274031424420195, -2.521652326801615);
    let (t1, t2) = (simulate(&model, &S7, f1), simulate(&model, &S7, f2));
    let tol = EstimatorSettings::default().gradient_tolerance;
    for refresh_every in [10, 0] {
        let mut tracker = Tracker::new(estimator(&model, |_| {}));
        tracker.refresh_every = refresh_every;
        tracker.update(&t1.actuator_lengths, &t1.sensor_lengths).unwrap();
        let e = tracker.update(&t2.actuator_lengths, &t2.sensor_lengths).unwrap();
        let err = (e.forces[0] - f2).norm();
        println!(
            "refresh_every {refresh_every}: force error {err:.3e} N, cost {:.3e}, optimality {:.3e}, {} iterations",
            e.cost, e.optimality, e.iterations
        );
        assert!(e.converged && e.jacobian_fresh && e.status == EstimateStatus::Ok);
        // Noise-free: the minimum is the truth; the step tolerance (1e-8 relative) bounds the error.
        assert!(err < 1e-6, "force error {err}");
        assert!(e.cost < 1e-12, "cost {}", e.cost);
        assert!(e.optimality <= tol);
    }
}

fn misfit_cases(model: &Model, name: &str) {
    let f = Vector3::new(0.3, -0.6, 0.8);
    let truth = simulate(model, &S3, f);
    let mut tracker = Tracker::new(estimator(model, |_| {}));
    let good = tracker.update(&truth.actuator_lengths, &truth.sensor_lengths).unwrap();
    assert_eq!(good.status, EstimateStatus::Ok, "{name}");
    assert!(
        good.p_value > 0.5 && good.degrees_of_freedom == 15,
        "{name}: {} {}",
        good.p_value,
        good.degrees_of_freedom
    );
    // A 5 m reading on a 43 mm sensor piece: a verified minimum, but implausible.
    let mut ys = truth.sensor_lengths.clone();
    ys[4] = 5.0;
    let t0 = Instant::now();
    let bad = tracker.update(&truth.actuator_lengths, &ys).unwrap();
    println!(
        "{name}, 5 m reading: status {:?}, chi2 {:.3e}, p {:.1e}, worst {:?}, start {:?}, {:.1} ms",
        bad.status,
        bad.chi2,
        bad.p_value,
        bad.worst_sensors,
        bad.start,
        1e3 * t0.elapsed().as_secs_f64()
    );
    assert_eq!(bad.status, EstimateStatus::Misfit, "{name}");
    assert!(bad.p_value < 1e-6 && bad.chi2 > 1e6);
    assert_eq!(bad.worst_sensors[0], 4, "{name}");
    // The misfit does not warm-start the next sample: that one starts from the good one
    // and reproduces its answer.
    let next = tracker.update(&truth.actuator_lengths, &truth.sensor_lengths).unwrap();
    assert_eq!(next.status, EstimateStatus::Ok);
    assert_eq!(next.start, StartPoint::Warm);
    assert!((next.forces[0] - f).norm() < 1e-6, "{name}");
    assert!(!bad.converged, "a gross misfit is not iterated");
    assert!(t0.elapsed().as_secs_f64() < 0.1);
    // 1e300 m: the cost is not finite; never converged, misfit, sensor named.
    ys[4] = 1e300;
    let inf = tracker.update(&truth.actuator_lengths, &ys).unwrap();
    assert_eq!(inf.status, EstimateStatus::Misfit);
    assert!(!inf.converged && !inf.cost.is_finite() && inf.p_value == 0.0);
    assert_eq!(inf.worst_sensors[0], 4);
}

#[test]
fn implausible_readings_are_misfits_naming_the_sensor() {
    misfit_cases(&paper(), "paper");
    misfit_cases(&six_strains(), "six strains");
}

#[test]
fn chi_square_p_value_matches_known_quantiles() {
    // Tables: chi2(15) upper 5 % point 24.996, 1 % point 30.578; chi2(1) at 3.841 -> 0.05.
    use gvs_core::estimation::chi_square_sf;
    assert!((chi_square_sf(24.996, 15) - 0.05).abs() < 1e-4);
    assert!((chi_square_sf(30.578, 15) - 0.01).abs() < 1e-4);
    assert!((chi_square_sf(3.841, 1) - 0.05).abs() < 1e-4);
    assert!(chi_square_sf(f64::INFINITY, 15) == 0.0 && chi_square_sf(f64::NAN, 15) == 0.0);
    assert!(chi_square_sf(1.0, 0).is_nan());
}

#[test]
fn unobservable_directions_are_found_before_iterating() {
    for (name, model) in [("paper", paper()), ("six strains", six_strains())] {
        let f = Vector3::new(0.3, -0.6, 0.8);
        let truth = simulate(&model, &S7, f);
        let mut mask = vec![false; 18];
        mask[7] = true;
        let mut one = estimator(&model, |s| s.sensor_mask = Some(mask.clone()));
        // Best of three identical calls: the bound is on the work, not on a busy machine.
        let mut ms = f64::INFINITY;
        let mut err = None;
        for _ in 0..3 {
            let t0 = Instant::now();
            err = Some(one.estimate(&truth.actuator_lengths, &truth.sensor_lengths, None).unwrap_err());
            ms = ms.min(1e3 * t0.elapsed().as_secs_f64());
        }
        let err = err.unwrap();
        println!("{name}, one sensor, 3-D force: error after {ms:.2} ms: {err}");
        match &err {
            Error::InvalidArgument { argument, message } => {
                assert_eq!(argument, "sensor_mask");
                assert!(message.contains("(2 of 3") && message.contains("point 0"), "{message}");
            }
            other => panic!("{other}"),
        }
        // The bound (a converged 12 N answer after 5-9 s before the check).
        assert!(ms < 10.0, "{ms} ms");
        // With a prior: the two unseen directions fall back to it and are flagged.
        let mut prior = estimator(&model, |s| {
            s.sensor_mask = Some(mask.clone());
            s.force_prior_sigma = Some(2.0);
        });
        let e = prior.estimate(&truth.actuator_lengths, &truth.sensor_lengths, None).unwrap();
        assert_eq!(e.status, EstimateStatus::Unobservable, "{name}");
        assert_eq!(e.unobservable_directions.len(), 2);
        assert_eq!(e.degrees_of_freedom, 1); // 1 sensor + 3 prior rows - 3 forces
        for d in &e.unobservable_directions {
            // Unit and orthogonal to what the sensor sees; the estimate holds the prior mean there.
            assert!((d[0].norm() - 1.0).abs() < 1e-12);
            assert!(d[0].dot(&e.forces[0]).abs() < 1e-6 * 2.0, "{name}: {}", d[0].dot(&e.forces[0]));
        }
    }
}

#[test]
fn every_call_is_bounded_in_time() {
    let model = paper();
    let truth = simulate(&model, &S7, Vector3::new(0.3, -0.6, 0.8));
    let mut tiny = estimator(&model, |s| s.max_time_s = 2e-4);
    let t0 = Instant::now();
    let err = tiny.estimate(&truth.actuator_lengths, &truth.sensor_lengths, None).unwrap_err();
    let ms = 1e3 * t0.elapsed().as_secs_f64();
    println!("max_time_s = 0.2 ms: {err} after {ms:.2} ms");
    match err {
        Error::EstimateNotConverged { reason, estimate } => {
            assert!(reason.contains("max_time_s"), "{reason}");
            assert_eq!(estimate.status, EstimateStatus::NotConverged);
            assert!(!estimate.converged && estimate.q.len() == 18);
        }
        // The first forward solve itself may be what runs out of time.
        Error::NotConverged(f) => assert!(f.reason.contains("time limit"), "{}", f.reason),
        other => panic!("{other}"),
    }
    assert!(ms < 50.0, "{ms} ms");
    // Readings scaled a thousandfold (a misplaced decimal point in a log) with the default
    // bound: an answer or a typed error, within the bound plus a generous margin.
    let ys: Vec<f64> = truth.sensor_lengths.iter().map(|y| 1e3 * y).collect();
    let mut est = estimator(&model, |_| {});
    let t0 = Instant::now();
    let out = est.estimate(&truth.actuator_lengths, &ys, None);
    let s = t0.elapsed().as_secs_f64();
    println!("readings x 1000: {:?} in {s:.3} s", out.as_ref().map(|e| e.status));
    assert!(s < 0.5 + 0.5, "{s} s");
    let e = out.unwrap();
    assert_eq!(e.status, EstimateStatus::Misfit);
    assert!(s < 0.05, "a gross misfit answers at once: {s} s");
}

#[test]
fn a_failed_warm_start_restarts_from_zero_force() {
    let model = paper();
    let f = Vector3::new(0.3, -0.6, 0.8);
    let far = simulate(&model, &common::CONFIGURATIONS[4].1, Vector3::new(2.5, 2.5, -2.5));
    let truth = simulate(&model, &S3, f);
    let mut probe = estimator(&model, |_| {});
    let start: Estimate = probe.estimate(&far.actuator_lengths, &far.sensor_lengths, None).unwrap();
    let cold = probe.estimate(&truth.actuator_lengths, &truth.sensor_lengths, None).unwrap();
    // Iterations enough from zero force, too few from the far start.
    let n = cold.iterations;
    let mut est = estimator(&model, |s| s.max_iterations = n);
    let e = est.estimate(&truth.actuator_lengths, &truth.sensor_lengths, Some(&start)).unwrap();
    println!(
        "max_iterations {n}: start {:?}, status {:?}, error {:.2e} N",
        e.start,
        e.status,
        (e.forces[0] - f).norm()
    );
    assert_eq!(e.start, StartPoint::ZeroForce);
    assert_eq!(e.status, EstimateStatus::Ok);
    assert!((e.forces[0] - f).norm() < 1e-6);
}

#[test]
fn six_strain_variant_round_trips_with_status_ok() {
    let model = six_strains();
    let f = Vector3::new(0.3, -0.6, 0.8);
    let truth = simulate(&model, &S7, f);
    let mut tracker = Tracker::new(estimator(&model, |_| {}));
    let e = tracker.update(&truth.actuator_lengths, &truth.sensor_lengths).unwrap();
    assert_eq!(e.status, EstimateStatus::Ok);
    assert!((e.forces[0] - f).norm() < 1e-6, "{:?}", e.forces[0]);
    let f2 = Vector3::new(-1.2, 1.9, -2.5);
    let t2 = simulate(&model, &S7, f2);
    let e2 = tracker.update(&t2.actuator_lengths, &t2.sensor_lengths).unwrap();
    assert!(e2.converged && e2.status == EstimateStatus::Ok);
    assert!((e2.forces[0] - f2).norm() < 1e-6, "{:?}", e2.forces[0]);
}
