"""Renders of tools/demo.py: the source, the reference frame and the transferred result.

Cycles on the CPU with orthographic cameras framed on the objects' bounding boxes. The
bounding surfaces are drawn translucent, the detailed meshes with the add-on's *CardioMap
Depth* material (depth 0 on S red -> 1 on H blue). The hearts are viewed from the side with
the base up: the long axis is the normal of ``core.propose_base_plane`` and the view
direction is at right angles to the septal direction, so both hearts are seen alike.
"""

import os

import bpy
import numpy as np
from mathutils import Matrix, Vector

__all__ = ["render_views"]

SURFACE_RGBA = (0.55, 0.60, 0.72, 0.22)     # translucent S and T
DISK_RGBA = (0.62, 0.66, 0.78, 1.0)         # the flat disk of S
CYLINDER_RGBA = (0.35, 0.38, 0.45, 1.0)    # outline of the unit cylinder
BACKGROUND = (1.0, 1.0, 1.0)
FILL, KEY = 0.35, 3.0                       # world fill light strength, sun strength
DEPTH_STOPS = (0.0, 0.2, 0.5)               # depth of the red, yellow, blue stops of the ramp
BACKDROP_SNAP = 0.965                       # lighter pixels (all channels) are backdrop
CAGE = 0.25                                 # mm: thickness of the cylinder's wireframe


def _material(name, rgba):
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    bsdf = next(n for n in mat.node_tree.nodes if n.type == 'BSDF_PRINCIPLED')
    bsdf.inputs["Base Color"].default_value = rgba
    bsdf.inputs["Alpha"].default_value = rgba[3]
    bsdf.inputs["Roughness"].default_value = 0.6
    mat.diffuse_color = rgba
    return mat


def _set_material(ob, mat):
    ob.data.materials.clear()
    ob.data.materials.append(mat)


def _shade_smooth(ob):
    ob.data.polygons.foreach_set("use_smooth", np.ones(len(ob.data.polygons), dtype=bool))
    ob.data.update()


def _heart_view(core, V, F, septal):
    """(view direction towards the camera, up) of a heart: side view, base up."""
    origin, up = core.propose_base_plane(V, F)
    up = Vector(up)
    septum = Vector((V[septal[0]] + V[septal[1]]) / 2 - origin)
    septum = (septum - septum.dot(up) * up).normalized()
    return (up.cross(septum) + 0.35 * up).normalized(), up


def _camera(name, points, direction, up, aspect, margin=1.06):
    """An orthographic camera looking along -direction, framing ``points`` ((n, 3), units)."""
    direction, up = Vector(direction).normalized(), Vector(up)
    right = up.cross(direction).normalized()
    up = direction.cross(right)
    xs, ys, zs = (points @ np.array(a) for a in (right, up, direction))
    centre = (right * (xs.min() + xs.max()) + up * (ys.min() + ys.max())) / 2
    depth = float(np.ptp(zs))
    data = bpy.data.cameras.new(name)
    data.type = 'ORTHO'
    data.ortho_scale = margin * max(np.ptp(xs), np.ptp(ys) * aspect)
    data.clip_start, data.clip_end = 0.1, 4 * depth + 10
    cam = bpy.data.objects.new(name, data)
    cam.matrix_world = Matrix.Translation(centre + direction * (zs.max() + depth + 5)) @ \
        Matrix((right, up, direction)).transposed().to_4x4()
    bpy.context.scene.collection.objects.link(cam)
    return cam


def _world():
    """White behind the objects, a dim grey fill light on them (Light Path: Is Camera Ray)."""
    scene = bpy.context.scene
    world = bpy.data.worlds.get("Demo world") or bpy.data.worlds.new("Demo world")
    scene.world = world
    world.color = BACKGROUND
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    nodes, links = world.node_tree.nodes, world.node_tree.links
    nodes.clear()
    fill, backdrop = nodes.new("ShaderNodeBackground"), nodes.new("ShaderNodeBackground")
    fill.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    fill.inputs["Strength"].default_value = FILL
    backdrop.inputs["Color"].default_value = (*BACKGROUND, 1.0)
    mix, path = nodes.new("ShaderNodeMixShader"), nodes.new("ShaderNodeLightPath")
    out = nodes.new("ShaderNodeOutputWorld")
    links.new(path.outputs["Is Camera Ray"], mix.inputs["Fac"])
    links.new(fill.outputs["Background"], mix.inputs[1])
    links.new(backdrop.outputs["Background"], mix.inputs[2])
    links.new(mix.outputs["Shader"], out.inputs["Surface"])


def _key_light(direction, up):
    """A sun from the upper left of the camera (the one "Demo key" object); returns it."""
    scene = bpy.context.scene
    data = bpy.data.lights.get("Demo key") or bpy.data.lights.new("Demo key", 'SUN')
    data.energy = KEY
    key = bpy.data.objects.get("Demo key") or bpy.data.objects.new("Demo key", data)
    if key.name not in scene.collection.objects:
        scene.collection.objects.link(key)
    direction, up = Vector(direction), Vector(up)
    towards = (direction + 0.6 * up + 0.5 * up.cross(direction)).normalized()
    key.rotation_euler = towards.to_track_quat('Z', 'Y').to_euler()
    return key


