//! The stable-branch campaign: on the paper robot with a rich strain basis,
//! configurations S1..S7 with 2 N tip forces, then seeded random rod configurations (inside the paper's range) with random tip
//! and mid-body forces up to 3 N, each solved directly (the default solver)
//! and by a 20-step ramp of plain warm-started Newton solves from the straight
//! arm. Prints how often they agree (tip within 1e-7 m), how often the solver
//! refuses because the ramp ends on an unstable equilibrium, and the worst
//! disagreement. Usage:
//! `cargo run --release -p gvs-core --example stable_branch -- [cases] [order] [intervals] [all|torsion-only] [ramp steps] [magnus order]`

use gvs_core::kinematics::{forward, frame_at, ChainBuffer, PointLoad};
use gvs_core::robot_file::DiscretizationSpec;
use gvs_core::{solve_statics, Error, Model, SolveOptions, StaticsInput, Workspace};
use nalgebra::Vector3;

fn tip(model: &Model, q: &[f64]) -> Vector3<f64> {
    let mut buf = ChainBuffer::new(model);
    forward(model, &mut buf, q);
    frame_at(model, &buf, q, &model.locate(model.length).unwrap()).p
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cases: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(200);
    let order: usize = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(6);
    let intervals: usize = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(32);
    let torsion_only = args.get(4).is_some_and(|a| a == "torsion-only");
    let ramp_steps: usize = args.get(5).and_then(|a| a.parse().ok()).unwrap_or(20);
    let magnus_order: usize = args.get(6).and_then(|a| a.parse().ok()).unwrap_or(4);
    let orders: Vec<(&str, usize)> = if torsion_only {
        vec![("torsion", order), ("bend_y", 3), ("bend_z", 3), ("elongation", 0)]
    } else {
        ["torsion", "bend_y", "bend_z", "elongation", "shear_y", "shear_z"].iter().map(|&c| (c, order)).collect()
    };
    let strain = orders.iter().map(|(c, o)| format!("{c} = {o}")).collect::<Vec<_>>().join(", ");
    // The paper robot with this basis on both modules and `intervals` Magnus intervals.
    let mut spec = gvs_core::robots::rdsr_2module();
    for link in spec.links.iter_mut().filter(|l| l.kind == "soft") {
        link.strain = Some(orders.iter().map(|&(c, o)| (c.to_string(), o)).collect());
    }
    spec.discretization = Some(DiscretizationSpec {
        intervals: Some(intervals),
        length_points: Some(3),
        magnus_order: Some(magnus_order),
    });
    let model = Model::from_spec(&spec).expect("robot");
    println!(
        "basis: {strain}; {intervals} intervals (Magnus order {magnus_order}) per module; {} DOF; {cases} cases; reference ramp of {ramp_steps} steps",
        model.n_dof
    );
    let plain = SolveOptions {
        max_section_turn: f64::INFINITY,
        continuation: false,
        accept_unstable: true,
        ..Default::default()
    };
    let mut seed = 7u64;
    let mut rnd = move || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut agreed, mut refused, mut ramp_failed, mut wrong, mut unstable_returned) = (0, 0, 0, 0, 0);
    let mut switched = 0;
    let mut worst = 0.0f64;
    let t0 = std::time::Instant::now();
    // First the configurations S1..S7 with no load and 2 N along +-y, +-z of
    // the global frame at the tip, then `cases` seeded random cases.
    const S: [[f64; 6]; 7] = [
        [0.15, 0.16, 0.16, 0.29, 0.32, 0.29],
        [0.15, 0.145, 0.145, 0.31, 0.32, 0.31],
        [0.145, 0.17, 0.14, 0.315, 0.325, 0.31],
        [0.146, 0.144, 0.144, 0.269, 0.273, 0.269],
        [0.145, 0.16, 0.16, 0.33, 0.295, 0.33],
        [0.16, 0.16, 0.16, 0.32, 0.32, 0.32],
        [0.15, 0.163, 0.163, 0.319, 0.313, 0.319],
    ];
    let fixed: Vec<(Vec<f64>, Vector3<f64>)> = S
        .iter()
        .flat_map(|r| {
            [Vector3::zeros(), Vector3::y() * 2.0, -Vector3::y() * 2.0, Vector3::z() * 2.0, -Vector3::z() * 2.0]
                .into_iter()
                .map(|f| (r.to_vec(), f))
        })
        .collect();
    let n_fixed = fixed.len();
    for case in 0..n_fixed + cases {
        let (rods, loads) = if case < n_fixed {
            let (r, f) = &fixed[case];
            (r.clone(), vec![PointLoad::at(&model, model.length, *f, Vector3::zeros()).unwrap()])
        } else {
            let rods: Vec<f64> =
                (0..6).map(|k| if k < 3 { 0.14 + 0.04 * rnd() } else { 0.26 + 0.09 * rnd() }).collect();
            let mut loads = Vec::new();
            for x in [model.length, 0.5 * model.length] {
                let d = Vector3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5).normalize();
                loads.push(PointLoad::at(&model, x, d * (3.0 * rnd()), Vector3::zeros()).unwrap());
            }
            (rods, loads)
        };
        let act = model.actuation_from_rod_lengths(&rods).unwrap();
        if case == n_fixed {
            println!(
                "S1..S7 x 5 loads: agree {agreed}, refused {refused}, stable past the bifurcation {switched}, ramp failed {ramp_failed}, disagree {wrong}, unstable returned {unstable_returned}"
            );
        }
        // Reference ramp.
        let mut wr = Workspace::new(&model);
        let mut reference = None;
        for k in 1..=ramp_steps {
            let l = k as f64 / ramp_steps as f64;
            let a: Vec<f64> = act.iter().map(|v| v * l).collect();
            let ld: Vec<PointLoad> = loads.iter().map(|p| PointLoad { force: p.force * l, ..*p }).collect();
            let input = StaticsInput { actuation: &a, loads: &ld, gravity: model.gravity * l };
            match solve_statics(&model, &mut wr, &input, k > 1, &plain) {
                Ok(r) if k == ramp_steps => reference = Some((tip(&model, wr.q()), r.stable)),
                Ok(_) => {}
                Err(_) => break,
            }
        }
        let mut ws = Workspace::new(&model);
        let input = StaticsInput { actuation: &act, loads: &loads, gravity: model.gravity };
        let got = solve_statics(&model, &mut ws, &input, false, &SolveOptions::default());
        if let Ok(r) = &got {
            if !r.stable {
                unstable_returned += 1;
            }
        }
        match (got, reference) {
            (Ok(_), Some((want, true))) => {
                let e = (tip(&model, ws.q()) - want).norm();
                worst = worst.max(e);
                if e < 1e-7 {
                    agreed += 1
                } else {
                    wrong += 1
                }
            }
            (Err(Error::NotConverged(_)), Some((_, false))) => refused += 1,
            (Ok(r), Some((_, false))) if r.stable => switched += 1,
            (_, None) => ramp_failed += 1,
            (got, reference) => {
                wrong += 1;
                println!(
                    "  disagreement: rods {rods:.4?}, loads {:?}: solve {:?}, ramp end stable {:?}",
                    loads.iter().map(|l| (l.point.x, l.force.as_slice().to_vec())).collect::<Vec<_>>(),
                    got.map(|r| (r.stable, r.continuation_steps)).map_err(|e| e.to_string()),
                    reference.map(|r| r.1)
                );
            }
        }
    }
    println!("agree with the ramp (tip < 1e-7 m): {agreed}");
    println!("refused, ramp ends unstable:       {refused}");
    println!("stable branch past the ramp's bifurcation (ramp ends unstable): {switched}");
    println!("ramp did not reach the end:        {ramp_failed}");
    println!("disagreements:                     {wrong}");
    println!("unstable returned as converged:    {unstable_returned}");
    println!("worst tip difference where both converged stably: {worst:.2e} m; {:.1} s", t0.elapsed().as_secs_f64());
}
