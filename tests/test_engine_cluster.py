"""engine.cluster's answers without a cluster to start: in-process by default, a given
scheduler passed through, and a bad worker count refused (no Dask process is started)."""

import pytest
from gm_tuner.robust.engine import EngineError, cluster


def test_neither_workers_nor_a_scheduler_is_in_process():
    with cluster() as scheduler:
        assert scheduler is None
    with cluster(workers=0) as scheduler:
        assert scheduler is None


def test_a_given_scheduler_is_used_as_it_is():
    with cluster(workers=3, scheduler='tcp://127.0.0.1:9') as scheduler:
        assert scheduler == 'tcp://127.0.0.1:9'


@pytest.mark.parametrize('workers', [-1, 1.5, True])
def test_a_bad_worker_count_is_refused(workers):
    with pytest.raises(EngineError, match='workers must be a positive integer'):
        with cluster(workers=workers):
            pass
