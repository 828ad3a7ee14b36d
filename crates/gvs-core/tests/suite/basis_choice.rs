//! `robot_file::with_basis`: a robot file's basis replaced, everything else kept.

use std::collections::BTreeMap;

use gvs_core::model::LinkKind;
use gvs_core::robot_file::{with_basis, BasisChoice};
use gvs_core::Model;

const PAPER: &str = gvs_core::robots::RDSR_2MODULE_TOML;

fn all_six(order: usize, intervals: usize) -> BasisChoice {
    BasisChoice::all_strains(order, intervals)
}

#[test]
fn basis_is_replaced_and_the_rest_kept() {
    let paper = Model::from_toml_str(PAPER).unwrap();
    let rich = Model::from_toml_str(&with_basis(PAPER, &all_six(4, 16)).unwrap()).unwrap();
    // Two soft links, six components of order 4 (5 coefficients each).
    assert_eq!(rich.n_dof, 2 * 6 * 5);
    for link in &rich.links {
        if let LinkKind::Soft(s) = &link.kind {
            assert_eq!(s.basis.orders, [Some(4); 6]);
            assert_eq!(s.intervals, 16);
        }
    }
    assert_eq!(rich.name, paper.name);
    assert_eq!(rich.length, paper.length);
    assert_eq!(rich.gravity, paper.gravity);
    assert_eq!(rich.actuators.len(), paper.actuators.len());
    assert_eq!(rich.sensors.len(), paper.sensors.len());
    for (a, b) in rich.actuators.iter().zip(&paper.actuators) {
        assert_eq!((a.name.as_str(), a.start, a.end), (b.name.as_str(), b.start, b.end));
    }
    for (a, b) in rich.sensors.iter().zip(&paper.sensors) {
        assert_eq!((a.name.as_str(), a.start, a.end), (b.name.as_str(), b.start, b.end));
    }
    // The paper's own basis given explicitly rebuilds the bundled model's coordinates.
    let strain: BTreeMap<String, usize> =
        [("bend_y", 3), ("bend_z", 3), ("elongation", 0)].iter().map(|(c, o)| (c.to_string(), *o)).collect();
    let same =
        Model::from_toml_str(&with_basis(PAPER, &BasisChoice { strain, intervals: 8, magnus_order: 4 }).unwrap())
            .unwrap();
    assert_eq!(same.n_dof, paper.n_dof);
    assert_eq!(same.stiffness, paper.stiffness);
}

#[test]
fn bad_components_and_text_are_robot_file_errors() {
    let mut bad = all_six(3, 8);
    bad.strain.insert("warp".into(), 2);
    let text = with_basis(PAPER, &bad).unwrap();
    let err = Model::from_toml_str(&text).unwrap_err().to_string();
    assert!(err.contains("warp") && err.contains("strain"), "{err}");
    let err = with_basis("links = [", &all_six(3, 8)).unwrap_err().to_string();
    assert!(err.contains("<file>"), "{err}");
    let err = with_basis("discretization = 3", &all_six(3, 8)).unwrap_err().to_string();
    assert!(err.contains("discretization"), "{err}");
}
