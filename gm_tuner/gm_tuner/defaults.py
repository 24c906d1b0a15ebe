"""The defaults of the analyses that ``hsv robust`` and ``hsv schedule`` show in their help.

Constants only, importing nothing: the command line builds its parsers (every ``hsv --help``)
from this module without loading the numerics, which import SciPy; the numerics take their
defaults from here (:mod:`gm_tuner.robust.certificate`, :mod:`gm_tuner.robust.montecarlo`,
:mod:`gm_tuner.robust.engine`), so that each is defined once.
"""

# Search and scan range of a multiplier's guarded interval (it must contain 1).
DEFAULT_RANGE = (0.05, 4.0)

# How the Monte Carlo samples a multiplier around 1.
DISTRIBUTIONS = ('uniform', 'normal')
# Requirement thresholds (SI) and why: the 50 m / 30 m/s steps of the paper's scenario.
DEFAULT_THRESHOLDS = {
    'settling_s': 60.0,  # s, 2 % band, within the 100 s run with margin
    'overshoot_pct': 35.0,  # %, of the step
    'final_error_h': 5.0,  # m, 10 % of the 50 m step
    'final_error_V': 1.0,  # m/s, about 3 % of the 30 m/s step
    'limit_s': 10.0,  # s with any actuator limit clipping the command (10 % of the run)
}
# A maneuver (a scenario with ramps) fails when it diverges or leaves the envelope, or when
# the largest error of a followed loop to the reference it follows exceeds (SI):
MANEUVER_THRESHOLDS = {
    # m: a tenth of the envelope grid's 1 km altitude step (the schedule's cells are 1 km
    # and more): the vehicle stays on the path whose trims the schedule was designed at;
    # the air density changes by 1.4 % (scale height ~7 km).
    'max_error_h': 100.0,
    # m/s: 0.4 of the envelope grid's 250 m/s speed step, about 2 % of the speed (the
    # dynamic pressure within 4 %).
    'max_error_V': 100.0,
}

# Samples per Monte Carlo task. The batch simulator integrates a batch's samples in lockstep,
# so a sample finishes when its batch does: a stop keeps every finished batch and loses the
# ones running. Its cost is mostly per time step, not per sample (measured: 7 s of CPU for
# 50 or for 100 samples), so wide batches are what makes it fast.
DEFAULT_BATCH = 500

# No refinement round by default: a round bisects every failing cell in V and h, and each new
# breakpoint adds a whole row or column of syntheses to the tensor grid; the shipped schedule
# (docs/scheduling.md) is what the defaults make (gm_tuner.scheduling).
DEFAULT_ROUNDS = 0
# After the tensor grid, rounds of local refinement (gm_tuner.mesh_refinement) where the
# interpolated gains leave their nodes' regions at a sample point of a cell or triangle; the
# rounds stop when no sample fails, after DEFAULT_MESH_ROUNDS, or once DEFAULT_MESH_NODES mesh
# nodes are placed (the shipped schedule is what these defaults make). Four rounds hold the
# check four times finer than the grid above 99 % inside (docs/scheduling.md); a fifth adds
# more than half as many nodes again for less than half a percent of it.
DEFAULT_MESH_ROUNDS = 4
DEFAULT_MESH_NODES = 800
MESH_DESIGNS = ('full', 'ends', 'between')  # how a new mesh node is designed (refine_locally)
DEFAULT_MESH_DESIGN = 'between'
