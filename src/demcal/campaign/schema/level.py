"""``[level]``: the virtual leveling test's apparatus and run settings
(:mod:`demcal.virtual.level`), checked before any run.

The apparatus keys are :data:`demcal.virtual.level.APPARATUS_KEYS` (lengths in mm), read
by :func:`demcal.virtual.level.apparatus_from_dict`; besides them ``shear_modulus``
[Pa] (default: the ``[virtual_test]`` value), ``sample_interval_s`` (the force's
averaging interval), ``seed``, ``posterior_samples`` (how many posterior samples
``demcal virtual level-uq`` runs the test at), ``phi_source`` (the wedge band's
friction angle: ``"heap"``, ``"shear"`` or ``"shear_critical"`` -- the study's
``[shear]`` test's peak or critical-state angle -- or an angle in deg,
:func:`demcal.virtual.level.check_phi_source`) and ``phi_se_deg`` (a given angle's
standard error).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from demcal.readers import check_range, drop_none, integer, take

RUN_KEYS = ("shear_modulus", "sample_interval_s", "seed", "posterior_samples", "phi_source",
            "phi_se_deg")


def _default_apparatus():
    from demcal.virtual.level import LevelApparatus

    return LevelApparatus()


@dataclass(frozen=True)
class LevelSpec:
    """The leveling test of a study: ``apparatus`` (a
    :class:`demcal.virtual.level.LevelApparatus`), ``shear_modulus`` [Pa] or None (the
    study's ``[virtual_test]`` value), ``sample_interval`` [s], ``seed``,
    ``posterior_samples``, ``phi_source`` ("heap", "shear", "shear_critical" or an angle [deg]) and
    ``phi_se`` [deg] (a given angle's SE, else None)."""

    apparatus: object = field(default_factory=_default_apparatus)
    shear_modulus: float | None = None
    sample_interval: float = 0.005
    seed: int = 0
    posterior_samples: int = 8
    phi_source: object = "heap"
    phi_se: float | None = None

    def to_dict(self) -> dict:
        from demcal.virtual.level import apparatus_to_dict

        return drop_none({**apparatus_to_dict(self.apparatus),
                          "shear_modulus": self.shear_modulus,
                          "sample_interval_s": self.sample_interval, "seed": self.seed,
                          "posterior_samples": self.posterior_samples,
                          "phi_source": self.phi_source, "phi_se_deg": self.phi_se})

    @classmethod
    def from_dict(cls, d: dict, where: str = "level") -> LevelSpec:
        from demcal.virtual.level import APPARATUS_KEYS, apparatus_from_dict, check_phi_source

        take(d, where, set(APPARATUS_KEYS) | set(RUN_KEYS))
        app = apparatus_from_dict({k: v for k, v in d.items() if k in APPARATUS_KEYS}, where)
        sm = d.get("shear_modulus")
        source = d.get("phi_source", "heap")
        phi_se = d.get("phi_se_deg")
        kind, phi, se = check_phi_source(source, phi_se, f"{where}.phi_source",
                                         f"{where}.phi_se_deg")
        return cls(
            apparatus=app,
            shear_modulus=None if sm is None else check_range(f"{where}.shear_modulus", sm,
                                                              lo=0.0, lo_open=True),
            sample_interval=check_range(f"{where}.sample_interval_s",
                                        d.get("sample_interval_s", 0.005), lo=1e-4, hi=0.1),
            seed=integer(d, "seed", where, 0, lo=0),
            posterior_samples=integer(d, "posterior_samples", where, 8, lo=1, hi=1000),
            phi_source=kind if kind != "given" else phi,
            phi_se=None if kind != "given" else se,
        )
