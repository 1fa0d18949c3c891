"""Test harness of the Blender extension: a temp Blender user dir, the built zip installed.

At import time (before ``import bpy``) Blender's user folder is a fresh temporary one, so
nothing touches the home directory. The session fixture builds the linux-x64 zip and installs
+ enables it (tools/blender_install.py, shared with the demo); each test starts from an empty
factory file (the extension stays enabled).
"""

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT / "tools") not in sys.path:
    sys.path.insert(0, str(ROOT / "tools"))

from blender_install import PKG, build_zip, install, uninstall, use_temporary_user_folder  # noqa: E402

_USER = use_temporary_user_folder("cardiomap-blender-user-")

import bpy  # noqa: E402  (must come after the user folder is set)


@pytest.fixture(scope="session")
def extension_zip(tmp_path_factory):
    return build_zip(tmp_path_factory.mktemp("dist"), "linux-x64")


@pytest.fixture(scope="session")
def installed(extension_zip):
    install(extension_zip)
    yield
    if PKG in bpy.context.preferences.addons:
        uninstall()


@pytest.fixture
def addon(installed):
    """The installed, enabled extension package (``bl_ext.user_default.cardiomap``).

    Looked up for each test: a test that uninstalls and reinstalls it imports it anew.
    """
    return sys.modules[PKG]


@pytest.fixture
def core(addon):
    """The engine as bundled in the installed extension."""
    return sys.modules[PKG + ".core"]


