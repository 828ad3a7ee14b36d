//! Sensitivity of the bundled paper robot from Rust: the tip ellipsoid of S4
//! and S5 in the three variants, and dS of a 2 N force turning in the plane of
//! the least and most sensitive axes.
//!
//! Run: `cargo run --release -p gvs-core --example sensitivity`

use gvs_core::sensitivity::{Frame, SensitivityAnalysis, SensitivityVariant};
use gvs_core::{Model, SolveOptions};

fn main() -> gvs_core::Result<()> {
    let model = Model::paper();
    let tip = model.length;
    for (name, rods) in
        [("S4", [0.146, 0.144, 0.144, 0.269, 0.273, 0.269]), ("S5", [0.145, 0.16, 0.16, 0.33, 0.295, 0.33])]
    {
        let act = model.actuation_from_rod_lengths(&rods)?;
        let sol = model.solve(&act, &[], None, None, &SolveOptions::default())?;
        let mut analysis = SensitivityAnalysis::new(&model, &sol, &[])?;
        for variant in SensitivityVariant::ALL {
            let s = analysis.sensitivity(tip, variant, Frame::Local)?;
            let a = s.tangent_axis_angles().map(f64::to_degrees);
            println!(
                "{name} {variant:6}: eigenvalues {:.4} {:.4} {:.4} mm^2/N^2, lambda_xl {:.4}, tangent to nu_1 {:.1} deg, to nu_3 {:.1} deg",
                s.eigenvalues[0] * 1e6,
                s.eigenvalues[1] * 1e6,
                s.eigenvalues[2] * 1e6,
                s.lambda_tangent * 1e6,
                a[0],
                a[2]
            );
        }
        let s = analysis.sensitivity(tip, SensitivityVariant::Exact, Frame::Local)?;
        let sweep = analysis.sweep_direction(tip, Frame::Local, [s.axis(0), s.axis(2)], 2.0, 12)?;
        let ds: Vec<String> = sweep.ds.iter().map(|d| format!("{:.2}", d * 1e3)).collect();
        println!("{name} dS (mm) for 2 N at 0, 30, ..., 330 deg from nu_1 towards nu_3: {}", ds.join(" "));
    }
    Ok(())
}
