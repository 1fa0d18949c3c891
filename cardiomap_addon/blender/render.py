"""Still renders with Cycles on the CPU: the headless ``--render`` picture and the demo's.

:func:`render_still` renders some objects through a camera (the rest hidden meanwhile);
:func:`render_png` adds a camera and a sun framing the objects first. Objects passed as
``translucent`` (e.g. the target heart around a transferred mesh) get a see-through material
on their object (the mesh and its materials are left alone).
"""

import math
import os

import bpy
import numpy as np

from . import bridge
from .results import node_material

__all__ = ["render_still", "render_png", "translucent_material", "TRANSLUCENT_RGBA"]

TRANSLUCENT_RGBA = (0.55, 0.60, 0.72, 0.25)    # colour and alpha of translucent surfaces
TRANSLUCENT = "CardioMap Translucent"


def translucent_material():
    """The see-through material of surfaces drawn around a result (created once)."""
    mat = bpy.data.materials.get(TRANSLUCENT)
    if mat is not None:
        return mat
    mat, bsdf = node_material(TRANSLUCENT)
    bsdf.inputs["Base Color"].default_value = TRANSLUCENT_RGBA
    bsdf.inputs["Alpha"].default_value = TRANSLUCENT_RGBA[3]
    mat.diffuse_color = TRANSLUCENT_RGBA
    return mat


def _make_translucent(ob):
    """Give ``ob`` the translucent material on object-linked slots (its mesh is unchanged)."""
    if not ob.material_slots:
        ob.data.materials.append(None)       # one slot to link the object's material into
    for slot in ob.material_slots:
        slot.link = 'OBJECT'
        slot.material = translucent_material()


def render_still(objects, camera, path, samples=16, resolution=(640, 480), engine='CYCLES'):
    """Render ``objects`` seen by ``camera`` with ``engine`` into the PNG ``path``: Cycles on the
    CPU (``samples`` its samples), an EEVEE engine (``samples`` its anti-aliasing samples) or
    Workbench.

    Every other object of the scene is hidden from the render meanwhile (pass the lights to
    keep among ``objects``). Other render settings (denoising, bounces, colour management,
    Workbench shading) are the caller's. Returns ``path``.
    """
    scene = bpy.context.scene
    shown = set(objects) | {camera}
    hidden = [ob for ob in scene.objects if ob not in shown and not ob.hide_render]
    for ob in hidden:
        ob.hide_render = True
    scene.camera = camera
    scene.render.engine = engine
    if engine == 'CYCLES':
        scene.cycles.device = 'CPU'
        scene.cycles.samples = samples
    elif engine.startswith('BLENDER_EEVEE'):
        scene.eevee.taa_render_samples = samples
    scene.render.resolution_x, scene.render.resolution_y = resolution
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = 'PNG'
    scene.render.filepath = os.path.abspath(path)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    try:
        bpy.ops.render.render(write_still=True)
    finally:
        for ob in hidden:
            ob.hide_render = False
    return path


def _world_points(objects):
    P = np.vstack([bridge.vertex_positions(ob.data) @ np.array(ob.matrix_world)[:3, :3].T
                   + np.array(ob.matrix_world)[:3, 3] for ob in objects])
    return P[np.all(np.isfinite(P), axis=1)]        # (bound_box is stale before an evaluation)


def render_png(objects, path, samples=16, resolution=(640, 480), translucent=()):
    """Render ``objects`` and ``translucent`` ones (the others hidden) into ``path``.

    A camera and a sun framing them all are added to the scene.
    """
    from mathutils import Vector
    scene = bpy.context.scene
    for ob in translucent:
        _make_translucent(ob)
    everything = [*objects, *translucent]
    P = _world_points(everything)
    lo, hi = Vector(P.min(axis=0)), Vector(P.max(axis=0))
    center, radius = (lo + hi) / 2, max((hi - lo).length / 2, 1e-6)
    cam_data = bpy.data.cameras.new("CardioMap camera")
    cam_data.lens = 50.0
    cam_data.clip_end = radius * 100
    cam = bpy.data.objects.new("CardioMap camera", cam_data)
    direction = Vector((1.0, -1.2, 0.8)).normalized()
    cam.location = center + direction * radius * 3.2
    cam.rotation_euler = (-direction).to_track_quat('-Z', 'Y').to_euler()
    light_data = bpy.data.lights.new("CardioMap light", 'SUN')
    light_data.energy = 3.0
    light = bpy.data.objects.new("CardioMap light", light_data)
    light.rotation_euler = (math.radians(40), math.radians(10), math.radians(30))
    for ob in (cam, light):
        scene.collection.objects.link(ob)
    if scene.world is None:
        scene.world = bpy.data.worlds.new("CardioMap world")
    scene.world.color = (0.8, 0.8, 0.8)
    background = scene.world.node_tree.nodes.get("Background") if scene.world.node_tree else None
    if background is not None:
        background.inputs["Color"].default_value = (0.8, 0.8, 0.8, 1.0)
    return render_still([*everything, light], cam, path, samples, resolution)
