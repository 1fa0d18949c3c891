"""Transfer to Sequence: one mesh with a shape key per frame, keyed on the timeline (issue 20).

The small scene's M inside S, and three frames of a beating target: T and two smoothly deformed
copies of it (the same vertices and faces: one template), in a "Frames" collection, created out
of order so that the order of their names counts.
"""

import bpy
import numpy as np
import pytest

from conftest import (
    FRAME,
    MM_PER_UNIT,
    Hearts,
    activate,
    expect_error,
    mesh_object,
    pick,
    scene_state,
    snapshot,
    world_mm,
)

NAMES = ("T 10", "T 2", "T 1")          # in the sequence: T 1, T 2, T 10


def _beat(V, t):
    z = V[:, 2]
    zn = (z - z.min()) / (0.0 - z.min())
    ang = np.deg2rad(12.0 * t) * (1.0 - zn)
    s = 1.0 - 0.15 * t * (0.5 + 0.5 * np.sin(np.pi * zn))
    x, y = V[:, 0] * s, V[:, 1] * s
    c, sn = np.cos(ang), np.sin(ang)
    return np.column_stack([c * x - sn * y, sn * x + c * y, z * (1.0 - 0.1 * t)])


@pytest.fixture
def beating(core):
    hearts = Hearts(core)
    VT, FT = core.synthetic.lv_ellipsoid(14.0, 12.0, 30.0, 6.0, 1.5)
    left, right, _ = core.synthetic.lv_ellipsoid_landmarks(VT, FT)
    coll = bpy.data.collections.new("Frames")
    bpy.context.scene.collection.children.link(coll)
    phase = {"T 1": 0.0, "T 2": 0.5, "T 10": 1.0}
    frames = {}
    for name in NAMES:
        ob = mesh_object(name, _beat(VT, phase[name]) / MM_PER_UNIT, FT, location=(-6.0, 0.0, 0.0))
        bpy.context.scene.collection.objects.unlink(ob)
        coll.objects.link(ob)
        ob.cardiomap.role = 'SURFACE'
        ob.cardiomap.voxel_size = FRAME["voxel_size"]
        ob.cardiomap.hemisphere_radius = FRAME["hemisphere_radius"]
        assert pick(ob, int(left), "SEPTAL_LEFT") == {'FINISHED'}
        assert pick(ob, int(right), "SEPTAL_RIGHT") == {'FINISHED'}
        frames[name] = ob
    bpy.context.scene.cardiomap_sequence = coll
    bpy.context.scene.frame_start = 5
    return hearts, [frames[n] for n in ("T 1", "T 2", "T 10")], (int(left), int(right))


def _result():
    obs = [ob for ob in bpy.data.collections["CardioMap"].objects if ob.cardiomap.result == 'SEQUENCE']
    assert len(obs) == 1, [ob.name for ob in obs]
    return obs[0]


def test_one_mesh_with_a_keyed_shape_key_per_frame(addon, core, beating):
    hearts, frames, septal = beating
    before = [snapshot(ob) for ob in [hearts.S, hearts.M] + frames]
    activate(hearts.M)
    assert bpy.ops.cardiomap.transfer_sequence(frame_step=2) == {'FINISHED'}
    assert [snapshot(ob) for ob in [hearts.S, hearts.M] + frames] == before
    ob = _result()
    assert ob.cardiomap.source == "M" and len(ob.data.vertices) == len(hearts.M.data.vertices)
    blocks = ob.data.shape_keys.key_blocks
    assert [b.name for b in blocks] == ["Basis", "1 T 1", "2 T 2", "3 T 10"]
    # the same as the engine on the same data: M follows the template from T 1
    src = hearts.frame(core, "S")
    F = np.array([tuple(p.vertices) for p in frames[0].data.polygons], dtype=np.int64)
    direct = [core.build_frame(world_mm(f), F, "LV", septal, None, **FRAME) for f in frames]
    want = core.transfer_sequence(world_mm(hearts.M), src, direct)
    assert want.follows_template
    for block, P in zip(blocks[1:], want.positions):
        co = np.array([tuple(d.co) for d in block.data])
        np.testing.assert_allclose(co * MM_PER_UNIT, P, atol=1e-3)
    assert np.abs(np.array([tuple(d.co) for d in blocks[3].data])
                  - np.array([tuple(d.co) for d in blocks[1].data])).max() > 0.05   # it beats
    # keyed: each key 1 on its frame (5, 7, 9), 0 on the others, the frame range set
    fcurves = addon.cardiomap_addon.ops.mapping.shape_key_fcurves(ob.data.shape_keys)
    assert sorted(fc.data_path for fc in fcurves) == [f'key_blocks["{b.name}"].value' for b in blocks[1:]]
    scene = bpy.context.scene
    assert (scene.frame_start, scene.frame_end) == (5, 9)
    for j, frame in enumerate((5, 7, 9)):
        scene.frame_set(frame)
        assert [round(b.value, 6) for b in blocks[1:]] == [1.0 if k == j else 0.0 for k in range(3)]
    scene.frame_set(6)                                    # halfway: the two phases blend
    assert [round(b.value, 6) for b in blocks[1:]] == [0.5, 0.5, 0.0]


