"""The Blender side of the bridge: bpy data <-> numpy arrays in mm, selection, landmarks, results."""
