"""The engine's shape: small functions with few parameters, private names kept at home.

A compiled loop whose 41 positional arguments no reader can check is what issue 11
mended; these checks keep it mended (``ast`` only, nothing imported or compiled).
"""

import ast
from pathlib import Path

SRC = Path(__file__).parents[2] / "src" / "demcal"
MAX_LINES, MAX_PARAMS = 150, 20


def _functions(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            a = node.args
            n = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs)
            n += (a.vararg is not None) + (a.kwarg is not None)
            yield node.name, node.lineno, node.end_lineno - node.lineno + 1, n


def _package(module):
    """demcal.dem._laws -> demcal.dem (the package a module belongs to)."""
    return module.rsplit(".", 1)[0]


def _private_imports(path):
    """(line, imported name) of private names this module takes from another package."""
    rel = path.relative_to(SRC.parent).with_suffix("")
    module = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
    here = module if rel.name == "__init__" else _package(module)
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [(node.module, a.name) for a in node.names]
        elif isinstance(node, ast.Import):
            names = [(a.name, None) for a in node.names]
        else:
            continue
        for mod, name in names:
            if not mod.startswith("demcal"):
                continue
            parts = mod.split(".") + ([name] if name else [])
            for k, part in enumerate(parts):
                if part.startswith("_") and not part.startswith("__"):
                    # the package that holds the private part (a module's own package)
                    holder = parts[:k]
                    if not (SRC.parent.joinpath(*holder) / "__init__.py").exists():
                        holder = holder[:-1]
                    if ".".join(holder) != here:
                        yield node.lineno, ".".join(parts[: k + 1])
                    break


def test_engine_functions_are_short_and_narrow():
    big = [f"{p.relative_to(SRC)}:{line} {name}: {n} lines, {k} parameters"
           for p in sorted((SRC / "dem").rglob("*.py"))
           for name, line, n, k in _functions(p) if n > MAX_LINES or k > MAX_PARAMS]
    assert not big, "\n".join(big)


def test_no_private_engine_name_crosses_a_package():
    """Nothing outside demcal.dem imports its private modules or names, and the engine
    imports none of another package's. The engine's own subpackages (``dem.batch``, the
    batched backend, which compiles the engine's private contact helpers and laws for
    the GPU: one source of the physics) are inside it."""
    bad = []
    for p in sorted(SRC.rglob("*.py")):
        inside = p.is_relative_to(SRC / "dem")
        for line, name in _private_imports(p):
            engine = name.startswith("demcal.dem.")
            if (inside and not engine) or (engine and not inside):
                bad.append(f"{p.relative_to(SRC)}:{line} imports {name}")
    assert not bad, "\n".join(bad)