def test_frames_that_are_not_surfaces_or_missing_are_refused(addon, core, beating):
    hearts, frames, _ = beating
    activate(hearts.M)
    stray = mesh_object("stray", np.eye(3), [(0, 1, 2)])
    bpy.context.scene.collection.objects.unlink(stray)
    bpy.context.scene.cardiomap_sequence.objects.link(stray)
    expect_error(bpy.ops.cardiomap.transfer_sequence, "stray", "not a bounding surface", "Role")
    bpy.data.objects.remove(stray)
    empty = bpy.data.collections.new("Nothing")
    bpy.context.scene.collection.children.link(empty)
    bpy.context.scene.cardiomap_sequence = empty
    expect_error(bpy.ops.cardiomap.transfer_sequence, "Nothing", "is empty")
    bpy.context.scene.cardiomap_sequence = None
    activate(hearts.M)
    assert not bpy.ops.cardiomap.transfer_sequence.poll()
    before = scene_state()
    with pytest.raises(RuntimeError, match="Frames collection"):
        bpy.ops.cardiomap.transfer_sequence()
    assert scene_state() == before


def test_map_panel_offers_it(addon, beating):
    from conftest import draw
    activate(beating[0].M)
    shown = draw("CARDIOMAP_PT_map", bpy.context)
    assert ("prop", "cardiomap_sequence") in shown and ("operator", "cardiomap.transfer_sequence") in shown


def test_esc_cancels_and_creates_nothing(addon, core, beating):
    import time
    import types

    from conftest import Event, FakeWindowManager
    hearts = beating[0]
    VM, FM = core.synthetic.lv_ellipsoid(9.0, 8.0, 20.0, 4.0, 0.3)     # dense: the job takes seconds
    big = mesh_object("M dense", VM / MM_PER_UNIT, FM, location=tuple(hearts.M.location))
    big.rotation_euler = hearts.M.rotation_euler
    big.cardiomap.role, big.cardiomap.surface = 'DETAILED', hearts.S
    bpy.context.view_layer.update()
    activate(big)
    worker = addon.cardiomap_addon.jobs.worker
    op_cls = addon.cardiomap_addon.ops.mapping.CARDIOMAP_OT_transfer_sequence

    class Op(worker.JobOperator):
        reports = []

        def report(self, kind, text):
            self.reports.append(text)

        def prepare(self, context):
            return addon.cardiomap_addon.ops.mapping.sequence_job(bpy.context, self.report)
    assert op_cls.poll(bpy.context)
    before = scene_state()
    c = bpy.context
    context = types.SimpleNamespace(window=object(), window_manager=FakeWindowManager(), workspace=None,
                                    scene=c.scene, view_layer=c.view_layer, preferences=c.preferences)
    op = Op()
    assert op.start_modal(context) == {'RUNNING_MODAL'} and worker.busy()
    t0 = time.perf_counter()
    while op._job.fraction <= 0.0:
        assert not op._job.done, op._job.error
        assert time.perf_counter() - t0 < 60
        time.sleep(0.005)
    assert op.modal(context, Event('ESC', 'PRESS')) == {'RUNNING_MODAL'}
    op._job.join(30)
    assert op.modal(context, Event('TIMER')) == {'CANCELLED'}
    assert isinstance(op._job.error, core.Cancelled) and not worker.busy()
    assert scene_state() == before
    assert any("cancelled" in text for text in op.reports)
