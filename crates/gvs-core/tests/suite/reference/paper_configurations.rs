//! Stored reference values of the paper robot's S1, S3, S7 (docs/method.md
//! section 7; `python/rdsr/robots/rdsr_2module.toml`, hanging under gravity,
//! no external load), read by `tests/paper_reference.rs`.
//!
//! Produced by
//! `cargo test -p gvs-core --test paper_reference -- --ignored --nocapture generate`:
//! the `*_18dof` values by the library's GVS on the paper's 18-DOF basis with
//! 64 intervals per module and 6 length points (the default is 8 and 3), the
//! `*_cosserat` values by the shooting solution of the Cosserat rod equations
//! (all six strains, `tests/suite/common/cosserat.rs`, 800 RK4 steps per module).
//! Units: m, N, m^2/N^2 (eigenvalues of `S = Jh^T Jh` at the tip, ascending).

/// One configuration's reference values.
pub struct Reference {
    /// Configuration name (S1, S3, S7).
    pub name: &'static str,
    /// Tip position, 18-DOF basis, m (global frame).
    pub tip_18dof: [f64; 3],
    /// Rod forces, 18-DOF basis, N (tension positive).
    pub rod_forces_18dof: [f64; 6],
    /// Tip ellipsoid eigenvalues, paper variant (M11), 18-DOF basis.
    pub eigenvalues_paper_18dof: [f64; 3],
    /// Tip ellipsoid eigenvalues, exact variant, 18-DOF basis.
    pub eigenvalues_exact_18dof: [f64; 3],
    /// Tip position of the Cosserat rod (all six strains), m.
    pub tip_cosserat: [f64; 3],
    /// Rod forces of the Cosserat rod, N.
    pub rod_forces_cosserat: [f64; 6],
}

pub const REFERENCES: [Reference; 3] = [
    Reference {
        name: "S1",
        tip_18dof: [0.26799779575716565, 1.2439060572361264e-17, 0.1329083189673489],
        rod_forces_18dof: [
            -0.257361224384786,
            -3.1603231833071606,
            -3.160323183307156,
            6.178212369820726,
            -1.515657015643466,
            6.178212369820737,
        ],
        eigenvalues_paper_18dof: [1.0840594816835243e-5, 0.0003633819725702192, 0.00042500689919834086],
        eigenvalues_exact_18dof: [1.2336486350691404e-6, 1.0371964292042784e-5, 1.291923789978951e-5],
        tip_cosserat: [0.2698167390831161, 8.407113547353333e-17, 0.12930994020586994],
        rod_forces_cosserat: [
            -0.40071517091985137,
            -3.0889030318768187,
            -3.088903031876826,
            6.17434259197235,
            -1.4947524967857917,
            6.17434259197236,
        ],
    },
    Reference {
        name: "S3",
        tip_18dof: [0.2539835104495224, 0.161173787189417, 0.09538402428931095],
        rod_forces_18dof: [
            8.116293188524736,
            -14.459232841304555,
            15.996406069270455,
            2.7193023672818994,
            -1.9367245830240432,
            -3.3652033445150256,
        ],
        eigenvalues_paper_18dof: [7.221359872240801e-6, 0.0004508080117269881, 0.0005108708030642511],
        eigenvalues_exact_18dof: [4.133202230116499e-7, 1.163563599585158e-5, 1.638926113858602e-5],
        tip_cosserat: [0.2645768859683331, 0.14499882745493106, 0.0972163466047793],
        rod_forces_cosserat: [
            8.041724353944877,
            -14.084158259503637,
            15.712116679571816,
            2.6418703957593666,
            -1.7058400383298729,
            -3.4371828012736283,
        ],
    },
    Reference {
        name: "S7",
        tip_18dof: [0.32124795755763635, 1.0264351471808806e-17, 0.06476187576491836],
        rod_forces_18dof: [
            11.095155761866296,
            -4.914400509096753,
            -4.914400509096747,
            -1.2662310284250435,
            4.271074476274458,
            -1.2662310284250435,
        ],
        eigenvalues_paper_18dof: [6.73973633610122e-6, 0.000506203906725015, 0.0005144424640527608],
        eigenvalues_exact_18dof: [1.2418377908272922e-7, 1.4264045991119563e-5, 1.549223035113085e-5],
        tip_cosserat: [0.3225131167363937, -7.82686835393252e-18, 0.061211620477266034],
        rod_forces_cosserat: [
            10.922634823873379,
            -4.821630996584045,
            -4.82163099658404,
            -1.2677171785126558,
            4.283626712113762,
            -1.2677171785126589,
        ],
    },
];