@pytest.fixture(autouse=True)
def empty_file():
    """Each test starts from an empty factory file (the extension stays enabled)."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    yield


def mesh_object(name, V, F, location=(0.0, 0.0, 0.0)):
    """A new mesh object from arrays, made with plain bpy (independent of the add-on's bridge).

    The steps of ``Mesh.from_pydata`` (add, ``foreach_set`` of co / loop_start / vertices,
    flat shading, edges computed), given arrays instead of Python tuples: a 150 k-vertex mesh
    is made in a fraction of the time of the per-vertex tuple lists.
    """
    me = bpy.data.meshes.new(name)
    V = np.asarray(V, dtype=np.float64).reshape(-1, 3)
    try:
        Fa = np.asarray(F, dtype=np.int32)
    except ValueError:                                            # faces of several sizes
        Fa = None
    if Fa is None or Fa.ndim != 2 or not len(Fa):                 # as from_pydata does it
        me.from_pydata([tuple(v) for v in V], [], [tuple(int(i) for i in f) for f in F])
    else:
        F = Fa
        me.vertices.add(len(V))
        me.loops.add(F.size)
        me.polygons.add(len(F))
        me.vertices.foreach_set("co", V.astype(np.float32).ravel())
        me.polygons.foreach_set("loop_start", np.arange(0, F.size, F.shape[1], dtype=np.int32))
        me.polygons.foreach_set("vertices", F.ravel())
        me.shade_flat()
        me.update(calc_edges=True)
    me.update()
    ob = bpy.data.objects.new(name, me)
    ob.location = location
    bpy.context.scene.collection.objects.link(ob)
    return ob


def import_ply(path, name):
    """Import ``path`` with Blender's own PLY importer; the new object, renamed ``name``."""
    before = set(bpy.data.objects)
    assert bpy.ops.wm.ply_import(filepath=str(path)) == {'FINISHED'}
    (ob,) = [o for o in bpy.data.objects if o not in before]
    ob.name = name
    return ob


def triangles_of(ob):
    """(m, 3) int64 faces of a triangle mesh object (asserts it is one)."""
    import numpy as np
    F = np.array([tuple(p.vertices) for p in ob.data.polygons], dtype=np.int64)
    assert F.shape[1] == 3
    return F


def activate(ob):
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    ob.select_set(True)
    bpy.context.view_layer.objects.active = ob


def snapshot(ob):
    """Everything an operator must not change on an input object."""
    me = ob.data
    co = [tuple(v.co) for v in me.vertices]
    return dict(name=ob.name, mesh=me.name, co=co, n_faces=len(me.polygons),
                attrs=sorted(a.name for a in me.attributes), matrix=[tuple(r) for r in ob.matrix_world],
                role=ob.cardiomap.role,
                landmarks=(ob.cardiomap.septal_left, ob.cardiomap.septal_right, ob.cardiomap.apex),
                other_ventricle=getattr(ob.cardiomap.other_ventricle, "name", None),
                sensitivity=ob.cardiomap.sensitivity)


def scene_state():
    """Snapshots of every mesh object and the names of all objects, meshes and collections."""
    return ({ob.name: snapshot(ob) for ob in bpy.data.objects if ob.type == 'MESH'},
            sorted(bpy.data.objects.keys()), sorted(bpy.data.meshes.keys()),
            sorted(bpy.data.collections.keys()))


def expect_error(op, *words):
    """``op`` reports an ERROR (bpy.ops raises it as RuntimeError) and changes nothing.

    Returns the error text (it contains every one of ``words``).
    """
    before = scene_state()
    with pytest.raises(RuntimeError) as info:
        op()
    text = str(info.value)
    assert text.startswith("Error:"), text
    for w in words:
        assert w in text, (w, text)
    assert scene_state() == before
    return text


# --- a modal operator driven without a window --------------------------------------------------
class FakeWindowManager:
    """The window manager a modal operator talks to, recording the calls (background mode has
    no window)."""

    def __init__(self):
        self.calls = []

    def event_timer_add(self, step, window=None):
        self.calls.append("timer_add")
        return "timer"

    def event_timer_remove(self, timer):
        self.calls.append("timer_remove")

    def modal_handler_add(self, op):
        self.calls.append("modal")

    def progress_begin(self, lo, hi):
        self.calls.append("progress_begin")

    def progress_update(self, value):
        self.calls.append(("progress", value))

    def progress_end(self):
        self.calls.append("progress_end")


class Event:
    """An input event for ``modal()``: TIMER, ESC, ..."""

    def __init__(self, type, value='NOTHING'):
        self.type, self.value = type, value



# --- panels drawn into a layout that records what they show --------------------------------
class StubLayout:
    """Records what a panel draws; checks every property and operator it names exists."""

    def __init__(self, log):
        self.log = log
        self.enabled = True

    def _sub(self, *_args, **_kw):
        return StubLayout(self.log)

    row = column = box = split = _sub

    def label(self, text="", icon='NONE'):
        self.log.append(("label", text))

    def prop(self, data, name, **_kw):
        assert name in data.bl_rna.properties, f"{data} has no property {name!r}"
        self.log.append(("prop", name))

    def operator(self, idname, **_kw):
        group, name = idname.split(".")
        assert hasattr(getattr(bpy.types, f"{group.upper()}_OT_{name}"), "bl_idname"), idname
        self.log.append(("operator", idname))
        return OperatorProps(idname)


class OperatorProps:
    """The properties of an operator button; checks that the panel sets existing ones."""

    def __init__(self, idname):
        group, name = idname.split(".")
        object.__setattr__(self, "rna", getattr(getattr(bpy.ops, group), name).get_rna_type())

    def __setattr__(self, name, value):
        prop = self.rna.properties[name]
        if prop.type == 'ENUM':
            assert value in prop.enum_items.keys(), (name, value)
        object.__setattr__(self, name, value)


def draw(panel_name, context):
    """What panel ``panel_name`` draws in ``context`` as a list of (kind, name); None if polled out."""
    cls = getattr(bpy.types, panel_name)
    if hasattr(cls, "poll") and not cls.poll(context):
        return None
    log = []
    stub = type("PanelStub", (), {"layout": StubLayout(log)})()
    cls.draw(stub, context)
    return log


# --- a small scene: surface S with landmarks, detailed mesh M inside it, target surface T ------
MM_PER_UNIT = 10.0            # the tests' scene: unit scale 0.01 -> 1 Blender unit = 10 mm
FRAME = dict(voxel_size=1.0, hemisphere_radius=3.0)
REFERENCE_SIZE = 15.0         # mm: radius of the reference disk / hemisphere in the tests


def world_mm(ob):
    """World-space vertex positions in mm, computed here independently of the add-on."""
    import numpy as np
    co = np.array([tuple(v.co) for v in ob.data.vertices], dtype=np.float64)
    M = np.array(ob.matrix_world)
    # the scene's unit as typed (float32 0.01 -> 10 mm, 0.001 -> 1 mm): the hearts' Automatic
    # mesh unit (cm, mm), which these tests' meshes are sized for
    mm = round(bpy.context.scene.unit_settings.scale_length * 1000.0, 6)
    return (co @ M[:3, :3].T + M[:3, 3]) * mm


def pick(ob, index, landmark):
    """Select vertex ``index`` alone in Edit Mode and press the landmark button."""
    return in_edit_mode(ob, index, lambda: bpy.ops.cardiomap.set_landmark(landmark=landmark))


def in_edit_mode(ob, index, op):
    """Select vertex ``index`` (or a list) alone in Edit Mode, run ``op()``, back to Object Mode."""
    import bmesh
    activate(ob)
    bpy.ops.object.mode_set(mode='EDIT')
    try:
        bm = bmesh.from_edit_mesh(ob.data)
        bm.verts.ensure_lookup_table()
        for v in bm.verts:
            v.select_set(False)
        for i in ([index] if isinstance(index, int) else index):
            bm.verts[i].select_set(True)
        bm.select_flush_mode()
        bmesh.update_edit_mesh(ob.data)
        return op()
    finally:
        bpy.ops.object.mode_set(mode='OBJECT')


def delete_vertex(ob, index, dissolve=False):
    """Delete vertex ``index`` of ``ob``'s mesh (Object Mode): every later vertex is renumbered.

    ``dissolve``: its faces are merged into one instead of removed (no hole left).
    """
    import bmesh
    bm = bmesh.new()
    bm.from_mesh(ob.data)
    bm.verts.ensure_lookup_table()
    if dissolve:
        bmesh.ops.dissolve_verts(bm, verts=[bm.verts[index]])
    else:
        bmesh.ops.delete(bm, geom=[bm.verts[index]], context='VERTS')
    bm.to_mesh(ob.data)
    bm.free()
    ob.data.update()


class Hearts:
    """S (surface, landmarks picked), M (detailed mesh inside S), T (target surface)."""

    def __init__(self, core, pick_landmarks=True):
        syn = core.synthetic
        bpy.context.scene.unit_settings.scale_length = 1.0 / (1000.0 / MM_PER_UNIT)
        VS, FS = syn.lv_ellipsoid(12.0, 11.0, 25.0, 5.0, 1.5)
        VM, FM = syn.lv_ellipsoid(9.0, 8.0, 20.0, 4.0, 2.0)
        VT, FT = syn.lv_ellipsoid(14.0, 12.0, 30.0, 6.0, 1.5)
        self.landmarks_S = syn.lv_ellipsoid_landmarks(VS, FS)
        self.landmarks_T = syn.lv_ellipsoid_landmarks(VT, FT)
        place = dict(location=(1.0, -2.0, 0.5))
        self.S = mesh_object("S", VS / MM_PER_UNIT, FS, **place)
        self.M = mesh_object("M", VM / MM_PER_UNIT, FM, **place)
        self.T = mesh_object("T", VT / MM_PER_UNIT, FT, location=(-6.0, 0.0, 0.0))
        for ob in (self.S, self.M):
            ob.rotation_euler = (0.3, 0.0, 0.2)
        bpy.context.view_layer.update()
        for ob in (self.S, self.T):
            ob.cardiomap.role = 'SURFACE'
            # lengths are mm whatever the mesh's unit (10 mm here): the engine gets FRAME's mm
            ob.cardiomap.voxel_size = FRAME["voxel_size"]
            ob.cardiomap.hemisphere_radius = FRAME["hemisphere_radius"]
        self.M.cardiomap.role = 'DETAILED'
        self.M.cardiomap.surface = self.S
        bpy.context.scene.cardiomap.target = self.T
        bpy.context.scene.cardiomap.reference_size = REFERENCE_SIZE
        if pick_landmarks:
            for ob, (left, right, _apex) in ((self.S, self.landmarks_S), (self.T, self.landmarks_T)):
                assert pick(ob, int(left), "SEPTAL_LEFT") == {'FINISHED'}
                assert pick(ob, int(right), "SEPTAL_RIGHT") == {'FINISHED'}

    _direct = {}   # the scene is the same in every test: build each direct frame once

    def frame(self, core, name):
        """The frame of S or T built by a direct engine call on the same world-space data."""
        import numpy as np
        if name not in self._direct:
            ob = getattr(self, name)
            lm = getattr(self, f"landmarks_{name}")
            V = world_mm(ob)
            F = np.array([tuple(p.vertices) for p in ob.data.polygons], dtype=np.int64)
            self._direct[name] = core.build_frame(V, F, "LV", (int(lm[0]), int(lm[1])), None,
                                                  **FRAME)
        return self._direct[name]


@pytest.fixture
def hearts(core):
    return Hearts(core)


@pytest.fixture
def heart_files(core, tmp_path):
    """The scene's S, M, T as PLY files in mm (and a closed tetrahedron, an uncut surface).

    Returns (paths by name, "I,J" septal landmarks of S, of T, vertices of S, of M).
    """
    syn = core.synthetic
    VS, FS = syn.lv_ellipsoid(12.0, 11.0, 25.0, 5.0, 1.5)
    VM, FM = syn.lv_ellipsoid(9.0, 8.0, 20.0, 4.0, 2.0)
    VT, FT = syn.lv_ellipsoid(14.0, 12.0, 30.0, 6.0, 1.5)
    closed = (np.array([(0, 0, 0), (10, 0, 0), (0, 10, 0), (0, 0, 10)], float),
              np.array([(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]))
    paths = {}
    for name, (V, F) in (("S", (VS, FS)), ("M", (VM, FM)), ("T", (VT, FT)), ("closed", closed)):
        paths[name] = str(tmp_path / f"{name}.ply")
        core.write_mesh(paths[name], V, F)
    ls, lt = syn.lv_ellipsoid_landmarks(VS, FS), syn.lv_ellipsoid_landmarks(VT, FT)
    return paths, f"{ls[0]},{ls[1]}", f"{lt[0]},{lt[1]}", len(VS), len(VM)
