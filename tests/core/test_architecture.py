"""The shape of the code, read with ast (nothing is imported): the rules of docs/architecture.md.

- the import graph of core/ and cardiomap_addon/ has no circle;
- no module of core/ imports from a room above its own (errors, constants < common < io <
  mesh < frame < correspond < synthetic < analysis < cohort);
- every module of cardiomap_addon/ is in one of its rooms (a package with a one-line docstring)
  and imports only its own room or rooms below it (blender < jobs < ui, ops < headless; ui and
  ops share a rank and never import each other); no ops module imports another; only ui and ops
  register classes, and a ``CLASSES`` list is never empty;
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
# the add-on's rooms (docs/architecture.md): ui and ops share a rank, so neither imports the other
ADDON_RANK = {"blender": 0, "jobs": 1, "ui": 2, "ops": 2, "headless": 3}
REGISTERING_ROOMS = ("ui", "ops")
REGISTER_CALLS = {"register_class", "unregister_class", "register_classes_factory"}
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


def _addon_room(module):
    parts = module.split(".")
    return parts[1] if parts[0] == "cardiomap_addon" and len(parts) > 1 else None


def _addon_targets(target, names, known):
    """The add-on modules an import reaches: ``from pkg import mod`` names a module, else the
    imported module itself."""
    if not target or target.split(".")[0] != "cardiomap_addon":
        return []
    subs = [f"{target}.{n}" for n in names if f"{target}.{n}" in known]
    return subs or ([target] if target in known else [])


def _registrations(tree):
    """(what, line) of each class registration and ``CLASSES`` list in a module."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
            if name in REGISTER_CALLS:
                out.append((name, node.lineno))
        elif isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "CLASSES" for t in node.targets):
            out.append(("CLASSES", node.lineno))
    return sorted(out, key=lambda item: item[1])


def _empty_classes(tree):
    return [node.lineno for node in ast.walk(tree)
            if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "CLASSES" for t in node.targets)
            and isinstance(node.value, (ast.List, ast.Tuple)) and not node.value.elts]


def _addon_problems(sources, known):
    """Breaches of the add-on's room rules in ``sources`` ((path, tree) pairs; ``known``: the
    add-on's module names)."""
    bad = []
    for path, tree in sources:
        mod, rel = _module_name(path), path.relative_to(ROOT)
        room = _addon_room(mod)
        if room is None and mod != "cardiomap_addon" or room is not None and room not in ADDON_RANK:
            bad.append(f"{rel} is in no room of the add-on ({', '.join(ADDON_RANK)})")
            continue
        for target, names, line in _imports(path, tree) if room is not None else ():
            for other_mod in _addon_targets(target, names, known):
                other = _addon_room(other_mod)
                if other is None:
                    bad.append(f"{rel}:{line} ({room}) imports the add-on's top package")
                elif other == room:
                    if room == "ops" and mod != "cardiomap_addon.ops" and other_mod != mod:
                        bad.append(f"{rel}:{line} imports {other_mod}: no ops module imports another "
                                   "(what two sections share goes to blender or jobs)")
                elif ADDON_RANK[other] >= ADDON_RANK[room]:
                    bad.append(f"{rel}:{line} ({room}) imports {other_mod} ({other}, not a lower room)")
        if room not in REGISTERING_ROOMS:
            bad += [f"{rel}:{line} {what}: only ui and ops register classes"
                    for what, line in _registrations(tree)]
        bad += [f"{rel}:{line} an empty CLASSES: register only modules that have classes"
                for line in _empty_classes(tree)]
    return bad


def test_addon_rooms_rank_and_registration():
    sources = [(p, _parse(p)) for p in _sources("cardiomap_addon")]
    bad = _addon_problems(sources, {_module_name(p) for p, _ in sources})
    assert not bad, "the add-on's room rules are broken:\n" + "\n".join(bad)


def test_addon_rooms_are_packages_with_a_one_line_docstring():
    for room in ADDON_RANK:
        init = ROOT / "cardiomap_addon" / room / "__init__.py"
        assert init.exists(), f"cardiomap_addon/{room}/ is not a package"
        doc = ast.get_docstring(_parse(init)) or ""
        assert doc and "\n" not in doc, f"cardiomap_addon/{room}/__init__.py: give it a one-line docstring"


def test_addon_checks_catch_each_breach():
    def src(rel, code):
        return ROOT / rel, ast.parse(code)
    known = {"cardiomap_addon"} | {f"cardiomap_addon.{m}" for m in (
        "ops", "ops.frame", "ops.prepare", "blender", "blender.bridge", "jobs", "jobs.worker", "ui",
        "ui.props", "headless", "headless.cli")}
    sources = [
        src("cardiomap_addon/blender/bridge.py", "from ..jobs import worker\nfrom ... import core\n"),
        src("cardiomap_addon/ops/frame.py", "from .prepare import helper\nfrom ..blender import bridge\n"
                                            "from ..ui.props import X\nfrom ..jobs import worker\n"),
        src("cardiomap_addon/ops/__init__.py", "from . import frame, prepare\nCLASSES = [*frame.CLASSES]\n"),
        src("cardiomap_addon/ui/props.py", "import bpy\nCLASSES = []\n"),
        src("cardiomap_addon/jobs/worker.py", "import bpy\nbpy.utils.register_class(Job)\nCLASSES = [Job]\n"),
        src("cardiomap_addon/headless/cli.py", "from ..ops import frame\nfrom ..ui import props\n"),
        src("cardiomap_addon/stray.py", "x = 1\n"),
    ]
    assert _addon_problems(sources, known) == [
        "cardiomap_addon/blender/bridge.py:1 (blender) imports cardiomap_addon.jobs.worker "
        "(jobs, not a lower room)",
        "cardiomap_addon/ops/frame.py:1 imports cardiomap_addon.ops.prepare: no ops module imports another "
        "(what two sections share goes to blender or jobs)",
        "cardiomap_addon/ops/frame.py:3 (ops) imports cardiomap_addon.ui.props (ui, not a lower room)",
        "cardiomap_addon/ui/props.py:2 an empty CLASSES: register only modules that have classes",
        "cardiomap_addon/jobs/worker.py:2 register_class: only ui and ops register classes",
        "cardiomap_addon/jobs/worker.py:3 CLASSES: only ui and ops register classes",
        "cardiomap_addon/stray.py is in no room of the add-on (blender, jobs, ui, ops, headless)",
    ]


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
