"""The whole study file: :class:`Study`, the checks that span its sections, and the
files (:func:`load_study`, :func:`dump_study`).

Each section is read by its own module of this package, and the physical system
(``[study] particle``, ``[materials]``, ``[grain]``, ``[bench]``) by
:meth:`demcal.system.System.from_study_dict`; what is left here is what no one section
can check alone: factors of bench pairs (in either order), stages of known factors and
plates, every plate a test uses (screening, validation, ``[bayes]`` targets, the
funnel's wall) paired with the particle in ``[bench]``, every factor on a pair some
test touches, a grain that can pass the funnel's outlet, the study's preset among the
presets, the replicates rule on the largest screening, and a path's noise rule needing
the rule's seed-to-seed SD (:func:`check_system_use`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from demcal.errors import InputError
from demcal.readers import PROPERTIES, require, string, take
from demcal.system import BenchPair, GrainSpec, MaterialSpec, System, read_study_text

from . import design
from .bayes import BayesSettings
from .factors import Factor, read_factors
from .level import LevelSpec
from .presets import BUILTIN_PRESETS, Preset
from .reach import ReachSettings
from .run import RunSettings
from .seeds import Seeds
from .shear import ShearSpec
from .stages import ScreeningGroup, Stages
from .target import Target
from .virtual_test import VirtualTestSpec

SECTIONS = {"study", "materials", "grain", "bench", "virtual_test", "target", "design",
            "factors", "stages", "seeds", "presets", "bayes", "run", "level", "reach",
            "shear"}


@dataclass(frozen=True)
class Study:
    """A whole calibration study: what is measured, what is calibrated, and how."""

    name: str
    title: str
    materials: dict[str, MaterialSpec]
    particle: str
    grain: GrainSpec
    bench: dict[str, BenchPair]
    virtual_test: VirtualTestSpec
    target: Target
    factors: tuple[Factor, ...]
    stages: Stages
    replicates: int = 3
    alpha: float = 0.05
    max_missing: float = 0.25
    seeds: Seeds = field(default_factory=Seeds)
    #: ``design.replicates = "auto"``: {"seed_sd", "detect_effect", "power"} that set it
    replicate_rule: dict | None = None
    presets: dict[str, Preset] = field(default_factory=dict)
    preset: str = "faithful"
    bayes: BayesSettings | None = None  # [bayes]; None: its defaults
    run: RunSettings | None = None  # [run]; None: its defaults
    level: LevelSpec | None = None  # [level]: the leveling test; None: not given
    shear: ShearSpec | None = None  # [shear]: the direct shear test; None: not given
    reach: ReachSettings | None = None  # [reach]; None: its defaults (diagnose only)
    #: the physical system the runs simulate (built from the sections above; the grain
    #: fitted once): :class:`demcal.system.System`
    system: System | None = field(default=None, compare=False, repr=False)

    # ----------------------------------------------------------------- queries
    def factor(self, fid: str) -> Factor:
        for f in self.factors:
            if f.id == fid:
                return f
        raise KeyError(fid)

    def group(self, name: str) -> ScreeningGroup:
        for g in self.stages.screening:
            if g.group == name:
                return g
        raise KeyError(name)

    def bench_parameters(self) -> dict[str, float]:
        """Every ``PAIR.PROPERTY`` at its bench value (the starting point)."""
        return {
            f"{p}.{prop}": b.value(prop) for p, b in self.bench.items() for prop in PROPERTIES
        }

    # ----------------------------------------------------------------- round trip
    def to_dict(self) -> dict:
        return {
            "study": {
                "name": self.name,
                "title": self.title,
                "particle": self.particle,
                "preset": self.preset,
            },
            "materials": {k: m.to_dict() for k, m in self.materials.items()},
            "grain": self.grain.to_dict(),
            "bench": {k: b.to_dict() for k, b in self.bench.items()},
            "virtual_test": self.virtual_test.to_dict(),
            "target": self.target.to_dict(),
            "design": design.design_to_dict(self.replicates, self.alpha, self.max_missing,
                                            self.replicate_rule),
            "factors": [f.to_dict() for f in self.factors],
            "stages": self.stages.to_dict(),
            "seeds": self.seeds.to_dict(),
            "presets": {k: p.to_dict() for k, p in self.presets.items()},
            **({"bayes": self.bayes.to_dict()} if self.bayes is not None else {}),
            **({"run": self.run.to_dict()} if self.run is not None else {}),
            **({"level": self.level.to_dict()} if self.level is not None else {}),
            **({"shear": self.shear.to_dict()} if self.shear is not None else {}),
            **({"reach": self.reach.to_dict()} if self.reach is not None else {}),
        }

    @classmethod
    def from_dict(cls, d: dict, base_dir: str | Path | None = None) -> Study:
        """Validate a parsed study file; raise InputError naming the first bad field.

        The sections are read in a fixed order (so that, of several bad fields, the same
        one is named first), each by its module, with what it needs of the sections
        read before it. ``base_dir``: the study file's folder (``[grain] stl``)."""
        take(d, "", SECTIONS)
        head = d.get("study", {})
        take(head, "study", {"name", "title", "particle", "preset"})
        system, bench = System.from_study_dict(d, base_dir)
        materials, particle = dict(system.materials), system.particle
        factors = read_factors(require(d, "factors", ""), set(bench),
                               canonical=system.canonical)
        ids = [f.id for f in factors]
        design_d = design.check_fields(d.get("design", {}))
        if "target" not in d:
            raise InputError("target", "missing (required): the measured response to match")
        stages = Stages.from_dict(require(d, "stages", ""), ids, set(materials))
        presets_d = d.get("presets", {})
        take(presets_d, "presets", set(presets_d) if isinstance(presets_d, dict) else set())
        presets = {k: Preset.from_dict(k, v, f"presets.{k}") for k, v in presets_d.items()}
        preset = string(head, "preset", "study", "faithful")
        if preset not in presets and preset not in BUILTIN_PRESETS:
            raise InputError("study.preset", f"unknown preset {preset!r}")
        alpha = design.read_alpha(design_d)
        n_runs = max(g.runs for g in stages.screening) if stages.screening else 12
        replicates, rule = design.read_replicates(design_d, alpha, n_runs)
        # the noise rule of a path's step needs the test's seed-to-seed SD
        if rule is None:
            uses = [f"stages.steepest_ascent[{i}].min_step_sd"
                    for i, sa in enumerate(stages.steepest_ascent) if sa.min_step_sd]
            uses += [f"presets.{k}.min_step_sd" for k, p in presets.items() if p.min_step_sd]
            if uses:
                raise InputError(uses[0], 'needs the test\'s seed-to-seed SD: [design] '
                                 'replicates = "auto" with seed_sd')
        target = Target.from_dict(d["target"])
        if target.bulk_density is not None:
            target.bulk_density.check_against(system.materials[particle].density)
        bayes = None
        if "bayes" in d:  # the Bayesian route's settings (demcal calibrate --method bayes)
            bayes = BayesSettings.from_dict(d["bayes"], ids, set(materials), target.response)
        vt = VirtualTestSpec.from_dict(d.get("virtual_test", {}))
        check_system_use(system, factors, stages, bayes, vt, target)
        level = None
        if "level" in d:
            level = LevelSpec.from_dict(d["level"])
            for attr in ("blade_material", "floor_material"):
                system.pair_with(getattr(level.apparatus, attr), f"level.{attr}")
        shear = None
        if "shear" in d:
            from demcal.virtual.shear import check_grain

            shear = ShearSpec.from_dict(d["shear"])
            system.pair_with(shear.apparatus.lid_material, "shear.lid_material")
            check_grain(shear.apparatus, system.grain, "shear")
        return cls(
            name=string(head, "name", "study", "study"),
            title=string(head, "title", "study", "calibration study"),
            materials=materials,
            particle=particle,
            grain=system.grain_spec,
            bench=bench,
            virtual_test=vt,
            target=target,
            factors=factors,
            stages=stages,
            replicates=replicates,
            max_missing=design.read_max_missing(design_d),
            alpha=alpha,
            replicate_rule=rule,
            seeds=Seeds.from_dict(d.get("seeds", {})),
            presets=presets,
            preset=preset,
            bayes=bayes,
            run=RunSettings.from_dict(d["run"]) if "run" in d else None,
            level=level,
            shear=shear,
            reach=ReachSettings.from_dict(d["reach"]) if "reach" in d else None,
            system=system,
        )

    def with_changes(self, **kw) -> Study:
        return replace(self, **kw)

    @property
    def extend_ranges(self) -> bool:
        """``[reach] extend_ranges``: whether a route may widen the factor ranges."""
        return bool(self.reach is not None and self.reach.extend_ranges)

    def physical_limits(self, prop: str) -> tuple[float, float, str]:
        """``(low, high, source)``: how far a widening may take ``prop`` (``[reach]
        limits``, else :data:`demcal.analysis.reach.LIMITS`)."""
        from demcal.analysis.reach import limits_for

        return limits_for(prop, self.reach.limits if self.reach is not None else None)


