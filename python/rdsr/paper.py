"""Numbers of the paper (Wang, Feliu-Talegon et al., IEEE T-RO 42 (2026) 894-911)
as restated in docs/method.md section 7.
"""

from __future__ import annotations

#: Rod readings (absolute lengths, m, rods 1..6) of the paper's configurations S1..S7.
CONFIGURATIONS: dict[str, tuple[float, ...]] = {
    "S1": (0.15, 0.16, 0.16, 0.29, 0.32, 0.29),  # in-plane "S"
    "S2": (0.15, 0.145, 0.145, 0.31, 0.32, 0.31),  # in-plane "C"
    "S3": (0.145, 0.17, 0.14, 0.315, 0.325, 0.31),  # out of plane
    "S4": (0.146, 0.144, 0.144, 0.269, 0.273, 0.269),  # same tip as S5
    "S5": (0.145, 0.16, 0.16, 0.33, 0.295, 0.33),  # same tip as S4
    "S6": (0.16, 0.16, 0.16, 0.32, 0.32, 0.32),  # straight
    "S7": (0.15, 0.163, 0.163, 0.319, 0.313, 0.319),
}

#: The paper's simulated noise study (docs/method.md section 7): 2 N along the tip's
#: local x_l (tangential) and z_l (perpendicular) on S4 and S5, uniform sensor
#: error in [-ds, ds].
NOISE_STUDY_DS: tuple[float, ...] = (0.2e-3, 0.6e-3, 1.0e-3)  # m
NOISE_STUDY_FORCE = 2.0  # N

#: The reported standard deviation of the estimated force per case (configuration,
#: loaded local axis), N, with the paper's own wording.
NOISE_STUDY_REPORTED: dict[tuple[str, str], tuple[str, float]] = {
    ("S4", "x_l"): ("up to", 2.0),
    ("S4", "z_l"): ("about", 0.6),
    ("S5", "x_l"): ("about", 0.6),
    ("S5", "z_l"): ("about", 0.8),
}

#: The paper's Table II: eigenvalues of the tip ellipsoid without load, S1..S3
#: (ascending; units not stated in the paper).
TABLE_II: dict[str, tuple[float, float, float]] = {
    "S1": (2.0373, 5.8767, 6.4469),
    "S2": (2.0348, 6.7331, 7.0332),
    "S3": (1.9179, 6.6555, 7.0181),
}

#: The six configurations of the paper's tangential-force study (rod readings,
#: m, rods 1..6; they share one tip position) and the reported lambda_xl
#: (the tip ellipsoid along the local tangent; units not stated).
TANGENTIAL_STUDY: tuple[tuple[tuple[float, ...], float], ...] = (
    ((0.16, 0.165, 0.156, 0.303, 0.30, 0.296), 1.90),
    ((0.16, 0.166, 0.154, 0.301, 0.301, 0.301), 1.97),
    ((0.16, 0.168, 0.152, 0.302, 0.306, 0.309), 2.17),
    ((0.16, 0.17, 0.15, 0.307, 0.314, 0.321), 2.56),
    ((0.16, 0.172, 0.149, 0.316, 0.327, 0.338), 3.25),
    ((0.163, 0.175, 0.151, 0.32, 0.334, 0.345), 3.61),
)

#: The tangential tip force of that study, N (about 2 N along the local tangent).
TANGENTIAL_FORCE = 2.0

#: The paper's dS over the six tangential-study configurations: "rises from 0.5 to 4 mm", m.
TANGENTIAL_DS_RANGE: tuple[float, float] = (0.5e-3, 4.0e-3)
