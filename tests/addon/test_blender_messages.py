"""Engine notes and errors as Blender shows them (blender/messages.py): level, text, the fix's button."""

import numpy as np
import pytest


def test_messages_name_buttons(addon, core):
    messages = addon.cardiomap_addon.blender.messages
    V, F = core.synthetic.hemisphere(20.0, 2.0)
    F = np.concatenate([F, F[:1]])                             # a duplicate face
    with pytest.raises(core.InputError) as e:
        core.require_bounding_surface(V, F)
    assert e.value.fix == "repair_surface" and "(fix: repair_surface)" in str(e.value)
    out = messages.for_ui(e.value, "LV: ")
    assert out == f"LV: {e.value.text} [Repair Surface]" and "core." not in out and "fix:" not in out
    note = core.Note("the cut removed 70 % of the area", "warning", "propose_base_plane")
    assert messages.ui_level(note) == {'WARNING'} and messages.for_ui(note).endswith("[Add Cut Plane]")
    assert messages.ui_level(core.Note("fine")) == {'INFO'} and messages.for_ui("plain") == "plain"
    import inspect
    assert "import re" not in inspect.getsource(messages)      # nothing reads the engine's prose
