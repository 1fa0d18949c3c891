"""FrameSettings: validated once, immutable, defaults from core.constants, the frame's cache key."""

import dataclasses
import json

import numpy as np
import pytest

import core
from core import FrameSettings, InputError, constants as C, synthetic


@pytest.fixture(scope="module")
def hemi():
    V, F = synthetic.hemisphere(30.0, 2.0)
    il, ir, ap = synthetic.hemisphere_landmarks(V, F)
    return V, F, (il, ir)


@pytest.fixture(scope="module")
def hemi_frame(hemi):
    V, F, septal = hemi
    return core.build_frame(V, F, settings=FrameSettings(voxel_size=2.0), septal=septal)


def test_defaults_come_from_constants():
    s = FrameSettings()
    assert s.ventricle == "LV"
    assert s.voxel_size == C.DEFAULT_VOXEL_SIZE
    assert s.hemisphere_radius == C.DEFAULT_HEMISPHERE_RADIUS
    assert s.radial_exponent is None
    assert s.exponent == C.DEFAULT_RADIAL_EXPONENT["LV"]
    assert FrameSettings(ventricle="RV").exponent == C.DEFAULT_RADIAL_EXPONENT["RV"]
    assert FrameSettings(radial_exponent=0.5).exponent == 0.5


@pytest.mark.parametrize("kw, match", [
    (dict(ventricle="XV"), "ventricle must be 'LV' or 'RV', got 'XV'"),
    (dict(voxel_size=-1.0), "voxel_size must be a positive number of millimetres"),
    (dict(voxel_size=np.nan), "voxel_size must be a positive"),
    (dict(voxel_size="0.5"), "voxel_size must be a positive"),
    (dict(voxel_size=True), "voxel_size must be a positive"),
    (dict(hemisphere_radius=0), "hemisphere_radius must be a positive number of millimetres"),
    (dict(radial_exponent=0.0), "radial_exponent must be a positive number \\(1 = no warp\\)"),
    (dict(radial_exponent=np.inf), "radial_exponent must be a positive"),
    (dict(radial_exponent="a"), "radial_exponent must be a positive"),
])
def test_bad_settings_are_refused_with_the_reason(kw, match):
    with pytest.raises(InputError, match=match):
        FrameSettings(**kw)


def test_numbers_are_stored_as_floats_and_settings_are_frozen():
    s = FrameSettings(voxel_size=np.float32(1), hemisphere_radius=4, radial_exponent=np.int64(1))
    assert type(s.voxel_size) is float and type(s.hemisphere_radius) is float
    assert type(s.radial_exponent) is float
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.voxel_size = 2.0
    t = s.replace(voxel_size=0.75)
    assert t.voxel_size == 0.75 and s.voxel_size == 1.0 and t.hemisphere_radius == 4.0
    with pytest.raises(InputError, match="voxel_size must be"):
        s.replace(voxel_size=0)
    with pytest.raises(InputError, match="unknown frame setting"):
        s.replace(voxelsize=1.0)


def test_dict_round_trip():
    s = FrameSettings(ventricle="RV", voxel_size=0.8, hemisphere_radius=3.0, radial_exponent=0.5)
    d = s.to_dict()
    assert d == dict(ventricle="RV", voxel_size=0.8, hemisphere_radius=3.0, radial_exponent=0.5)
    assert FrameSettings.from_dict(json.loads(json.dumps(d))) == s
    assert FrameSettings.from_dict({}) == FrameSettings()
    with pytest.raises(InputError, match="unknown frame setting\\(s\\) septal; the settings are ventricle"):
        FrameSettings.from_dict(dict(d, septal=(1, 2)))
    with pytest.raises(InputError, match="must be a dict or FrameSettings"):
        FrameSettings.from_dict([("ventricle", "LV")])


