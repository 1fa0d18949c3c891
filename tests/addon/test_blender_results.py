"""New results (blender/results.py): selected, active, placed beside their source."""


import bpy
import numpy as np

from conftest import (
    MM_PER_UNIT,
    REFERENCE_SIZE,
    Hearts,
    activate,
)


# --- results where the user looks ---------------------------------------------------------
def _bounds(ob):
    co = np.array([tuple(ob.matrix_world @ v.co) for v in ob.data.vertices])
    co = co[np.all(np.isfinite(co), axis=1)]          # the engine's NaN for unmappable points
    return co.min(0), co.max(0)


def test_new_results_are_selected_active_and_beside_their_source(addon, core):
    hearts = Hearts(core)
    for op, source, kind in ((bpy.ops.cardiomap.map_to_reference, hearts.M, 'REFERENCE'),
                             (bpy.ops.cardiomap.map_to_hemisphere, hearts.M, 'HEMISPHERE'),
                             (bpy.ops.cardiomap.flatten_surface, hearts.S, 'FLAT')):
        activate(source)
        hearts.T.select_set(True)                   # an earlier selection: cleared
        assert op() == {'FINISHED'}
        ob = bpy.context.view_layer.objects.active
        assert ob.cardiomap.result == kind and ob.cardiomap.source == source.name
        assert list(bpy.context.selected_objects) == [ob]
        lo, hi = _bounds(ob)
        slo, shi = _bounds(source)
        assert lo[0] > shi[0]                       # to the +x side, not overlapping
        gap = lo[0] - shi[0]
        assert gap < 0.5 * np.max(shi - slo)        # near it, not ~300 mm away
        assert abs((lo[2] + hi[2]) / 2 - (slo[2] + shi[2]) / 2) < 1e-3
        assert tuple(ob.rotation_euler) == (0, 0, 0) and tuple(ob.scale) == (1, 1, 1)
        assert np.linalg.norm(ob.location) > 0      # the offset is in the transform ...
    ref = next(o for o in bpy.data.objects if o.cardiomap.result == 'REFERENCE')
    read = addon.cardiomap_addon.blender.bridge.read_point_attribute
    xyd = np.column_stack([read(ref.data, n) for n in ("cardiomap_x", "cardiomap_y",
                                                        "cardiomap_depth")])
    local = np.array([tuple(v.co) for v in ref.data.vertices])
    size = REFERENCE_SIZE
    np.testing.assert_allclose(local, xyd * size / MM_PER_UNIT, atol=1e-4)   # ... not the data
    activate(hearts.M)
    assert bpy.ops.cardiomap.transfer() == {'FINISHED'}
    moved = bpy.context.view_layer.objects.active
    assert moved.cardiomap.result == 'TRANSFER' and list(bpy.context.selected_objects) == [moved]
    assert moved.matrix_world == moved.matrix_world.Identity(4)    # inside the target
    lo, hi = _bounds(moved)
    tlo, thi = _bounds(hearts.T)
    assert np.all(lo >= tlo - 0.2) and np.all(hi <= thi + 0.2), (lo, hi, tlo, thi)
