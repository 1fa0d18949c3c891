"""The shape of the code, read with ast (nothing is imported): the rules of docs/architecture.md.

- the import graph of core/ and cardiomap_addon/ has no circle;
- no module of core/ imports from a room above its own (errors, constants < common < io <
  mesh < frame < correspond < synthetic < analysis < cohort);
- the add-on, tools/, bench/ and examples/ use the engine only through the names of ``core.__all__``;
- no function in core/ or cardiomap_addon/ is longer than 120 lines.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ROOMS = ["errors", "constants", "common", "io", "mesh", "frame", "correspond", "synthetic", "analysis",
         "cohort"]
RANK = {room: max(0, i - 1) for i, room in enumerate(ROOMS)}        # errors and constants share 0
MAX_FUNCTION_LINES = 120


def _module_name(path):
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _sources(*folders):
    for folder in folders:
        for path in sorted((ROOT / folder).rglob("*.py")):
            yield path


def _parse(path):
    return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def _imports(path, tree):
    """(target module, imported names, line) of every import in the file, relative ones resolved."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, (), node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".") if package else []
                base = base[:len(base) - (node.level - 1)] if node.level > 1 else base
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            out.append((target, tuple(a.name for a in node.names), node.lineno))
    return out


def _known_modules():
    mods = {}
    for path in _sources("core", "cardiomap_addon"):
        mods[_module_name(path)] = path
    return mods


def _graph():
    mods = _known_modules()
    edges = {m: set() for m in mods}
    for mod, path in mods.items():
        for target, names, _ in _imports(path, _parse(path)):
            for cand in [f"{target}.{n}" if target else n for n in names] + [target]:
                if cand in mods and cand != mod:
                    edges[mod].add(cand)
                    if cand != target:
                        break                       # `from pkg import submodule`
    return edges


def _cycles(edges):
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index, low, on, stack, out, counter = {}, {}, set(), [], [], [0]
    for start in edges:
        if start in index:
            continue
        work = [(start, iter(sorted(edges[start])))]
        index[start] = low[start] = counter[0]
        counter[0] += 1
        stack.append(start)
        on.add(start)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(edges[w]))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def _room(module):
    parts = module.split(".")
    return parts[1] if parts[0] == "core" and len(parts) > 1 else None


def _core_all():
    tree = _parse(ROOT / "core" / "__init__.py")
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "__all__" for t in node.targets):
            return set(ast.literal_eval(node.value))
    raise AssertionError("core/__init__.py defines no __all__")


def test_the_checks_see_the_code():
    edges = _graph()
    assert "core.frame.build" in edges and "cardiomap_addon.jobs.cache" in edges
    assert "core.mesh.surface" in edges["core.frame.build"]
    assert "core.frame.build" in edges["core.correspond.transfer"]
    assert "core" in edges["cardiomap_addon.jobs.cache"]
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_circle():
    cycles = _cycles(_graph())
    assert not cycles, "import circles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_no_room_imports_from_a_room_above_its_own():
    bad = []
    for mod, path in _known_modules().items():
        room = _room(mod)
        if room is None or room not in RANK:             # core/__init__ is the facade over all rooms
            assert mod in ("core",) or not mod.startswith("core."), f"{mod} is in no known room"
            continue
        for target, _, line in _imports(path, _parse(path)):
            other = _room(target)
            if other is not None and other in RANK and RANK[other] > RANK[room]:
                bad.append(f"{path.relative_to(ROOT)}:{line} ({room}) imports {target} ({other})")
    assert not bad, "imports from a higher room:\n" + "\n".join(bad)


def _engine_uses(path, tree, public):
    """Places where a file outside core reaches past ``core.__all__``."""
    bad = []
    modules = {n for n in public if n in ("constants", "synthetic")}
    aliases = set()
    for target, names, line in _imports(path, tree):
        top, _, rest = target.partition(".")
        if top != "core":
            continue
        if not rest:
            if names:
                bad += [f"{n} (line {line})" for n in names if n not in public]
            else:
                aliases.add("core")
        elif rest.split(".")[0] not in modules:
            bad.append(f"core.{rest} (line {line})")
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level and node.module is None:
            aliases |= {a.asname or a.name for a in node.names if a.name == "core"}
        if isinstance(node, ast.Import):
            aliases |= {a.asname or a.name for a in node.names if a.name == "core"}
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in aliases and node.attr not in public):
            bad.append(f"core.{node.attr} (line {node.lineno})")
    return bad


OUTSIDE = [p for p in _sources("cardiomap_addon", "tools", "bench", "examples")]


@pytest.mark.parametrize("path", OUTSIDE, ids=lambda p: str(p.relative_to(ROOT)))
def test_outside_core_only_public_names(path):
    bad = _engine_uses(path, _parse(path), _core_all())
    assert not bad, f"{path.relative_to(ROOT)} uses engine names outside core.__all__: {', '.join(bad)}"


def test_public_check_catches_internals(tmp_path):
    probe = ROOT / "tools" / "probe.py"
    tree = ast.parse("import core\nfrom core import build_frame, _x\nfrom core.frame.build import y\n"
                     "core.frame\ncore.build_frame\n")
    bad = _engine_uses(probe, tree, _core_all())
    assert bad == ["_x (line 2)", "core.frame.build (line 3)", "core.frame (line 4)"]


def _long_functions():
    for path in _sources("core", "cardiomap_addon"):
        for node in ast.walk(_parse(path)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    yield str(path.relative_to(ROOT)), node.name, n


def test_no_long_functions():
    long = [f"{p}::{name} ({n} lines)" for p, name, n in _long_functions()]
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines: " + ", ".join(long)


def test_every_public_name_is_documented():
    text = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    documented = {line.split("`")[1] for line in text.splitlines() if line.startswith("| `")}
    missing = sorted(_core_all() - documented)
    assert not missing, f"names of core.__all__ missing from docs/api.md: {', '.join(missing)}"
    stale = sorted(documented - _core_all())
    assert not stale, f"docs/api.md documents names that are not in core.__all__: {', '.join(stale)}"
