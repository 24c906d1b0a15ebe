"""gm_tuner."""
