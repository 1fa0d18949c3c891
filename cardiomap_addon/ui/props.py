"""Properties stored on objects (``Object.cardiomap``) and scenes (``Scene.cardiomap``,
``Scene.cardiomap_analysis``, ``Scene.cardiomap_sequence``).

Everything here is saved in the .blend: roles, landmarks (vertex indices of the surface S, each
with its vertex's position, see :mod:`..blender.landmarks`; the named ones as
``CardioMapNamedLandmark`` items, :mod:`..blender.named_landmarks`), frame settings (on the
surface, in mm), what frame was last built, the Analysis panel's settings and the Frames
collection of Transfer to Sequence. Defaults come from ``core.constants``; a surface whose Voxel
Size was never set (or is 0) uses the Preferences' Default Voxel Size
(``blender.settings.voxel_size``).

Lengths (Voxel Size, Hemisphere Radius, Reference Size) hold mm of the heart whatever the scene's
and the mesh's units (``bridge.LENGTH_PROPERTY``: shown "1.5 mm", typed units converted) and
reach the engine through :mod:`..blender.bridge` only. 0, their default, means the default length
in mm.
"""

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from ...core.constants import DEFAULT_HEMISPHERE_RADIUS, DEFAULT_RADIAL_EXPONENT, SENSITIVITY_TOL
from ..blender import bridge
from ..blender.landmarks import position_property, recorded_property, world_property, world_set_property
from ..blender.results import COLUMNS
from ..blender.selection import has_role

__all__ = ["CLASSES", "register_pointers", "unregister_pointers"]

ROLES = [
    ("NONE", "None", "Not used by CardioMap"),
    ("DETAILED", "Detailed Mesh", "Detailed anatomy M (trabeculae, papillary muscles) to map"),
    ("SURFACE", "Bounding Surface", "Bounding surface S: one open surface whose edge is the base"),
]
VENTRICLES = [
    ("LV", "LV", "Left ventricle: S is laid onto the unit disk"),
    ("RV", "RV", "Right ventricle: S is laid onto a half disk"),
]
RESULTS = [
    ("NONE", "None", "Not a CardioMap result"),
    ("FLAT", "Flat Surface", "Bounding surface laid flat"),
    ("REFERENCE", "Reference Frame", "Detailed mesh in the normalized cylinder"),
    ("TRANSFER", "Transferred", "Detailed mesh mapped onto another surface"),
    ("HEMISPHERE", "Hemisphere", "Detailed mesh mapped onto a hemisphere"),
    ("SEQUENCE", "Sequence", "Detailed mesh on every frame of a sequence, a shape key per frame"),
]
LENGTH_UNITS = [
    ("AUTO", "Automatic", "From the mesh's size, the first of mm, m, cm that makes it heart-sized: "
                          "20-300 units across -> mm, 0.02-0.3 -> m, 2-30 -> cm; otherwise the "
                          "scene's unit"),
    ("SCENE", "Scene Units", "The scene's unit scale (CardioMap panel, Units)"),
    ("MILLIMETRE", "mm", "One unit of the mesh is 1 mm (segmentation exports, PLY/OBJ/STL in mm)"),
    ("CENTIMETRE", "cm", "One unit of the mesh is 1 cm"),
    ("METRE", "m", "One unit of the mesh is 1 m"),
]


def _is_surface(_self, ob):
    return has_role(ob, 'SURFACE')


# The Surface / Target pickers list bounding surfaces only. bpy 4.2 as a Python module (the
# wheel the tests use) crashes at interpreter exit when a PointerProperty has a poll callback,
# so there the pickers list every object; the operators check the role either way.
_IN_MODULE_42 = bpy.app.version < (4, 3, 0) and not bpy.app.binary_path
_SURFACE_POLL = {} if _IN_MODULE_42 else {"poll": _is_surface}


class CardioMapNamedLandmark(bpy.types.PropertyGroup):
    """One named landmark: its name ``label`` and a vertex of the surface.

    The name is ``label``, not the PropertyGroup's built-in ``name`` (whose tooltip is Blender's
    and cannot be replaced); files saved before hold it in ``name``
    (:mod:`..blender.named_landmarks`: read from there, moved into ``label`` on load)."""
    label: StringProperty(name="Name",
                          description="Name of this landmark: Transfer to Target moves it exactly "
                                      "onto the Target's landmark of the same name (a name only "
                                      "one of the two surfaces has is ignored)")
    vertex: IntProperty(name="Vertex", default=-1, min=-1,
                        description="Vertex index of this landmark on the bounding surface")
    vertex_at: position_property("vertex")
    vertex_recorded: recorded_property("vertex")
    vertex_world: world_property("vertex")
    vertex_world_set: world_set_property("vertex")


