"""The Dask backend's local cluster: where the warm-up lands, what it listens on.

(The study's results on every backend, byte for byte, are checked in ``test_study.py``.)
"""

from __future__ import annotations

import operator
import socket
import warnings

from hystctl.engine.backends import Dask, Serial, TaskFailed


def test_a_local_cluster_warms_the_tasks_copy_and_keeps_off_port_8787():
    """The warm-up runs on each worker's copy of the shared data, the one its tasks get (it
    marks the dict; every task reads the mark), the results come back as the serial backend
    gives them, and a second cluster on the machine (port 8787 taken) starts without a
    warning, serving its HTTP routes on the loopback only."""
    shared = {"plant": [1.0, 2.0]}
    warm = operator.methodcaller("setdefault", "warmed", "on the worker's copy")
    tasks = ["warmed", "plant", "warmed"]
    taken = socket.socket()
    try:
        try:
            taken.bind(("127.0.0.1", 8787))
            taken.listen()
        except OSError:  # another cluster of this machine holds it: taken all the same
            pass
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            with Dask("local:1", timeout=60) as dask:
                got = dict(dask.run(operator.getitem, shared, tasks, warm=warm))
                http = dask.cluster.scheduler.http_server.address
    finally:
        taken.close()
    assert not any(isinstance(r, TaskFailed) for r in got.values()), got
    assert "warmed" not in shared  # warmed there, not here
    assert got == dict(Serial().run(operator.getitem, dict(shared), tasks, warm=warm))
    assert got[0] == got[2] == "on the worker's copy" and got[1] == [1.0, 2.0]
    assert not [w for w in seen if "already in use" in str(w.message)]
    assert http == "127.0.0.1"
