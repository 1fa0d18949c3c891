"""Refine Correspondence in Transfer to Target / Transfer to Sequence (issue 20, Blender).

The option is off by default (the bench has pairs where refinement is worse): off, the result is
the plain transfer bit for bit; on, the positions are those of ``core.transfer(..., refine=True)``
on the same frames and a report line says how far apart the surfaces were before and after.
"""

import bpy
import numpy as np
import test_ops_map_sequence

from conftest import MM_PER_UNIT, activate, draw, snapshot, world_mm

beating = test_ops_map_sequence.beating   # the fixture: three frames of one template in a Frames collection


def _result(kind):
    obs = [ob for ob in bpy.data.collections["CardioMap"].objects if ob.cardiomap.result == kind]
    assert len(obs) == 1, [ob.name for ob in obs]
    return obs[0]


def _co(ob):
    co = np.empty(3 * len(ob.data.vertices), np.float32)
    ob.data.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)


def _float32_like_result(addon, P, like):
    """What the add-on writes for engine positions P (mm) into a mesh, as float32."""
    bridge = addon.cardiomap_addon.blender.bridge
    return np.asarray(bridge.positions_from_mm(P, bpy.context.scene, like), np.float32)


def test_option_is_off_by_default_and_shown(addon, hearts):
    settings = bpy.context.scene.cardiomap
    assert settings.refine_correspondence is False
    prop = settings.bl_rna.properties["refine_correspondence"]
    assert "Off by default" in prop.description and "further" in prop.description   # and why
    activate(hearts.M)
    shown = draw("CARDIOMAP_PT_map", bpy.context)
    assert ("prop", "refine_correspondence") in shown


def test_refine_off_is_the_plain_transfer_bit_for_bit(addon, core, hearts, capfd):
    activate(hearts.M)
    assert bpy.ops.cardiomap.transfer() == {'FINISHED'}
    got = _co(_result("TRANSFER"))
    plain = core.transfer(world_mm(hearts.M), hearts.frame(core, "S"), hearts.frame(core, "T"),
                          return_flags=True)[0]
    np.testing.assert_array_equal(got, _float32_like_result(addon, plain, hearts.T))
    out = capfd.readouterr()
    assert "before refinement" not in out.out + out.err


def test_refine_on_equals_core_transfer_refine(addon, core, hearts, capfd):
    before = [snapshot(ob) for ob in (hearts.S, hearts.M, hearts.T)]
    bpy.context.scene.cardiomap.refine_correspondence = True
    activate(hearts.M)
    assert bpy.ops.cardiomap.transfer() == {'FINISHED'}
    assert [snapshot(ob) for ob in (hearts.S, hearts.M, hearts.T)] == before
    ob = _result("TRANSFER")
    S, T = hearts.frame(core, "S"), hearts.frame(core, "T")
    want, flags = core.transfer(world_mm(hearts.M), S, T, refine=True, return_flags=True)
    plain = core.transfer(world_mm(hearts.M), S, T, return_flags=True)[0]
    got = _co(ob)
    np.testing.assert_allclose(got * MM_PER_UNIT, want, atol=1e-3)
    assert np.abs(want - plain).max() > 0.05             # refinement changed something
    read = addon.cardiomap_addon.blender.bridge.read_point_attribute
    np.testing.assert_array_equal(read(ob.data, "cardiomap_flag"), flags)
    fit = core.refine_warp(S, T).refine_report
    out = capfd.readouterr()
    text = out.out + out.err
    assert (f"the surfaces were {fit.before:.2f} mm apart before refinement, "
            f"{fit.after:.2f} mm after") in text
    assert fit.after < fit.before


def test_refine_stage_is_inside_the_job_and_cancellable(addon, core, hearts):
    bpy.context.scene.cardiomap.refine_correspondence = True
    activate(hearts.M)
    messages = []
    job = addon.cardiomap_addon.ops.mapping.map_job(bpy.context, "TRANSFER",
                                                lambda level, text: messages.append(text))
    plain_progress = job.progress

    def progress(fraction, message=""):
        plain_progress(fraction, message)
        messages.append(message)
        if "refining the correspondence" in message:
            job.cancel()                    # ESC while the warp is being fitted

    job.progress = progress
    objects = sorted(bpy.data.objects.keys())
    job.run()
    assert isinstance(job.error, core.Cancelled), job.error
    assert job.result is None and sorted(bpy.data.objects.keys()) == objects
    assert any("refining the correspondence" in m for m in messages)


def test_sequence_passes_the_option_through(addon, core, hearts, capfd):
    coll = bpy.data.collections.new("Frames")
    bpy.context.scene.collection.children.link(coll)
    coll.objects.link(hearts.T)
    bpy.context.scene.cardiomap_sequence = coll
    bpy.context.scene.cardiomap.refine_correspondence = True
    activate(hearts.M)
    assert bpy.ops.cardiomap.transfer_sequence() == {'FINISHED'}
    ob = _result("SEQUENCE")
    S, T = hearts.frame(core, "S"), hearts.frame(core, "T")
    want = core.transfer_sequence(world_mm(hearts.M), S, [T], refine=True)
    key = ob.data.shape_keys.key_blocks[1]
    co = np.array([tuple(d.co) for d in key.data])
    np.testing.assert_allclose(co * MM_PER_UNIT, want.positions[0], atol=1e-3)
    direct = core.transfer(world_mm(hearts.M), S, T, refine=True, return_flags=True)[0]
    np.testing.assert_allclose(co * MM_PER_UNIT, direct, atol=1e-3)
    fit = core.refine_warp(S, T).refine_report
    out = capfd.readouterr()
    assert f"onto T: the surfaces were {fit.before:.2f} mm apart" in out.out + out.err


def test_sequence_on_a_shared_template_refines_onto_the_first_frame(addon, core, beating, capfd):
    from conftest import FRAME
    hearts, frames, septal = beating
    bpy.context.scene.cardiomap.refine_correspondence = True
    activate(hearts.M)
    assert bpy.ops.cardiomap.transfer_sequence() == {'FINISHED'}
    blocks = _result("SEQUENCE").data.shape_keys.key_blocks
    src = hearts.frame(core, "S")
    F = np.array([tuple(p.vertices) for p in frames[0].data.polygons], dtype=np.int64)
    direct = [core.build_frame(world_mm(f), F, "LV", septal, None, **FRAME) for f in frames]
    want = core.transfer_sequence(world_mm(hearts.M), src, direct, refine=True)
    plain = core.transfer_sequence(world_mm(hearts.M), src, direct)
    assert want.follows_template
    for block, P, P0 in zip(blocks[1:], want.positions, plain.positions):
        co = np.array([tuple(d.co) for d in block.data]) * MM_PER_UNIT
        np.testing.assert_allclose(co, P, atol=1e-3)
        assert np.nanmax(np.abs(P - P0)) > 0.05
    text = "".join(capfd.readouterr())
    assert text.count("mm apart before refinement") == 1          # one warp: onto frame 1
    assert "onto T 1: the surfaces were" in text
