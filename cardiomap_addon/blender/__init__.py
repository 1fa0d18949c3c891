"""Blender data <-> numpy arrays in mm: units, settings, selection, landmarks, results, messages, renders."""
