"""Write the inputs of examples/transfer_headless.py from the embedded data, print the command.

    python tools/example_data.py [OUT_DIR]      # default out/example

- S: the Cobiveco geo2 LV endocardium (data/cobiveco_geo2, already cut at the base); its septal
  landmarks from the RV insertion points (core.propose_rv_insertions / core.lv_septal_from_rv, the
  RV endocardium of the same heart);
- M: a synthetic trabeculated LV inside S (core.synthetic.trabeculated_ventricle);
- T: a second heart, the biv-me patient1 LV (frame 000) cut below the valves (core.propose_base_plane,
  core.cut_by_plane), its septal landmarks from its own RV the same way.

Needs only numpy + scipy (the engine); the printed command runs the example with the bpy wheel.
"""

import os
import shutil
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from core import (  # noqa: E402  # noqa: E402
    cut_by_plane,
    lv_septal_from_rv,
    propose_base_plane,
    propose_rv_insertions,
    read_mesh,
    repair_surface,
    synthetic,
    write_mesh,
)


def _data(*parts):
    return os.path.join(ROOT, "data", *parts)


def lv_septal(V_lv, F_lv, V_rv, F_rv):
    """Septal landmarks of S_LV from the RV insertion points of the same heart."""
    i, j, _ = propose_rv_insertions(V_lv, F_lv, V_rv, F_rv)
    left, right, _ = lv_septal_from_rv(V_lv, F_lv, V_rv[[i, j]])
    return int(left), int(right)


def cut_at_base(V, F):
    V, F, _ = repair_surface(V, F, steps=("merge_duplicate_vertices", "make_winding_consistent"))
    V2, F2, _ = cut_by_plane(V, F, *propose_base_plane(V, F))
    return V2, F2


def main(out):
    os.makedirs(out, exist_ok=True)
    S_path = os.path.join(out, "S_cobiveco_lv.ply")
    shutil.copyfile(_data("cobiveco_geo2", "heart_endo_lv.ply"), S_path)
    VS, FS = read_mesh(S_path)
    VR, FR = read_mesh(_data("cobiveco_geo2", "heart_endo_rv.ply"))
    septal_S = lv_septal(VS, FS, VR, FR)

    VM, FM = synthetic.trabeculated_ventricle(VS, FS, seed=0)
    M_path = os.path.join(out, "M_trabeculae.ply")
    write_mesh(M_path, VM, FM)

    VT, FT = cut_at_base(*read_mesh(_data("bivme_patient1", "patient1_LV_ENDOCARDIAL_000.obj")))
    VTR, FTR = cut_at_base(*read_mesh(_data("bivme_patient1", "patient1_RV_ENDOCARDIAL_000.obj")))
    septal_T = lv_septal(VT, FT, VTR, FTR)
    T_path = os.path.join(out, "T_bivme_lv.ply")
    write_mesh(T_path, VT, FT)

    print(f"S {len(VS)} vertices, septal {septal_S}; M {len(VM)} vertices; "
          f"T {len(VT)} vertices, septal {septal_T}")
    args = ["--detailed", M_path, "--surface", S_path, "--septal", "%d,%d" % septal_S,
            "--target", T_path, "--target-septal", "%d,%d" % septal_T, "--ventricle", "LV",
            "--voxel-size", "1.0", "--out", os.path.join(out, "transferred.ply"),
            "--blend", os.path.join(out, "transferred.blend"),
            "--render", os.path.join(out, "transferred.png")]
    print("python examples/transfer_headless.py -- " + " ".join(args))
    return args


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "out", "example"))
