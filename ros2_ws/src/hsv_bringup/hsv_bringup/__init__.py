"""hsv_bringup."""