def _depth_material(product):
    """A copy of the add-on's depth material with its ramp stops at DEPTH_STOPS.

    Most of M lies near S (depth < 0.3): the stops spread those depths over the whole ramp.
    """
    mat = product.copy()
    mat.name = "Demo depth"
    ramp = next(n for n in mat.node_tree.nodes if n.type == 'VALTORGB').color_ramp
    for element, position in zip(sorted(ramp.elements, key=lambda e: e.position), DEPTH_STOPS):
        element.position = position
    return mat


def _render_settings():
    """The demo's own Cycles settings on top of ``render.render_still``'s."""
    scene = bpy.context.scene
    scene.cycles.use_denoising = True
    scene.cycles.transparent_max_bounces = 16
    scene.cycles.max_bounces = 4              # diffuse scenes: more bounces only cost time
    scene.render.image_settings.color_mode = 'RGB'
    scene.render.image_settings.compression = 100
    scene.view_settings.view_transform = 'Standard'


def _load_rgb(path):
    """The pixels (h, w, 3) of a render, its near-white backdrop made exactly white.

    The denoiser leaves a faint speckle (values down to ~0.97) on the white backdrop, which
    costs the PNG compression dearly; the objects are never that light.
    """
    im = bpy.data.images.load(path)
    w, h = im.size
    px = np.empty(w * h * 4, dtype=np.float32)
    im.pixels.foreach_get(px)
    bpy.data.images.remove(im)
    rgb = px.reshape(h, w, 4)[..., :3].copy()
    rgb[np.all(rgb >= BACKDROP_SNAP, axis=2)] = BACKGROUND
    return rgb


def _save_rgb(rgb, path):
    h, w, _ = rgb.shape
    im = bpy.data.images.new("Demo picture", w, h, alpha=False)
    im.pixels.foreach_set(np.concatenate([rgb, np.ones((h, w, 1))], axis=2).astype(np.float32)
                          .ravel())
    im.filepath_raw, im.file_format = path, 'PNG'
    im.save()
    bpy.data.images.remove(im)
    return path


def render_views(core, addon, objects, septal_S, septal_T, out, samples, resolution):
    """Render the three views and their composite into folder ``out``; return their paths.

    ``addon``: the extension's ``cardiomap_addon`` package (its bridge and renderer).
    """
    bridge = addon.blender.bridge
    scene = bpy.context.scene
    S, M, T = objects["S"], objects["M"], objects["T"]
    ref, flat, moved = objects["reference"], objects["flat"], objects["transferred"]
    for ob in (ref, flat):     # one picture with the unit cylinder: all at the reference origin
        ob.location = (0.0, 0.0, 0.0)
    depth_mat = _depth_material(ref.data.materials[0])
    # M coloured by its own depth: the reference result holds it, vertex for vertex
    bridge.write_point_attribute(M.data, "cardiomap_depth",
                                 bridge.read_point_attribute(ref.data, "cardiomap_depth"))
    for ob in (M, ref, moved):
        _set_material(ob, depth_mat)
    skin = _material("Demo surface", SURFACE_RGBA)
    for ob in (S, T):
        _set_material(ob, skin)
    for ob in (S, T, M, ref, moved, flat):
        _shade_smooth(ob)
    _set_material(flat, _material("Demo flat disk", DISK_RGBA))
    size = scene.cardiomap.reference_size / bridge.mm_per_unit(scene)
    bpy.ops.mesh.primitive_cylinder_add(vertices=32, radius=size, depth=size,
                                        end_fill_type='NOTHING', location=(0, 0, size / 2))
    cylinder = bpy.context.active_object
    cylinder.name = "Demo unit cylinder"
    _set_material(cylinder, _material("Demo cylinder", CYLINDER_RGBA))
    cage = cylinder.modifiers.new("Demo cage", 'WIREFRAME')
    cage.thickness = CAGE / bridge.mm_per_unit(scene)

    _world()
    _render_settings()
    aspect = resolution[0] / resolution[1]
    VS, FS = bridge.mesh_to_arrays(S, scene)
    VT, FT = bridge.mesh_to_arrays(T, scene)
    views = {"source": ([S, M], _heart_view(core, VS, FS, septal_S)),
             "reference": ([ref, flat, cylinder], ((0.55, -1.0, 0.75), (0.0, 0.0, 1.0))),
             "target": ([T, moved], _heart_view(core, VT, FT, septal_T))}
    files = {}
    for name, (shown, (direction, up)) in views.items():
        points = np.vstack([bridge.mesh_to_arrays(ob, scene, faces=False) for ob in shown])
        cam = _camera(f"Demo camera {name}", points / bridge.mm_per_unit(scene), direction, up,
                      aspect)
        key = _key_light(direction, up)
        files[f"{name}_png"] = addon.blender.render.render_still(
            [*shown, key], cam, os.path.join(out, f"{name}.png"), samples, resolution)
    pictures = [_load_rgb(files[f"{v}_png"]) for v in views]
    for view, rgb in zip(views, pictures):
        _save_rgb(rgb, files[f"{view}_png"])
    files["composite_png"] = _save_rgb(np.concatenate(pictures, axis=1),
                                       os.path.join(out, "demo.png"))
    return files
