"""What the user sees and stores: properties, panels, the landmark overlay, preferences."""
