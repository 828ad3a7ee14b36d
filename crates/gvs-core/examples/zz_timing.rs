use gvs_core::sensitivity::{Frame, SensitivityAnalysis, SensitivityVariant};
use gvs_core::solver::evaluate_system;
use gvs_core::statics::sensor_jacobian;
use gvs_core::{Model, SolveOptions, StaticsInput, Workspace};
use std::time::Instant;
fn t<F: FnMut()>(name: &str, mut f: F) {
    for _ in 0..200 {
        f();
    }
    let mut v = vec![];
    for _ in 0..15 {
        let t0 = Instant::now();
        for _ in 0..200 {
            f();
        }
        v.push(t0.elapsed().as_secs_f64() / 200.0 * 1e6);
    }
    v.sort_by(f64::total_cmp);
    println!("{name:30} {:8.2} us", v[7]);
}
fn main() {
    let model = Model::from_toml_str(include_str!("../../../python/rdsr/robots/rdsr_2module.toml")).unwrap();
    let act = model.actuation_from_rod_lengths(&[0.15, 0.16, 0.16, 0.29, 0.32, 0.29]).unwrap();
    let sol = model.solve(&act, &[], None, None, &SolveOptions::default()).unwrap();
    t("Workspace::new", || {
        std::hint::black_box(Workspace::new(&model));
    });
    let mut ws = Workspace::new(&model);
    ws.set_state(&model, &sol.q, &sol.u);
    let input = StaticsInput { actuation: &act, loads: &[], gravity: sol.gravity };
    t("residual", || {
        evaluate_system(&model, &mut ws, &input, false).unwrap();
    });
    t("residual+jac", || {
        evaluate_system(&model, &mut ws, &input, true).unwrap();
    });
    t("sensor_jacobian", || {
        std::hint::black_box(sensor_jacobian(&model, &sol.q));
    });
    t("analysis new", || {
        std::hint::black_box(SensitivityAnalysis::new(&model, &sol, &[]).unwrap());
    });
    for v in SensitivityVariant::ALL {
        t(&format!("new + {v}"), || {
            let mut a = SensitivityAnalysis::new(&model, &sol, &[]).unwrap();
            std::hint::black_box(a.sensitivity(model.length, v, Frame::Local).unwrap());
        });
    }
}
