"""The montecarlo profile of docker/compose.yaml for real (make test-container): a Dask
scheduler and two worker containers of the project's image, and the client container running
``hsv robust montecarlo --scheduler`` against them. Its summary equals the in-process run's
of the same samples here on the host."""

import json
import os

import pytest
from compose_project import ComposeProject
from gm_tuner.robust.engine import run_montecarlo
from gm_tuner.robust.montecarlo import SamplingSpec
from hsv_controller.gains import PAPER_GAINS
from test_container_run import host_dir, image_ids  # noqa: F401 - the fixture

pytestmark = pytest.mark.container

SAMPLES, BATCH = 6, 2
RUN_TIMEOUT = 900  # s: a bound for the whole run on a loaded machine, not a margin


def test_the_profile_runs_the_monte_carlo_on_two_worker_containers(image_ids, tmp_path):  # noqa: F811
    results = host_dir(tmp_path / 'results', image_ids, mode=0o777)
    project = ComposeProject(
        f'hsvcluster{os.getpid()}',
        {'HSV_RESULTS': results, 'HSV_MC_SAMPLES': SAMPLES, 'HSV_MC_BATCH': BATCH,
         'HSV_DASK_WORKERS': 2},
    )  # fmt: skip
    try:
        project.compose(
            'up', '--no-build', '--abort-on-container-exit', '--exit-code-from', 'montecarlo',
            'dask-scheduler', 'dask-worker', 'montecarlo',
            profiles=('montecarlo',), timeout=RUN_TIMEOUT,
        )  # fmt: skip
        _, workers, _ = project.compose(
            'ps', '--all', '--quiet', 'dask-worker', profiles=('montecarlo',)
        )
        assert len(workers.split()) == 2
    finally:
        project.down()
        assert project.leftovers() == {}, f'{project.name} left {project.leftovers()}'
    document = json.loads((results / 'montecarlo.json').read_text())
    assert document['engine'] == 'dask scheduler tcp://dask-scheduler:8786'
    assert document['finished_samples'] == SAMPLES and not document['partial']
    spec = SamplingSpec(('cl_scale', 'cd_scale'), samples=SAMPLES)
    local = run_montecarlo(spec, PAPER_GAINS, batch_size=BATCH).summary
    assert document['summary'] == json.loads(json.dumps(local))
    assert (results / 'montecarlo.parquet').is_file()
