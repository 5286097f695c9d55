import os

import pytest

from baltazar_drake import executor
from baltazar_drake.executor import parallel_map, shared_processes, worker_cached, worker_state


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


def pid_offset(x):
    return os.getpid(), x + worker_state()["offset"]


def test_shared_processes_run_every_map_on_one_pool_with_its_own_initializer():
    """Two maps in a block run on the same two processes, each with its initializer; a map
    on another number of workers gets a pool of its own; the block's end shuts its pool."""
    with shared_processes(2):
        first = parallel_map(pid_offset, range(6), workers=2, initializer=set_offset,
                             initargs=(10,), progress=False)
        pool = executor._shared_pool["pool"]
        second = parallel_map(pid_offset, range(6), workers=2, initializer=set_offset,
                              initargs=(100,), progress=False)
        assert executor._shared_pool["pool"] is pool
        other = parallel_map(pid_offset, range(4), workers=3, initializer=set_offset,
                             initargs=(0,), progress=False)
    assert [r for _, r in first] == [10 + x for x in range(6)]
    assert [r for _, r in second] == [100 + x for x in range(6)]
    assert [r for _, r in other] == list(range(4))
    pids = {p for p, _ in first + second}
    assert len(pids) <= 2 and os.getpid() not in pids
    assert not pids & {p for p, _ in other}
    assert executor._shared_pool == {}
    with pytest.raises(RuntimeError, match="shutdown"):
        pool.submit(square, 1)


def fail_on_three(x):
    if x == 3:
        raise ValueError("three")
    return x


def test_a_failed_job_in_a_shared_pool_fails_its_map_and_not_the_next():
    with shared_processes(2):
        with pytest.raises(ValueError, match="three"):
            parallel_map(fail_on_three, range(6), workers=2, progress=False)
        assert parallel_map(square, range(5), workers=2, progress=False) == [0, 1, 4, 9, 16]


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


@pytest.mark.slow
def test_a_tls_scheduler_is_reached_with_dasks_tls_settings_and_refused_without(tmp_path):
    import subprocess

    import dask
    from distributed import LocalCluster
    from distributed.security import Security

    from baltazar_drake.errors import BaltazarError
    from baltazar_drake.executor import check_scheduler
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout",
                    str(key), "-out", str(cert), "-days", "1", "-subj", "/CN=localhost"],
                   check=True, capture_output=True)
    pem = {f"tls_{who}_{what}": str(path) for who in ("scheduler", "worker", "client")
           for what, path in (("cert", cert), ("key", key))}
    security = Security(tls_ca_file=str(cert), require_encryption=True, **pem)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tls://",
                      host="127.0.0.1", security=security, dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tls://")
        settings = {"distributed.comm.tls.ca-file": str(cert),
                    "distributed.comm.tls.client.cert": str(cert),
                    "distributed.comm.tls.client.key": str(key)}
        with dask.config.set(settings):
            check_scheduler(address)
            assert parallel_map(square, [1, 2, 3], scheduler=address, progress=False) == [1, 4, 9]
        with pytest.raises(BaltazarError, match="cannot connect to a Dask scheduler"):
            check_scheduler(address)
