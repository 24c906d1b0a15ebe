"""hsv_sim."""
