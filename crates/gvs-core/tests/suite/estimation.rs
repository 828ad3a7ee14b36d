//! Estimation (M10) on the paper robot: noise-free round trips, predicted vs
//! empirical covariance, the prior on unobservable directions, the orthogonal
//! force model, and a sensor mask.

use gvs_core::estimation::{Estimate, Estimator, EstimatorSettings, ForceModel, Tracker};
use gvs_core::{LoadSpec, Model, SolveOptions, StaticSolution};
use nalgebra::Vector3;

use crate::common;
use crate::common::PAPER;
const S5: [f64; 6] = common::CONFIGURATIONS[4].1;
const S6: [f64; 6] = common::CONFIGURATIONS[5].1;
const S7: [f64; 6] = common::CONFIGURATIONS[6].1;

fn model() -> Model {
    Model::from_toml_str(PAPER).unwrap()
}

/// Forward-solves the paper robot with forces (global) at arc lengths.
fn simulate(model: &Model, rods: &[f64; 6], forces: &[(f64, Vector3<f64>)]) -> StaticSolution {
    let act = model.actuation_from_rod_lengths(rods).unwrap();
    let loads: Vec<LoadSpec> =
        forces.iter().map(|(at, f)| LoadSpec { at: *at, force: *f, moment: Vector3::zeros() }).collect();
    model.solve(&act, &loads, None, None, &SolveOptions::default()).unwrap()
}

fn estimator(model: &Model, points: &[f64], f: impl FnOnce(&mut EstimatorSettings)) -> Estimator {
    let mut s = EstimatorSettings { force_points: points.to_vec(), ..Default::default() };
    f(&mut s);
    Estimator::new(model, s).unwrap()
}