def plates_used(stages: Stages, bayes: BayesSettings | None,
                target: Target | None = None) -> list[tuple[str, str]]:
    """``(field, plate)`` of every plate a stage's test puts the particle on."""
    out = [(f"stages.screening[{i}].plate", g.plate) for i, g in enumerate(stages.screening)]
    out += [(f"stages.validation.plates[{i}]", p)
            for i, p in enumerate(stages.validation.plates)]
    for i, t in enumerate(getattr(bayes, "targets", None) or ()):
        out.append((f"bayes.targets[{i}].plate", t.plate))
    bd = getattr(target, "bulk_density", None)
    if bd is not None and bd.plate is not None:
        out.append(("target.bulk_density.plate", bd.plate))
    return out


def check_system_use(system: System, factors, stages: Stages, bayes, vt,
                     target: Target | None = None) -> None:
    """What the tests need of the system, checked before any simulation: the particle's
    own pair; a pair with every plate the stages use and with the funnel's wall; every
    factor on a pair that some run touches; a grain that can pass the funnel's outlet.
    Each error names the study file's field."""
    p = system.particle
    own = f"{p}-{p}"
    if own not in system.pairs:
        raise InputError(f"bench.{own}", f"missing (required): the grains of every pile "
                         f"touch each other; give [bench.{own}]")
    touched = {own}
    used = plates_used(stages, bayes, target)
    apparatus = None
    if vt.name == "repose":
        from demcal.virtual.repose import apparatus_from_dict

        apparatus = apparatus_from_dict(vt.apparatus, "virtual_test.apparatus")
        used.append(("virtual_test.apparatus.funnel_material", apparatus.funnel_material))
    for where, plate in used:
        if plate not in system.materials:
            raise InputError(where, f"unknown material {plate!r}; materials: "
                             f"{', '.join(system.materials)}")
        pair = system.canonical(f"{p}-{plate}")
        if pair not in system.pairs:
            raise InputError(where, f"{plate!r} has no pair with the particle: the test "
                             f"needs the bench values of {pair}; give [bench.{pair}] "
                             f"(pairs given: {', '.join(system.pairs)})")
        touched.add(pair)
    for i, f in enumerate(factors):
        if f.pair not in touched:
            raise InputError(f"factors[{i}].pair", f"{f.pair} is a pair no stage's test "
                             f"touches (the tests touch {', '.join(sorted(touched))}): "
                             "its value could not change any response; put its plate in "
                             "a screening group or the validation, or drop the factor")
    if apparatus is not None:
        from demcal.virtual.repose import check_outlet

        check_outlet(apparatus, system.grain_spec,
                     "virtual_test.apparatus.outlet_diameter_mm")


# --------------------------------------------------------------------------- files
def load_study(path: str | Path | None = None) -> Study:
    """Read and validate a study file; ``None`` loads the shipped wheat 2025 study."""
    data, base, _ = read_study_text(path)
    return Study.from_dict(data, base)


def dump_study(study: Study) -> str:
    """The study as TOML text (``tomli_w``)."""
    import tomli_w

    return tomli_w.dumps(study.to_dict())
