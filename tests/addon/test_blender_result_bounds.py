"""Results made from a copy of their source's mesh get their own bounds (issue 23).

Written through the "position" attribute, a copied mesh kept its source's bounding box, so
Blender culled the result (flat disk, reference frame, transfer) from renders and views in
which the source's old box lay out of sight: the README's pictures came out empty.
"""

import bpy
import numpy as np

from conftest import activate


def _local_bounds(ob):
    co = np.array([tuple(v.co) for v in ob.data.vertices])
    return co.min(axis=0), co.max(axis=0)


def test_flat_and_mapped_results_have_their_own_bounds(hearts):
    S, M = hearts.S, hearts.M
    for ob in (S, M):                              # far from where the results are drawn
        ob.location = (300.0, -200.0, 100.0)
    bpy.context.view_layer.update()
    activate(S)
    assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}
    made = []
    for ob, op in ((S, bpy.ops.cardiomap.flatten_surface), (M, bpy.ops.cardiomap.map_to_reference)):
        activate(ob)
        assert op() == {'FINISHED'}
        made.append(bpy.context.active_object)
    bpy.context.view_layer.update()
    for ob in made:
        box = np.array([tuple(c) for c in ob.bound_box])
        lo, hi = _local_bounds(ob)
        np.testing.assert_allclose(box.min(axis=0), lo, atol=1e-4, err_msg=ob.name)
        np.testing.assert_allclose(box.max(axis=0), hi, atol=1e-4, err_msg=ob.name)