fn max_q_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn noise_free_round_trips_recover_forces_and_shape() {
    let model = model();
    let tip = model.length;
    let mid = 0.16;
    type Case = (&'static str, [f64; 6], Vec<(f64, Vector3<f64>)>);
    let cases: Vec<Case> = vec![
        ("S7 tip", S7, vec![(tip, Vector3::new(0.5, -1.0, 1.5))]),
        ("S5 tip", S5, vec![(tip, Vector3::new(-0.8, 0.6, 1.0))]),
        ("S6 tip, lateral", S6, vec![(tip, Vector3::new(0.0, 1.2, -0.7))]),
        ("S7 middle", S7, vec![(mid, Vector3::new(0.3, 1.0, -0.5))]),
        ("S7 tip + middle", S7, vec![(tip, Vector3::new(0.4, 0.5, 1.0)), (mid, Vector3::new(-0.2, -1.0, 0.6))]),
    ];
    println!("case               |F - F_true| (N)   shape error (m)   iterations");
    for (name, rods, forces) in cases {
        let truth = simulate(&model, &rods, &forces);
        let points: Vec<f64> = forces.iter().map(|(a, _)| *a).collect();
        let mut est = if name.starts_with("S6") {
            // Straight S6: the tangential direction is unobservable (locked rods carry it);
            // estimate the lateral components only.
            estimator(&model, &points, |s| s.force_model = ForceModel::Orthogonal)
        } else {
            estimator(&model, &points, |_| {})
        };
        let e = est.estimate(&truth.actuator_lengths, &truth.sensor_lengths, None).unwrap();
        let ferr = forces.iter().zip(&e.forces).map(|((_, f), g)| (f - g).norm()).fold(0.0, f64::max);
        let xs: Vec<f64> = (0..=20).map(|i| model.length * i as f64 / 20.0).collect();
        let pe = StaticSolution { q: e.q.clone(), ..truth.clone() }.frames(&model, &xs).unwrap();
        let pt = truth.frames(&model, &xs).unwrap();
        let serr = pe.iter().zip(&pt).map(|(a, b)| (a.p - b.p).norm()).fold(0.0, f64::max);
        println!("{name:18} {ferr:.3e}          {serr:.3e}         {}", e.iterations);
        assert!(e.converged, "{name}");
        assert!(ferr < 1e-6, "{name}: force error {ferr}");
        assert!(serr < 1e-6, "{name}: shape error {serr}");
        assert!(max_q_diff(&e.u, &truth.u) < 1e-5, "{name}: rod forces");
    }
}

/// xorshift64* with Box-Muller: a fixed-seed Gaussian source for the tests.
struct Rng(u64);
impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

#[test]
fn predicted_covariance_matches_the_empirical_one() {
    let model = model();
    let f_true = Vector3::new(0.5, -1.0, 1.5);
    let truth = simulate(&model, &S7, &[(model.length, f_true)]);
    let sigma = 2e-4;
    let mut est = estimator(&model, &[model.length], |s| s.sensor_sigma = sigma);
    let clean = est.estimate(&truth.actuator_lengths, &truth.sensor_lengths, None).unwrap();
    let predicted = clean.force_covariance.clone();
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let trials = 300;
    let mut samples = Vec::with_capacity(trials);
    for _ in 0..trials {
        let ys: Vec<f64> = truth.sensor_lengths.iter().map(|y| y + sigma * rng.gauss()).collect();
        let e = est.estimate(&truth.actuator_lengths, &ys, None).unwrap();
        samples.push(e.forces[0]);
    }
    let mean = samples.iter().fold(Vector3::zeros(), |a, s| a + s) / trials as f64;
    let mut emp = nalgebra::Matrix3::zeros();
    for s in &samples {
        emp += (s - mean) * (s - mean).transpose();
    }
    emp /= (trials - 1) as f64;
    // Compare along the eigen-directions of the prediction.
    let eig = nalgebra::SymmetricEigen::new(predicted.fixed_view::<3, 3>(0, 0).into_owned());
    println!("direction std (N): predicted vs empirical over {trials} trials (seeded)");
    for i in 0..3 {
        let v = eig.eigenvectors.column(i);
        let pv = eig.eigenvalues[i];
        let ev = (v.transpose() * emp * v)[0];
        println!(
            "  {:?}: {:.4} vs {:.4}",
            v.iter().map(|x| (x * 1e3).round() / 1e3).collect::<Vec<_>>(),
            pv.sqrt(),
            ev.sqrt()
        );
        assert!((ev / pv - 1.0).abs() < 0.2, "variance ratio {} along {v:?}", ev / pv);
    }
    assert!((mean - f_true).norm() < 4.0 * (predicted.trace() / trials as f64).sqrt());
}

#[test]
fn prior_holds_the_unobservable_tangential_direction() {
    let model = model();
    // Straight S6: a tip force along the backbone (local x) is carried by the locked rods.
    let f_true = Vector3::new(0.0, 0.8, -0.6);
    let truth = simulate(&model, &S6, &[(model.length, f_true)]);
    let sf = 2.0;
    let mut est = estimator(&model, &[model.length], |s| s.force_prior_sigma = Some(sf));
    let e = est.estimate(&truth.actuator_lengths, &truth.sensor_lengths, None).unwrap();
    let obs = e.observability.clone().unwrap()[0];
    println!("S6 local force {:?}, std {:?}, observability {:?}", e.forces_local[0], e.force_std_local[0], obs);
    // Gravity makes the tangent weakly observable (observability about 0.08): the estimate
    // stays within a tenth of the prior sigma of the prior mean, its std near the prior's.
    assert!(e.forces_local[0][0].abs() < 0.1 * sf, "tangential estimate {}", e.forces_local[0][0]);
    assert!((e.force_std_local[0][0] - sf).abs() < 0.1 * sf, "tangential std {}", e.force_std_local[0][0]);
    assert!(obs[0] < 0.15 && obs[1] > 0.98 && obs[2] > 0.98, "{obs:?}");
    // Lateral components still recovered: the prior shrinks them by about
    // posterior variance / prior variance (~1.3 % here), so 3 % of |F| bounds it.
    for i in 1..3 {
        assert!((e.forces_local[0][i] - f_true[i]).abs() < 0.03, "local axis {i}: {:?}", e.forces_local[0]);
    }
    // Without the prior only the data inform the tangent: its std must follow from
    // information additivity, 1/s_data^2 = 1/s_post^2 - 1/s_prior^2 (within 20 %), or,
    // where the normal matrix is singular to working precision, a clear error.
    let s_post = e.force_std_local[0][0];
    let s_data = 1.0 / (1.0 / (s_post * s_post) - 1.0 / (sf * sf)).sqrt();
    let mut bare = estimator(&model, &[model.length], |_| {});
    match bare.estimate(&truth.actuator_lengths, &truth.sensor_lengths, None) {
        Err(gvs_core::Error::InvalidArgument { message, .. }) => assert!(message.contains("observable"), "{message}"),
        Ok(b) => {
            let s = b.force_std_local[0][0];
            println!("S6 without prior: tangential std {s:.3} N, from the prior run {s_data:.3} N");
            assert!((s / s_data - 1.0).abs() < 0.2, "tangential std {s} vs {s_data}");
            assert!(s > 5.0 * b.force_std_local[0][1].max(b.force_std_local[0][2]));
        }
        Err(other) => panic!("unexpected {other}"),
    }
}

#[test]
fn orthogonal_model_recovers_orthogonal_forces_and_shows_its_bias() {
    let model = model();
    let base = simulate(&model, &S7, &[]);
    let tip = base.frames(&model, &[model.length]).unwrap()[0];
    // An orthogonal force at the loaded configuration: iterate the direction to the loaded tangent.
    let mut f = tip.r * Vector3::new(0.0, 0.8, -1.2);
    for _ in 0..30 {
        let s = simulate(&model, &S7, &[(model.length, f)]);
        let t = s.frames(&model, &[model.length]).unwrap()[0].r.column(0).into_owned();
        f -= t * t.dot(&f);
    }
    let truth = simulate(&model, &S7, &[(model.length, f)]);
    let t = truth.frames(&model, &[model.length]).unwrap()[0].r.column(0).into_owned();
    assert!(f.dot(&t).abs() < 1e-9);
    let mut est = estimator(&model, &[model.length], |s| s.force_model = ForceModel::Orthogonal);
    let e = est.estimate(&truth.actuator_lengths, &truth.sensor_lengths, None).unwrap();
    assert!((e.forces[0] - f).norm() < 1e-6, "{:?} vs {f:?}", e.forces[0]);
    // With a tangential component the orthogonal model cannot fit: it reports a biased force
    // (and a non-zero residual), while the free model recovers it.
    let f2 = f + t * 1.0;
    let truth2 = simulate(&model, &S7, &[(model.length, f2)]);
    let e2 = est.estimate(&truth2.actuator_lengths, &truth2.sensor_lengths, None).unwrap();
    let mut free = estimator(&model, &[model.length], |_| {});
    let e3 = free.estimate(&truth2.actuator_lengths, &truth2.sensor_lengths, None).unwrap();
    let bias = (e2.forces[0] - f2).norm();
    println!(
        "orthogonal model with a 1 N tangential component: bias {bias:.3} N, cost {:.3e}; free model error {:.2e} N",
        e2.cost,
        (e3.forces[0] - f2).norm()
    );
    assert!(bias > 0.3, "bias {bias}");
    assert!(e2.cost > 1e-6);
    assert!((e3.forces[0] - f2).norm() < 1e-6);
}

#[test]
fn three_masked_sensors_still_recover_orthogonal_tip_forces() {
    let model = model();
    let mut mask = vec![true; 18];
    for i in [2, 7, 13] {
        mask[i] = false;
    }
    let mut est = estimator(&model, &[model.length], |s| {
        s.sensor_mask = Some(mask.clone());
        s.force_model = ForceModel::Orthogonal;
    });
    for dir in 0..4 {
        let a = std::f64::consts::FRAC_PI_2 * dir as f64 + 0.3;
        let base = simulate(&model, &S7, &[]);
        let r = base.frames(&model, &[model.length]).unwrap()[0].r;
        let mut f = r * Vector3::new(0.0, a.cos(), a.sin()) * 1.5;
        for _ in 0..30 {
            let s = simulate(&model, &S7, &[(model.length, f)]);
            let t = s.frames(&model, &[model.length]).unwrap()[0].r.column(0).into_owned();
            f -= t * t.dot(&f);
        }
        let truth = simulate(&model, &S7, &[(model.length, f)]);
        let mut ys = truth.sensor_lengths.clone();
        for i in [2, 7, 13] {
            ys[i] = f64::NAN; // broken sensors
        }
        let e = est.estimate(&truth.actuator_lengths, &ys, None).unwrap();
        assert!((e.forces[0] - f).norm() < 1e-6, "direction {dir}: {:?} vs {f:?}", e.forces[0]);
        assert!(e.sensor_residuals[2].is_nan());
    }
}

#[test]
fn tracker_follows_a_slow_trajectory_and_recovers_after_a_bad_sample() {
    let model = model();
    let mut tracker = Tracker::new(estimator(&model, &[model.length], |_| {}));
    let mut last: Option<Estimate> = None;
    for i in 0..5 {
        let mut rods = S7;
        rods[0] += 2e-4 * i as f64;
        let f = Vector3::new(0.2, -0.5 + 0.05 * i as f64, 1.0);
        let truth = simulate(&model, &rods, &[(model.length, f)]);
        if i == 3 {
            let bad = vec![f64::NAN; 18];
            assert!(tracker.update(&truth.actuator_lengths, &bad).is_err());
        }
        let e = tracker.update(&truth.actuator_lengths, &truth.sensor_lengths).unwrap();
        assert!((e.forces[0] - f).norm() < 1e-6, "sample {i}");
        last = Some(e);
    }
    // Chord steps with the previous sample's reduced Jacobian converge linearly but cheaply.
    let last = last.unwrap();
    println!("tracker: last sample {} iterations, fresh Jacobian {}", last.iterations, last.jacobian_fresh);
    assert!(last.iterations <= 8);
}

#[test]
fn bad_input_is_rejected_with_the_argument_named() {
    let model = model();
    let mut est = estimator(&model, &[model.length], |_| {});
    let ya = vec![0.0; 6];
    let err = est.estimate(&ya[..5], &[0.0; 18], None).unwrap_err().to_string();
    assert!(err.contains("actuator_lengths") && err.contains("(6,)"), "{err}");
    let mut ys = vec![0.0; 18];
    ys[4] = f64::INFINITY;
    let err = est.estimate(&ya, &ys, None).unwrap_err().to_string();
    assert!(err.contains("sensor_lengths") && err.contains("[4]"), "{err}");
    let err = Estimator::new(&model, EstimatorSettings { force_points: vec![0.5], ..Default::default() })
        .unwrap_err()
        .to_string();
    assert!(err.contains("force_points"), "{err}");
    assert!(ForceModel::parse("normal").is_err());
}

#[test]
fn force_cone_and_rod_force_box_are_respected() {
    let model = model();
    let f_true = Vector3::new(0.5, -1.0, 1.5); // |f| = 1.87 N
    let truth = simulate(&model, &S7, &[(model.length, f_true)]);
    let fmax = 1.2;
    let mut est = estimator(&model, &[model.length], |s| s.max_force = Some(fmax));
    let e = est.estimate(&truth.actuator_lengths, &truth.sensor_lengths, None).unwrap();
    let norm = e.forces[0].norm();
    println!(
        "cone F_max = {fmax} N: |f| = {norm:.9} N, direction cosine with the truth {:.4}",
        e.forces[0].dot(&f_true) / (norm * f_true.norm())
    );
    assert!((norm - fmax).abs() < 1e-6, "|f| = {norm}");
    // Optimal on the cone: no feasible candidate fits better, e.g. the truth scaled onto it.
    let cost_of = |f: Vector3<f64>| {
        let s = simulate(&model, &S7, &[(model.length, f)]);
        let sigma = EstimatorSettings::default().sensor_sigma;
        0.5 * s.sensor_lengths.iter().zip(&truth.sensor_lengths).map(|(a, b)| ((a - b) / sigma).powi(2)).sum::<f64>()
    };
    let scaled = f_true * (fmax / f_true.norm());
    println!("cost on the cone: estimate {:.6}, scaled truth {:.6}", e.cost, cost_of(scaled));
    // The estimate's cost is that of its force: the two forward solves agree to
    // their tolerance (1e-10 relative residual, about 1e-12 m in each length), so
    // the costs may differ by about sum_i |r_i / sigma| * 1e-12 m / sigma, about 3e-8 here.
    assert!((e.cost - cost_of(e.forces[0])).abs() < 1e-7 * (1.0 + e.cost));
    assert!(e.cost < cost_of(scaled));
    // A loose cone changes nothing.
    let mut loose = estimator(&model, &[model.length], |s| s.max_force = Some(10.0));
    let e2 = loose.estimate(&truth.actuator_lengths, &truth.sensor_lengths, None).unwrap();
    assert!((e2.forces[0] - f_true).norm() < 1e-6);
    // Rod force box tighter than the true rod forces: every estimated rod force within it.
    let umax = truth.u.iter().fold(0.0f64, |a, u| a.max(u.abs()));
    let lim = 0.8 * umax;
    let mut boxed = estimator(&model, &[model.length], |s| s.actuator_force_limits = Some((-lim, lim)));
    let e3 = boxed.estimate(&truth.actuator_lengths, &truth.sensor_lengths, None).unwrap();
    println!("box |u| <= {lim:.3} N: u = {:?}", e3.u);
    assert!(e3.u.iter().all(|u| u.abs() <= lim * (1.0 + 1e-4)), "{:?}", e3.u);
    let bad = Estimator::new(&model, EstimatorSettings { max_force: Some(-1.0), ..Default::default() });
    assert!(bad.unwrap_err().to_string().contains("max_force"));
}

/// `forget` returns a used estimator to a new one's state: after other estimates
/// (whose last good estimate, reduced Jacobian and stability it would otherwise keep),
/// its answers are bitwise a new estimator's: cold, warm-started, and on an
/// implausible fit (a gross sensor error), where an estimator with a memory tries a
/// restart from its last good estimate.
#[test]
fn forget_makes_a_used_estimator_answer_as_a_new_one() {
    let model = model();
    let tip = model.length;
    // a prior holds the tangential tip force, which these sensors do not observe
    let settings = |s: &mut EstimatorSettings| {
        s.sensor_sigma = 1e-4;
        s.force_prior_sigma = Some(5.0);
    };
    let a = simulate(&model, &S7, &[(tip, Vector3::new(0.4, -0.2, 0.6))]);
    let b = simulate(&model, &S7, &[(tip, Vector3::new(0.45, -0.25, 0.62))]);
    let mut gross = b.sensor_lengths.clone();
    for i in [1, 7, 12] {
        gross[i] += 3e-3; // 30 sigma
    }
    let ea = estimator(&model, &[tip], settings).estimate(&a.actuator_lengths, &a.sensor_lengths, None).unwrap();
    for (ys, start) in [(&b.sensor_lengths, Some(&ea)), (&b.sensor_lengths, None), (&gross, None)] {
        let fresh = estimator(&model, &[tip], settings).estimate(&b.actuator_lengths, ys, start).unwrap();
        let mut forgetting = estimator(&model, &[tip], settings);
        forgetting.estimate(&a.actuator_lengths, &a.sensor_lengths, None).unwrap();
        forgetting.forget();
        let again = forgetting.estimate(&b.actuator_lengths, ys, start).unwrap();
        assert_eq!(again.q, fresh.q);
        assert_eq!(again.forces, fresh.forces);
        assert_eq!(again.force_covariance, fresh.force_covariance);
        assert_eq!(again.iterations, fresh.iterations);
        assert_eq!(again.status, fresh.status);
        assert_eq!(again.start, fresh.start);
        assert_eq!(again.jacobian_fresh, fresh.jacobian_fresh);
    }
}

/// The reported cost is `1/2 |W r|^2` recomputed here from the reported parts:
/// sensor residuals over `sensor_sigma`, actuator length errors over
/// `actuator_sigma` and forces over `force_prior_sigma`, on a sample whose rod
/// lengths are several sigma off (so that every weighted row is far from zero and a
/// wrong weighting of any of them shows), and `chi2 = 2 cost`.
#[test]
fn cost_is_the_weighted_sum_of_squares_of_its_parts() {
    let model = model();
    let tip = model.length;
    let f = Vector3::new(0.6, -0.4, 0.9);
    let sol = simulate(&model, &S6, &[(tip, f)]);
    let (sa, ss, sf) = (5e-5, 2e-5, 2.0);
    let offsets = [20.0 * sa, -15.0 * sa, 12.0 * sa, -25.0 * sa, 18.0 * sa, -10.0 * sa];
    let ya: Vec<f64> = sol.actuator_lengths.iter().zip(offsets).map(|(y, d)| y + d).collect();
    let mut ys = sol.sensor_lengths.clone();
    ys.iter_mut().enumerate().for_each(|(i, y)| *y += 1.5 * ss * ((i % 5) as f64 - 2.0));
    let mut est = estimator(&model, &[tip], |s| {
        s.sensor_sigma = ss;
        s.actuator_sigma = Some(sa);
        s.force_prior_sigma = Some(sf);
    });
    let e = est.estimate(&ya, &ys, None).unwrap();
    let sensors: f64 = e.sensor_residuals.iter().map(|r| (r / ss).powi(2)).sum();
    let rods: f64 = e.actuator_length_errors.iter().map(|d| (d / sa).powi(2)).sum();
    let prior: f64 = e.forces.iter().map(|f| (f / sf).norm_squared()).sum();
    // every part carries weight, and some rod errors are larger than their sigma
    assert!(rods > 4.0 && sensors > 1.0 && prior > 0.1, "{rods} {sensors} {prior}");
    assert!(e.actuator_length_errors.iter().any(|d| d.abs() > 2.0 * sa), "{:?}", e.actuator_length_errors);
    let cost = 0.5 * (sensors + rods + prior);
    assert!((e.cost - cost).abs() <= 1e-12 * cost, "cost {} vs {cost}", e.cost);
    assert!((e.chi2 - 2.0 * e.cost).abs() <= 1e-12 * e.chi2);
    for (k, nr) in e.normalized_residuals.iter().enumerate() {
        assert!((nr - e.sensor_residuals[k] / ss).abs() <= 1e-12 * nr.abs().max(1.0));
    }
}
