"""core/ must run without Blender: importing every module with bpy/bmesh/mathutils blocked works."""

import importlib.util
import subprocess
import sys
from pathlib import Path

from core.common.accel import OPTIONAL_MODULES

ROOT = Path(__file__).resolve().parents[2]




def test_every_core_module_imports_without_blender():
    mods = sorted(".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
                  for p in (ROOT / "core").rglob("*.py"))
    mods = [m for m in mods
            if m not in OPTIONAL_MODULES or importlib.util.find_spec(OPTIONAL_MODULES[m]) is not None]
    code = ("import sys\n"
            "for b in ('bpy', 'bmesh', 'mathutils'): sys.modules[b] = None\n"
            f"import importlib\nfor m in {mods!r}: importlib.import_module(m)\n"
            "print(len(sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert len(mods) > 30


def test_no_blender_import_statement_in_core():
    for p in (ROOT / "core").rglob("*.py"):
        for line in p.read_text().splitlines():
            s = line.strip()
            assert not (s.startswith(("import bpy", "import bmesh", "import mathutils", "from bpy",
                                      "from bmesh", "from mathutils"))), f"{p}: {line}"