class CardioMapObjectSettings(bpy.types.PropertyGroup):
    role: EnumProperty(name="Role", items=ROLES, default="NONE",
                       description="What this object is for CardioMap")
    length_unit: EnumProperty(
        name="Mesh Unit", items=LENGTH_UNITS, default="AUTO",
        description="What one unit of this mesh's coordinates is; automatic: from its size (a heart "
                    "is 20-300 mm across: 20-300 units -> mm, 0.02-0.3 -> m, 2-30 -> cm)")
    surface: PointerProperty(name="Surface", type=bpy.types.Object, **_SURFACE_POLL,
                             description="Bounding surface S this detailed mesh lies in")
    ventricle: EnumProperty(name="Ventricle", items=VENTRICLES, default="LV",
                            description="Which ventricle this surface bounds")
    septal_left: IntProperty(name="Septal Left", default=-1, min=-1,
                             description="Vertex index of P_L, the inferior (posterior) RV insertion "
                                         "on the base edge (-1: not set)")
    septal_right: IntProperty(name="Septal Right", default=-1, min=-1,
                              description="Vertex index of P_R, the anterior RV insertion on the "
                                          "base edge (-1: not set)")
    apex: IntProperty(name="Apex", default=-1, min=-1,
                      description="Vertex index of the apex (used when Automatic Apex is off)")
    septal_left_at: position_property("septal_left")
    septal_right_at: position_property("septal_right")
    apex_at: position_property("apex")
    septal_left_recorded: recorded_property("septal_left")
    septal_right_recorded: recorded_property("septal_right")
    apex_recorded: recorded_property("apex")
    septal_left_world: world_property("septal_left")
    septal_right_world: world_property("septal_right")
    apex_world: world_property("apex")
    septal_left_world_set: world_set_property("septal_left")
    septal_right_world_set: world_set_property("septal_right")
    apex_world_set: world_set_property("apex")
    landmarks_centroid: FloatVectorProperty(name="Centroid when landmarks were set", size=3,
                                            options={'HIDDEN'},
                                            description="Local centroid of the mesh when a landmark was "
                                                        "last recorded (to tell a whole-mesh transform)")
    landmarks_vertex_count: IntProperty(name="Vertices when landmarks were set", default=0,
                                        options={'HIDDEN'},
                                        description="Vertex count of the mesh when a landmark was "
                                                    "last recorded (to say which edit removed one)")
    apex_auto: BoolProperty(name="Automatic Apex", default=True,
                            description="Find the apex as the point farthest from the base")
    named_landmarks: CollectionProperty(type=CardioMapNamedLandmark, name="Named Landmarks",
                                        description="Extra landmarks that Transfer matches by name")
    voxel_size: FloatProperty(name="Voxel Size", default=0.0, min=0.0, precision=3,
                              **bridge.LENGTH_PROPERTY,
                              description="Grid spacing of the Laplace solve (mm of the heart, "
                                          "typed units converted); smaller is more accurate "
                                          "and slower (0: the Preferences' Default Voxel Size "
                                          "applies)")
    hemisphere_radius: FloatProperty(name="Hemisphere Radius", default=0.0, min=0.0, precision=3,
                                     **bridge.LENGTH_PROPERTY,
                                     description="Radius of the inner hemisphere H (mm of the "
                                                 "heart; 0: "
                                                 f"{DEFAULT_HEMISPHERE_RADIUS:g} mm)")
    radial_exponent_auto: BoolProperty(name="Default Radial Exponent", default=True,
                                       description="Use the paper's exponent (LV 1/3, RV 1)")
    radial_exponent: FloatProperty(name="Radial Exponent", default=DEFAULT_RADIAL_EXPONENT["LV"],
                                   min=0.05, soft_max=3.0,
                                   description="Exponent of the radial stretch of the flat map")
    other_ventricle: PointerProperty(name="Other Ventricle", type=bpy.types.Object,
                                     **_SURFACE_POLL,
                                     description="Bounding surface of the other ventricle of the "
                                                 "same heart (the LV for an RV, the RV for an LV), "
                                                 "used by the automatic landmarks")
    sensitivity_tolerance: FloatProperty(name="Tolerance", default=SENSITIVITY_TOL, min=1e-6,
                                         soft_max=0.2,
                                         precision=3,
                                         description="Largest acceptable change of the flat map "
                                                     "(unit-disk units) for Landmark Sensitivity")
    sensitivity: StringProperty(name="Sensitivity", default="",
                                description="Result of the last Landmark Sensitivity run")
    cut_plane: PointerProperty(name="Cut Plane", type=bpy.types.Object,
                               description="Plane the base is cut at (its +Z away from the apex)")
    frame_key: StringProperty(name="Frame", default="",
                              description="Cache key of the frame last built for this surface")
    frame_info: StringProperty(name="Frame Settings", default="",
                               description="Ventricle, voxel size and hemisphere of that frame")
    frame_built: StringProperty(name="Frame Built", default="",
                                description="When that frame was built (or loaded)")
    result: EnumProperty(name="Result", items=RESULTS, default="NONE",
                         description="What kind of CardioMap result this object is")
    source: StringProperty(name="Source", default="",
                           description="Name of the object this result was made from")