def test_cache_key_changes_with_everything_that_determines_the_frame(hemi, monkeypatch):
    V, F, septal = hemi
    s = FrameSettings()
    k = s.cache_key(V, F, septal)
    assert k == s.cache_key(V.copy(), F.astype(np.int32), tuple(np.int64(i) for i in septal))
    assert len(k) == 32 and int(k, 16) >= 0
    # an explicit default exponent is the same frame as None
    assert FrameSettings(radial_exponent=C.DEFAULT_RADIAL_EXPONENT["LV"]).cache_key(V, F, septal) == k
    other = {
        FrameSettings(ventricle="RV").cache_key(V, F, septal),
        FrameSettings(voxel_size=0.6).cache_key(V, F, septal),
        FrameSettings(hemisphere_radius=4.0).cache_key(V, F, septal),
        FrameSettings(radial_exponent=1.0).cache_key(V, F, septal),
        s.cache_key(V, F, septal[::-1]),
        s.cache_key(V, F, septal, apex=0),
        s.cache_key(V, F, septal, septal_vertex=septal[0]),
        s.cache_key(V + [0, 0, 1e-9], F, septal),
        s.cache_key(V, F[:, ::-1], septal),
        s.cache_key(V[:-1], F[:-1], septal),
    }
    assert k not in other and len(other) == 10
    monkeypatch.setattr(C, "FRAME_FORMAT_VERSION", C.FRAME_FORMAT_VERSION + 1)
    assert s.cache_key(V, F, septal) != k
    monkeypatch.undo()
    monkeypatch.setitem(C.DEFAULT_RADIAL_EXPONENT, "LV", 0.5)    # an engine default changed
    assert s.cache_key(V, F, septal) != k


@pytest.mark.parametrize("septal, apex, match", [
    (None, None, "septal must be a pair"),
    ((1, 2, 3), None, "septal must be a pair"),
    ((1.5, 2), None, "septal must be a vertex index"),
    ((1, 2), "top", "apex must be a vertex index"),
])
def test_cache_key_refuses_bad_landmarks(hemi, septal, apex, match):
    V, F, _ = hemi
    with pytest.raises(InputError, match=match):
        FrameSettings().cache_key(V, F, septal, apex)


def test_build_frame_takes_settings_or_keywords(hemi, hemi_frame):
    V, F, septal = hemi
    fr = hemi_frame
    assert isinstance(fr.settings, FrameSettings)
    assert fr.settings == FrameSettings(voxel_size=2.0)
    assert fr.voxel_size == 2.0 and fr.hemisphere_radius == C.DEFAULT_HEMISPHERE_RADIUS
    assert fr.ventricle == "LV" and fr.radial_exponent == C.DEFAULT_RADIAL_EXPONENT["LV"]
    assert fr.field.voxel_size == 2.0 and fr.field.values.ndim == 3
    by_kw = core.build_frame(V, F, septal=septal, voxel_size=2.0)
    assert by_kw.settings == fr.settings
    P = np.array([[0.0, 0.0, -15.0], [5.0, 3.0, -20.0], [-8.0, 2.0, -10.0]])
    np.testing.assert_array_equal(by_kw.forward(P), fr.forward(P))
    with pytest.raises(InputError, match="either as settings= or as keywords, not both.*voxel_size"):
        core.build_frame(V, F, septal=septal, settings=FrameSettings(), voxel_size=2.0)
    with pytest.raises(InputError, match="settings must be a core.FrameSettings.*from_dict"):
        core.build_frame(V, F, septal=septal, settings=dict(voxel_size=2.0))


def test_settings_saved_with_the_frame(hemi_frame, tmp_path):
    fr = hemi_frame
    fr.save(tmp_path / "f.npz")
    back = core.load_frame(tmp_path / "f.npz")
    assert back.settings == fr.settings and back.septal_vertex is None


def _as_format_2(path, out):
    """Rewrite a frame file's metadata the way format 2 wrote it (settings as a loose dict)."""
    z = dict(np.load(path))
    meta = json.loads(str(z["meta"]))
    s, lm = meta["settings"], meta["landmarks"]
    old = dict(format_version=2, ventricle=s["ventricle"], radial_exponent=1 / 3, h=s["voxel_size"],
               radius=s["hemisphere_radius"], report=meta["report"],
               landmarks={k: v for k, v in lm.items() if k != "septal_vertex"},
               settings=dict(voxel_size=s["voxel_size"], hemisphere_radius=s["hemisphere_radius"],
                             radial_exponent=1 / 3, septal=[lm["left"], lm["right"]], apex=None,
                             septal_vertex=None))
    z["meta"] = np.array(json.dumps(old))
    np.savez_compressed(out, **z)


def test_format_2_files_still_load_and_map_identically(hemi_frame, tmp_path):
    fr = hemi_frame
    fr.save(tmp_path / "new.npz")
    _as_format_2(tmp_path / "new.npz", tmp_path / "old.npz")
    old = core.load_frame(tmp_path / "old.npz")
    assert old.settings.voxel_size == 2.0 and old.radial_exponent == fr.radial_exponent
    P = np.array([[0.0, 0.0, -15.0], [5.0, 3.0, -20.0], [-8.0, 2.0, -10.0]])
    c = fr.forward(P)
    np.testing.assert_array_equal(old.forward(P), c)
    np.testing.assert_array_equal(old.inverse(c), fr.inverse(c))
