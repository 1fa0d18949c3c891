"""docs/reference.md and the README's troubleshooting table cannot go stale (issue 23).

- the flag table lists exactly the ``FLAG_*`` constants of ``core.constants``, with their values
  and their names in ``FLAG_NAMES``;
- every ``cardiomap_*`` name the add-on writes (a string literal, or a ``bpy.types.X.cardiomap_*``
  property) is in the reference's tables, and nothing is listed that the add-on does not write;
- the README shows every picture of docs/pictures/ (written by tools/make_pictures.py), each
  exists, and together they stay small;
- the troubleshooting table names every fix of ``cardiomap_addon/blender/messages.py``'s ``FIX_BUTTONS``
  with its button, and every ``fix="..."`` the engine gives has a row.

Read with ast and regular expressions: nothing of the add-on is imported (it needs Blender).
"""

import ast
import re
from pathlib import Path

from core import constants

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = ROOT / "docs" / "reference.md"
README = ROOT / "README.md"


def _section(text, heading):
    """The lines of markdown ``text`` from ``heading`` to the next heading of its level or higher."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip() == heading)
    level = len(heading) - len(heading.lstrip("#"))
    end = next((i for i in range(start + 1, len(lines))
                if re.match(rf"#{{1,{level}}} ", lines[i])), len(lines))
    return lines[start + 1:end]


def _rows(lines):
    """Cells of a markdown table's body rows (header and rule left out)."""
    rows = [[c.strip() for c in line.strip().strip("|").split("|")] for line in lines
            if line.strip().startswith("|")]
    return [r for r in rows[2:]]


def test_flag_table_is_core_constants():
    rows = _rows(_section(REFERENCE.read_text(encoding="utf-8"), "## Flags (`cardiomap_flag`, "
                                                                  "`core.constants.FLAG_*`)"))
    table = {r[0].strip("`"): (int(r[1]), r[2]) for r in rows}
    flags = {name: getattr(constants, name) for name in dir(constants) if name.startswith("FLAG_")
             and isinstance(getattr(constants, name), int)}
    assert set(table) == set(flags), set(table) ^ set(flags)
    for name, bit in flags.items():
        assert table[name][0] == bit, (name, table[name], bit)
        assert table[name][1] == constants.FLAG_NAMES.get(bit, ""), (name, table[name])
    assert set(constants.FLAG_NAMES) == {b for b in flags.values() if b}
    assert "0…511" in REFERENCE.read_text(encoding="utf-8")
    assert sum(constants.FLAG_NAMES) == 511                   # the range the attribute table gives


def _addon_names():
    """Every ``cardiomap_*`` name the add-on's source writes: string literals and bpy.types props."""
    names = set()
    for path in (ROOT / "cardiomap_addon").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) \
                    and re.fullmatch(r"cardiomap_[a-z0-9_]+", node.value):
                names.add(node.value)
            elif isinstance(node, ast.Attribute) and re.fullmatch(r"cardiomap_[a-z0-9_]+", node.attr) \
                    and "bpy.types." in ast.unparse(node.value) + ".":
                names.add(node.attr)
    return names


def test_every_name_the_addon_writes_is_in_the_reference():
    text = REFERENCE.read_text(encoding="utf-8")
    listed = set()
    for heading in ("## Point attributes", "## Custom properties"):
        listed |= {r[0].strip("`") for r in _rows(_section(text, heading))}
    written = _addon_names()
    assert {"cardiomap_x", "cardiomap_flag", "cardiomap_segment", "cardiomap_layer"} <= written
    assert written - listed == set(), f"document these in docs/reference.md: {written - listed}"
    assert listed - written == set(), f"listed but never written by the add-on: {listed - written}"


def _fix_buttons():
    tree = ast.parse((ROOT / "cardiomap_addon" / "blender" / "messages.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "FIX_BUTTONS"
                                                for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError("FIX_BUTTONS not found in cardiomap_addon/blender/messages.py")


def _engine_fixes():
    fixes = set()
    for path in (ROOT / "core").rglob("*.py"):
        fixes |= set(re.findall(r"""fix=["']([a-z_]+)["']""", path.read_text(encoding="utf-8")))
    return fixes


def test_troubleshooting_names_every_fix_and_its_button():
    rows = _rows(_section(README.read_text(encoding="utf-8"), "## Troubleshooting"))
    by_fix = {}
    for r in rows:
        for fix in re.findall(r"`fix=([a-z_]+)`", r[-1]):
            by_fix[fix] = r
    buttons = _fix_buttons()
    for fix, button in buttons.items():
        assert fix in by_fix, f"README Troubleshooting: no row for fix={fix} ({button})"
        assert button in by_fix[fix][-1], (fix, button, by_fix[fix])
    missing = _engine_fixes() - set(by_fix)
    assert not missing, f"README Troubleshooting: engine fixes without a row: {sorted(missing)}"
    assert len(rows) >= len(buttons)


def test_readme_pictures_exist_are_all_shown_and_small():
    text = README.read_text(encoding="utf-8")
    shown = set(re.findall(r"docs/pictures/([\w.-]+\.png)", text))
    folder = ROOT / "docs" / "pictures"
    files = {p.name for p in folder.glob("*.png")}
    assert shown == files, (shown ^ files)
    assert len(files) >= 9                     # a picture per walk-through step and the headless one
    assert sum(p.stat().st_size for p in folder.iterdir()) < 2_000_000
    assert "python tools/make_pictures.py" in text
    script = (ROOT / "tools" / "make_pictures.py").read_text(encoding="utf-8")
    for name in files:                         # each is written by the one command
        assert name in script, name
