"""The shape of src/demcal outside the engine: short functions with few parameters,
private names kept inside their package, no two modules that import each other.

``ast`` only (nothing is imported or compiled). The engine, ``demcal.dem``, has its own
checks of the same limits in ``test_dem_structure.py``; here it is left out.
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).parents[2] / "src" / "demcal"
MAX_LINES, MAX_PARAMS = 150, 20
ENGINE = SRC / "dem"

#: import cycles known and left for now (each with why): none may be added
KNOWN_CYCLES: set[frozenset[str]] = {
    # Study.from_dict reads the [bayes] table with bayes.BayesSettings, which reads its
    # fields with schema's readers; breaking it means moving those readers to a module of
    # their own (a large edit of schema.py, left to the next change of it)
    frozenset({"demcal.campaign.schema", "demcal.campaign.bayes"}),
}
#: functions over the limits, known and being mended: none may be added
KNOWN_BIG: set[str] = set()
#: private names imported across packages, known and being mended
KNOWN_PRIVATE: set[str] = set()


def _sources():
    return [p for p in sorted(SRC.rglob("*.py")) if not p.is_relative_to(ENGINE)]


def _module(path: Path) -> tuple[str, str]:
    """(module name, package name) of a source file."""
    rel = path.relative_to(SRC.parent).with_suffix("")
    if rel.name == "__init__":
        name = ".".join(rel.parts[:-1])
        return name, name
    name = ".".join(rel.parts)
    return name, name.rsplit(".", 1)[0]


def _imports(path: Path):
    """(line, module parts, imported name or None) of every import, relative ones resolved
    (function-level imports included: a lazy import is still a dependency)."""
    _, package = _module(path)
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node.lineno, a.name.split("."), None
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")
            if node.level:
                base = base[:len(base) - node.level + 1]
                mod = base + (node.module.split(".") if node.module else [])
            else:
                mod = node.module.split(".")
            for a in node.names:
                yield node.lineno, mod, a.name


def _is_package(parts) -> bool:
    return (SRC.parent.joinpath(*parts) / "__init__.py").exists()


def _is_module(parts) -> bool:
    return _is_package(parts) or SRC.parent.joinpath(*parts).with_suffix(".py").exists()


def test_functions_are_short_and_narrow():
    big = []
    for p in _sources():
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                a = node.args
                k = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs)
                k += (a.vararg is not None) + (a.kwarg is not None)
                n = node.end_lineno - node.lineno + 1
                if (n > MAX_LINES or k > MAX_PARAMS) and \
                        f"{p.relative_to(SRC)} {node.name}" not in KNOWN_BIG:
                    big.append(f"{p.relative_to(SRC)}:{node.lineno} {node.name}: {n} lines, "
                               f"{k} parameters")
    assert not big, f"over {MAX_LINES} lines or {MAX_PARAMS} parameters:\n" + "\n".join(big)


def test_no_private_name_crosses_a_package():
    """A name with a leading underscore (a module or a function) is imported only inside
    the package that holds it."""
    bad = []
    for p in _sources():
        _, here = _module(p)
        for line, mod, name in _imports(p):
            if mod[0] != "demcal":
                continue
            parts = mod + ([name] if name else [])
            for k, part in enumerate(parts):
                if part.startswith("_") and not part.startswith("__"):
                    holder = parts[:k] if _is_package(parts[:k]) else parts[:k - 1]
                    known = f"{p.relative_to(SRC)} {'.'.join(parts[:k + 1])}" in KNOWN_PRIVATE
                    if ".".join(holder) != here and not known:
                        bad.append(f"{p.relative_to(SRC)}:{line} imports "
                                   f"{'.'.join(parts[:k + 1])}")
                    break
    assert not bad, "\n".join(bad)


def test_no_two_modules_import_each_other():
    edges: dict[str, set[str]] = {}
    for p in _sources():
        me, _ = _module(p)
        for _, mod, name in _imports(p):
            if mod[0] != "demcal":
                continue
            target = mod + [name] if name and _is_module(mod + [name]) else mod
            t = ".".join(target)
            if t != me and not t.startswith("demcal.dem"):
                edges.setdefault(me, set()).add(t)
    pairs = {frozenset({a, b}) for a, outs in edges.items() for b in outs
             if a in edges.get(b, set())}
    new = sorted(" <-> ".join(sorted(c)) for c in pairs - KNOWN_CYCLES)
    assert not new, "modules that import each other:\n" + "\n".join(new)


def test_the_built_in_preset_names_are_those_presets_defines():
    # schema checks a study's preset name against BUILTIN_PRESETS, so that it need not
    # import presets (which imports schema)
    from demcal.campaign.presets import BUILTIN
    from demcal.campaign.schema import BUILTIN_PRESETS

    assert tuple(BUILTIN) == BUILTIN_PRESETS
