"""``[virtual_test]``: which virtual test makes a design point's response, and its fixed
settings (the funnel test's apparatus and options checked here, before any run)."""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

from demcal.errors import InputError
from demcal.readers import check_range, drop_none, integer, options, string, take


@dataclass(frozen=True)
class VirtualTestSpec:
    """Which virtual test makes a design point's response, and its fixed settings.

    ``name`` is looked up in :mod:`demcal.campaign.tasks`' registry ("repose" ships);
    ``options`` are extra keyword arguments handed to the test function unchanged.
    """

    name: str = "repose"
    n_grains: int = 600
    shear_modulus: float | None = None
    options: dict[str, Any] = field(default_factory=dict)
    apparatus: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = {"name": self.name, "n_grains": self.n_grains, "shear_modulus": self.shear_modulus}
        if self.options:
            d["options"] = copy.deepcopy(self.options)
        if self.apparatus:
            d["apparatus"] = copy.deepcopy(self.apparatus)
        return drop_none(d)

    @classmethod
    def from_dict(cls, d: dict, where: str = "virtual_test") -> VirtualTestSpec:
        """``apparatus`` (the funnel test's funnel, base and factory, lengths in mm) and
        the repose test's ``options`` are checked here, before any simulation runs
        (``demcal.virtual.repose.apparatus_from_dict`` / ``check_options``); the
        apparatus is kept complete (every field, defaults filled in)."""
        take(d, where, {"name", "n_grains", "shear_modulus", "options", "apparatus"})
        sm = d.get("shear_modulus")
        opts = options(d, "options", where)
        app = d.get("apparatus", {})
        if not isinstance(app, dict):
            raise InputError(f"{where}.apparatus", "expected a table (lengths in mm)")
        name = string(d, "name", where, "repose")
        if name == "repose":
            from demcal.virtual.repose import apparatus_from_dict, apparatus_to_dict, check_options

            opts = check_options(opts, f"{where}.options")
            app = apparatus_to_dict(apparatus_from_dict(app, f"{where}.apparatus"))
        elif name == "level":  # the leveling test: its [level]-style apparatus (mm)
            from demcal.campaign.tasks import get_test
            from demcal.virtual import level

            get_test("level").check_options(opts, f"{where}.options")
            app = level.apparatus_to_dict(level.apparatus_from_dict(app, f"{where}.apparatus"))
        elif name == "shear":  # the direct shear test: its [shear]-style apparatus (mm)
            from demcal.campaign.tasks import get_test
            from demcal.virtual import shear

            get_test("shear").check_options(opts, f"{where}.options")
            app = shear.apparatus_to_dict(shear.apparatus_from_dict(app, f"{where}.apparatus"))
        return cls(
            name=name,
            n_grains=integer(d, "n_grains", where, 600, lo=1, hi=100000),
            shear_modulus=None
            if sm is None
            else check_range(f"{where}.shear_modulus", sm, lo=0.0, lo_open=True),
            options=copy.deepcopy(opts),
            apparatus=copy.deepcopy(app),
        )
