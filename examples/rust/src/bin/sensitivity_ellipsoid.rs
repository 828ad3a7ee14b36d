//! The tip sensitivity ellipsoid of the paper's robot at configuration S1,
//! unloaded (gravity on), in the paper's variant (actuator forces fixed,
//! elastic stiffness only): the eigenvalues (m^2/N^2) and eigenvectors of
//! `S = Jh^T Jh` in the tip's local frame.
//!
//! Run: `cargo run --release -p rdsr-examples --bin sensitivity_ellipsoid`

use gvs_core::sensitivity::{Frame, SensitivityAnalysis, SensitivityVariant};
use gvs_core::{Model, SolveOptions};

fn main() -> gvs_core::Result<()> {
    let model = Model::paper();
    let act = model.actuation_from_rod_lengths(&[0.15, 0.16, 0.16, 0.29, 0.32, 0.29])?;
    let sol = model.solve(&act, &[], None, None, &SolveOptions::default())?;
    let mut analysis = SensitivityAnalysis::new(&model, &sol, &[])?;
    let s = analysis.sensitivity(model.length, SensitivityVariant::Paper, Frame::Local)?;
    println!("variant: {}, frame: tip local (x = backbone tangent)", s.variant);
    for i in 0..3 {
        let v = s.axis(i);
        println!(
            "eigenvalue {} (m^2/N^2): {:.6e}, eigenvector: [{:.6}, {:.6}, {:.6}]",
            i + 1,
            s.eigenvalues[i],
            v[0],
            v[1],
            v[2]
        );
    }
    Ok(())
}
