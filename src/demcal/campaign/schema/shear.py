"""``[shear]``: the virtual direct shear test's apparatus and run settings
(:mod:`demcal.virtual.shear`), checked before any run.

The apparatus keys are :data:`demcal.virtual.shear.APPARATUS_KEYS` (lengths in mm), read
by :func:`demcal.virtual.shear.apparatus_from_dict`; besides them ``normal_stresses_pa``
(the lid's normal stresses, one test each), ``shear_modulus`` [Pa] (default: the
``[level]`` value, else the ``[virtual_test]`` one) and ``seed``. The leveling test's
``phi_source = "shear"`` runs this test.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from demcal.readers import check_range, drop_none, integer, take

RUN_KEYS = ("normal_stresses_pa", "shear_modulus", "seed")


def _default_apparatus():
    from demcal.virtual.shear import ShearApparatus

    return ShearApparatus()


def _default_stresses():
    from demcal.virtual.shear import NORMAL_STRESSES

    return tuple(NORMAL_STRESSES)


@dataclass(frozen=True)
class ShearSpec:
    """The direct shear test of a study: ``apparatus`` (a
    :class:`demcal.virtual.shear.ShearApparatus`), ``normal_stresses`` [Pa],
    ``shear_modulus`` [Pa] or None, ``seed``."""

    apparatus: object = field(default_factory=_default_apparatus)
    normal_stresses: tuple = field(default_factory=_default_stresses)
    shear_modulus: float | None = None
    seed: int = 0

    def to_dict(self) -> dict:
        from demcal.virtual.shear import apparatus_to_dict

        return drop_none({**apparatus_to_dict(self.apparatus),
                          "normal_stresses_pa": list(self.normal_stresses),
                          "shear_modulus": self.shear_modulus, "seed": self.seed})

    def settings(self) -> dict:
        """The ``shear`` argument of :func:`demcal.virtual.level.run_level` (JSON-ready)."""
        from demcal.virtual.shear import apparatus_to_dict

        return {"apparatus": apparatus_to_dict(self.apparatus),
                "normal_stresses": list(self.normal_stresses)}

    @classmethod
    def from_dict(cls, d: dict, where: str = "shear") -> ShearSpec:
        from demcal.virtual.shear import APPARATUS_KEYS, apparatus_from_dict, check_normal_stresses

        take(d, where, set(APPARATUS_KEYS) | set(RUN_KEYS))
        app = apparatus_from_dict({k: v for k, v in d.items() if k in APPARATUS_KEYS}, where)
        sm = d.get("shear_modulus")
        stresses = d.get("normal_stresses_pa")
        return cls(
            apparatus=app,
            normal_stresses=_default_stresses() if stresses is None else
            check_normal_stresses(stresses, f"{where}.normal_stresses_pa"),
            shear_modulus=None if sm is None else check_range(f"{where}.shear_modulus", sm,
                                                              lo=0.0, lo_open=True),
            seed=integer(d, "seed", where, 0, lo=0),
        )
