"""hsv_controller."""
