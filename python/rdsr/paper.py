"""Numbers of the paper (Wang, Feliu-Talegon et al., IEEE T-RO 42 (2026) 894-911)
as restated in METHOD.md section 7.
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

#: The paper's simulated noise study (METHOD.md section 7): 2 N along the tip's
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
