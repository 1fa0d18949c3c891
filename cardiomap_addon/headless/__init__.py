"""Blender without its window: the headless pipeline and its command line."""
