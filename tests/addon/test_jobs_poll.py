"""Greyed-out buttons (jobs/poll.py) say why, in words a user can act on."""


import bpy
import pytest

from conftest import (
    Hearts,
    activate,
)


def test_greyed_buttons_say_why(addon, core):
    hearts = Hearts(core)
    why = addon.cardiomap_addon.jobs.poll.why_not
    bpy.ops.object.empty_add()
    assert "Select a mesh" in why(bpy.context)
    activate(hearts.M)
    assert not bpy.ops.cardiomap.build_frame.poll()
    assert "not a Bounding Surface" in why(bpy.context, role='SURFACE')
    with pytest.raises(RuntimeError, match="not a Bounding Surface"):
        bpy.ops.cardiomap.build_frame()          # Blender shows the poll message
    bpy.context.scene.cardiomap.target = None
    with pytest.raises(RuntimeError, match="Choose a Target"):
        bpy.ops.cardiomap.transfer()
    activate(hearts.S)
    with pytest.raises(RuntimeError, match="Edit Mode"):
        bpy.ops.cardiomap.set_landmark(landmark='APEX')
