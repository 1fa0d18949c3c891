"""The engine's messages name only what a caller can reach: names of ``core.__all__`` (and of
its public rooms ``core.synthetic``, ``core.analysis``, ``core.cohort``; the steps of
``core.repair_surface``).

Every string a message is made of (the literal parts of error texts, notes and warnings; not
docstrings) is scanned, read with ast (nothing imported): a ``core.xxx`` reference must start
with a public name, and a name of one of core's own functions, said in prose or called
``name(``, must be public.
"""

import ast
import re
from pathlib import Path

import core

ROOT = Path(__file__).resolve().parents[2]
PUBLIC = set(core.__all__)
# reachable too: the names of the public rooms (core.synthetic.x, ...) and repair_surface's steps
REACHABLE = (PUBLIC | set(core.synthetic.__all__) | set(core.analysis.__all__) | set(core.cohort.__all__)
             | set(core.mesh.repair.REPAIR_STEPS))


def _functions():
    names = set()
    for path in (ROOT / "core").rglob("*.py"):
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            if isinstance(node, ast.FunctionDef) and not node.name.startswith("_"):
                names.add(node.name)
    return names


MESSAGE_CALLS = {"InputError", "ComputationError", "CardioMapError", "Cancelled", "MappingWarning",
                 "Note", "info", "warning", "info_note", "warning_note", "warn", "append", "insert",
                 "Problem", "add", "reporter", "report", "tell"}


def _name(func):
    return func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")


def _message_strings():
    """(path, line, text) of the literal parts of every message: the strings given to an error,
    a note, a warning or a progress report, and the literal parts of every f-string."""
    for path in sorted((ROOT / "core").rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        seen = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and _name(node.func) in MESSAGE_CALLS:
                parts = [a for a in node.args] + [k.value for k in node.keywords if k.arg != "fix"]
            elif isinstance(node, ast.JoinedStr):
                parts = [node]
            else:
                continue
            for part in parts:
                for sub in ast.walk(part):
                    if isinstance(sub, ast.Constant) and isinstance(sub.value, str) and id(sub) not in seen:
                        seen.add(id(sub))
                        yield path.relative_to(ROOT), sub.lineno, sub.value


def test_no_message_names_a_function_outside_core_all():
    private = _functions() - REACHABLE
    bad = []
    for path, line, text in _message_strings():
        for ref in re.findall(r"\bcore\.([A-Za-z_]\w*)", text):
            if ref not in PUBLIC:
                bad.append(f"{path}:{line}: core.{ref}")
        for word in re.findall(r"\b([a-z][a-z0-9]*_[a-z0-9_]+)\b", text):
            if word in private:
                bad.append(f"{path}:{line}: {word}")
    assert not bad, "messages naming what core.__all__ does not export:\n" + "\n".join(bad)


def test_the_scan_finds_a_private_name():
    private = _functions() - PUBLIC
    assert {"make_winding_consistent", "remove_duplicate_faces", "resolve_landmarks"} <= private
    texts = [t for _, _, t in _message_strings()]
    assert any("fix or delete them" in t for t in texts)            # messages are scanned
    assert not any(t.startswith("Check and complete the landmarks") for t in texts)   # docstrings not
    assert any("vertices have NaN/inf coordinates" in t for t in texts)   # f-strings too