class CardioMapSceneSettings(bpy.types.PropertyGroup):
    target: PointerProperty(name="Target", type=bpy.types.Object, **_SURFACE_POLL,
                            description="Bounding surface (with landmarks) to transfer onto")
    units: EnumProperty(
        name="Units",
        items=[("SCENE", "Scene Units", "Honour the scene's unit scale (1 unit = scale x 1 m)"),
               ("MILLIMETRE", "1 Unit = 1 mm", "Meshes imported straight from segmentations")],
        default="SCENE", description="How Blender lengths convert to the engine's millimetres")
    reference_size: FloatProperty(name="Reference Size", default=0.0, min=0.0, precision=3,
                                  **bridge.LENGTH_PROPERTY,
                                  description="Radius/height given to the unit reference frame "
                                              "(flat disk, normalized cylinder, hemisphere), in "
                                              "mm of the heart mapped (0: "
                                              f"{bridge.REFERENCE_SIZE_MM:g} mm)")
    show_landmarks: BoolProperty(name="Show Landmarks", default=True,
                                 description="Draw the landmarks of surfaces in the viewport")
    refine_correspondence: BoolProperty(
        name="Refine Correspondence", default=False,
        description="Transfer to Target and Transfer to Sequence also warp the flat map so that "
                    "the two hearts' surfaces coincide (slower; the warp is computed once per pair "
                    "of surfaces). Off by default: on the correspondence bench it is closer than the "
                    "plain transfer on most pairs of hearts but further on some (bench/README)")


SECTORS = [("landmarks", "Landmarks",
             "Basal and mid septum between the two septal landmarks (Cerqueira's landmark rule)"),
           ("equal", "Equal", "Six 60 degree sectors from the mid septum")]


class CardioMapAnalysisSettings(bpy.types.PropertyGroup):
    sectors: EnumProperty(name="Sectors", items=SECTORS, default="landmarks",
                          description="How the basal and mid rings of the LV are cut into sectors")
    layer_bands: IntProperty(name="Layers", default=3, min=1, max=20,
                             description="Number of equal transmural bands of depth d")
    column: EnumProperty(name="Value", items=[c[:3] for c in COLUMNS], default="fractal_dimension",
                         description="The measure the bull's-eye shows")
    directory: StringProperty(name="Analysis Folder", subtype='DIR_PATH', default="",
                              description="Where the measures CSV and the bull's-eye PNG are "
                                          "written (empty: next to the saved .blend file)")


CLASSES = [CardioMapNamedLandmark, CardioMapObjectSettings, CardioMapSceneSettings,
           CardioMapAnalysisSettings]


def register_pointers():
    bpy.types.Object.cardiomap = PointerProperty(type=CardioMapObjectSettings)
    bpy.types.Scene.cardiomap = PointerProperty(type=CardioMapSceneSettings)
    bpy.types.Scene.cardiomap_analysis = PointerProperty(type=CardioMapAnalysisSettings)
    bpy.types.Scene.cardiomap_sequence = PointerProperty(
        type=bpy.types.Collection, name="Frames",
        description="Collection of the bounding surfaces of a sequence (e.g. the phases of a cardiac "
                    "cycle), in the order of their names: Transfer to Sequence maps the detailed mesh "
                    "onto each")


def unregister_pointers():
    del bpy.types.Scene.cardiomap_sequence
    del bpy.types.Scene.cardiomap_analysis
    del bpy.types.Scene.cardiomap
    del bpy.types.Object.cardiomap
