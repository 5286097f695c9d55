import pytest

from baltazar_drake.executor import parallel_map, worker_cached, worker_state


def square(x):
    return x * x


def set_offset(offset):
    worker_state()["offset"] = offset


def add_offset(x):
    return x + worker_state()["offset"]


def test_processes_give_the_serial_results_in_item_order():
    seen = []
    out = parallel_map(square, range(20), workers=2, on_result=lambda k, r: seen.append(k),
                       progress=False)
    assert out == [x * x for x in range(20)] == parallel_map(square, range(20), progress=False)
    assert sorted(seen) == list(range(20))


def test_initializer_prepares_each_worker():
    assert parallel_map(add_offset, [1, 2, 3], workers=2, initializer=set_offset,
                        initargs=(10,), progress=False) == [11, 12, 13]


def test_dask_local_cluster_runs_the_same_map():
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        seen = []
        out = parallel_map(add_offset, range(8), scheduler=client, initializer=set_offset,
                           initargs=(100,), on_result=lambda k, r: seen.append(k),
                           progress=False)
        assert out == [100 + x for x in range(8)] and sorted(seen) == list(range(8))
        out = parallel_map(square, range(5), scheduler=cluster.scheduler_address,
                           progress=False)
        assert out == [0, 1, 4, 9, 16]


def test_worker_cached_builds_once_per_key_and_named_variant():
    built = []

    def build(tag):
        return lambda: built.append(tag) or tag

    assert worker_cached("test.cached", "a", build("a")) == "a"
    assert worker_cached("test.cached", "a", build("again")) == "a"        # reused
    assert worker_cached("test.cached", "b", build("b")) == "b"            # another key
    assert worker_cached("test.cached", "b", build("viewer"), variant=1) == "viewer"
    assert worker_cached("test.cached", "b", build("plain")) == "viewer"   # any variant serves
    assert worker_cached("test.cached", "b", build("other"), variant=2) == "other"
    assert built == ["a", "b", "viewer", "other"]
