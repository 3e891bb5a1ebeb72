"""chainopt.parallel: task grids, and studies that give identical results on every executor
(serial, threads, a spawn process pool, a Dask LocalCluster).  Small studies (2 cycles)."""

import math
import pickle
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
import multiprocessing

import numpy as np
import pytest

import chainopt
from chainopt import parallel


def small_tasks():
    return parallel.grid(cadence_rpm=[60.0, 90.0],
                         ring=[chainopt.Chainring.circular(), chainopt.paper_optimum(90)],
                         cycles=2)


def powers(results):
    return [r["mean_crank_power"] for r in results]


@pytest.fixture(scope="module")
def serial_results():
    return parallel.map_study(parallel.simulate_task, small_tasks(), executor="serial")


def test_grid_is_the_product_in_order_with_constants():
    g = parallel.grid(a=[1, 2], b=("x", "y", "z"), c=7, s="abc")
    assert len(g) == 6
    assert g[0] == {"a": 1, "b": "x", "c": 7, "s": "abc"}
    assert [(t["a"], t["b"]) for t in g] == [(1, "x"), (1, "y"), (1, "z"), (2, "x"), (2, "y"),
                                             (2, "z")]
    g = parallel.grid(seed=np.arange(3), cadence_rpm=range(60, 61))
    assert [t["seed"] for t in g] == [0, 1, 2] and type(g[0]["seed"]) is int
    assert parallel.grid(a=[]) == []
    assert parallel.grid() == [{}]
    with pytest.raises(ValueError, match="1-D"):
        parallel.grid(a=np.zeros((2, 2)))


def test_rider_pickles_and_simulates_the_same():
    rider = chainopt.Rider.default().with_(tau_act=0.015)
    rider.core
    r2 = pickle.loads(pickle.dumps(rider))
    assert "_core_model" not in r2.__dict__ and r2 == rider
    ring = chainopt.paper_optimum(90)
    p1 = chainopt.simulate(rider, ring, cycles=2, record=False).mean_crank_power
    p2 = chainopt.simulate(r2, pickle.loads(pickle.dumps(ring)), cycles=2,
                           record=False).mean_crank_power
    assert p1 == p2


def test_simulate_task_matches_simulate_and_applies_rider_changes():
    ring = chainopt.paper_optimum(90)
    rider = chainopt.Rider.default()
    got = parallel.simulate_task({"ring": ring, "cadence_rpm": 90.0, "cycles": 2})
    ref = chainopt.simulate(rider, ring, cadence_rpm=90.0, cycles=2, record=False)
    assert got["mean_crank_power"] == ref.mean_crank_power and got["error"] is None
    assert got["leg_mean_power"] == list(ref.leg_mean_power)
    slow = parallel.simulate_task({"ring": ring, "cycles": 2, "tau_factor": 2.0})
    ref2 = chainopt.simulate(rider.with_(tau_act=0.02, tau_deact=0.04), ring, cycles=2,
                             record=False)
    assert slow["mean_crank_power"] == ref2.mean_crank_power
    same = parallel.simulate_task({"ring": ring, "cycles": 2, "tau_act": 0.02,
                                   "tau_deact": 0.04})
    assert same["mean_crank_power"] == ref2.mean_crank_power
    assert parallel.task_rider({"tau_factor": 1.5, "tau_act": 0.02}).tau_act == pytest.approx(0.03)


def test_unknown_task_keys_and_bad_values_raise():
    with pytest.raises(ValueError, match="unknown task keys.*cadense"):
        parallel.simulate_task({"cadense_rpm": 90})
    with pytest.raises(ValueError, match="tau_factor"):
        parallel.simulate_task({"tau_factor": 0.0})
    with pytest.raises(TypeError, match="dict"):
        parallel.simulate_task([("cadence_rpm", 90)])
    with pytest.raises(ValueError, match="executor"):
        parallel.map_study(parallel.simulate_task, [{}], executor="cluster")
    with pytest.raises(TypeError, match="submit"):
        parallel.map_study(parallel.simulate_task, [{}], executor=object())


def _fails_on_two(task):
    if task["i"] == 2:
        raise ValueError("bad point")
    return task["i"]


@pytest.mark.parametrize("executor", ["serial", "threads"])
def test_a_failing_task_names_its_index(executor):
    with pytest.raises(parallel.StudyError, match="task 2 failed: ValueError: bad point") as ei:
        parallel.map_study(_fails_on_two, parallel.grid(i=range(4)), executor=executor)
    assert ei.value.index == 2 and isinstance(ei.value.__cause__, ValueError)


def test_threads_and_processes_give_the_serial_results(serial_results):
    tasks = small_tasks()
    assert all(r["error"] is None and math.isfinite(r["mean_crank_power"])
               for r in serial_results)
    seen = []
    with ThreadPoolExecutor(max_workers=2) as ex:
        thr = parallel.map_study(parallel.simulate_task, tasks, executor=ex,
                                 progress=lambda d, n: seen.append((d, n)))
    assert thr == serial_results
    assert seen[-1] == (len(tasks), len(tasks)) and len(seen) == len(tasks)
    with ProcessPoolExecutor(max_workers=2,
                             mp_context=multiprocessing.get_context("spawn")) as ex:
        proc = parallel.map_study(parallel.simulate_task, tasks, executor=ex)
    assert proc == serial_results
    # the default executor (a local spawn pool owned by the call)
    assert parallel.map_study(parallel.simulate_task, tasks[:2]) == serial_results[:2]


def test_run_study_merges_tasks_and_results(serial_results):
    tasks = small_tasks()
    rows = parallel.run_study(tasks, executor="threads")
    assert [r["mean_crank_power"] for r in rows] == powers(serial_results)
    assert rows[3]["cadence_rpm"] == 90.0 and rows[3]["ring"] == tasks[3]["ring"]
    rows = parallel.run_study(parallel.grid(i=[0, 1]), _fails_on_two, executor="serial")
    assert rows == [{"i": 0, "result": 0}, {"i": 1, "result": 1}]


def test_optimal_ring_task_is_executor_independent():
    tasks = parallel.grid(seed=[0, 1], cadence_rpm=90.0, method="LN_BOBYQA", max_evals=6,
                          cycles=2)
    ser = parallel.map_study(parallel.optimal_ring_task, tasks, executor="serial")
    thr = parallel.map_study(parallel.optimal_ring_task, tasks, executor="threads")
    assert thr == ser
    r = ser[0]
    assert math.isfinite(r["optimal_W"]) and math.isfinite(r["circular_W"])
    assert len(r["x_free"]) == 45 and len(r["x_circular"]) == 40 and r["nfev"] > 0


def test_dask_local_cluster_gives_the_serial_results(serial_results):
    distributed = pytest.importorskip(
        "distributed", reason="dask.distributed is not installed (pip install "
        "'dask[distributed]'; it is in chainopt's [test] extra)")
    tasks = small_tasks()
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        got = parallel.map_study(parallel.simulate_task, tasks, executor=client.get_executor())
        info = client.scheduler_info()
    assert len(info["workers"]) == 2
    assert got == serial_results


def test_reproduce_in_worker_processes_gives_the_serial_numbers(tmp_path):
    """chainopt.reproduce(workers=2) runs each study in its own process and reads it back from
    its checkpoint: Table 1 and the sensitivity are those of the serial run, bit for bit (one
    machine, two runs)."""
    from chainopt.report import reproduce

    kw = dict(cadences=(90.0,), max_evals=3, seeds=1, sensitivity=(1.5,), cycles=1, threads=1,
              progress=False)
    a = reproduce(out=str(tmp_path / "serial"), workers=1, **kw)
    b = reproduce(out=str(tmp_path / "workers"), workers=2, **kw)
    for key in ("circular", "free", "ellipse"):
        assert a["cadences"]["90.0"][key]["mean_crank_power_W"] == \
            b["cadences"]["90.0"][key]["mean_crank_power_W"]
    assert a["sensitivity_90rpm"] == b["sensitivity_90rpm"]
    assert (tmp_path / "workers" / "checkpoints" / "tau1.5-90rpm-seed0.json").exists()


_PARENT = r"""
import os, sys, time
from chainopt import parallel

if __name__ == "__main__":
    with parallel.process_pool(1) as ex:
        print(ex.submit(os.getpid).result(), flush=True)
        ex.submit(time.sleep, 600)
        time.sleep(600)
"""


def _running(pid: int) -> bool:
    """Whether process ``pid`` runs (an exited one not yet reaped, a zombie, does not)."""
    import os

    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_pool_workers_end_with_their_parent(tmp_path):
    """A process pool's workers (process_pool: the CLI's, map_study's, reproduce's) end once
    the process that made them is killed by a signal it cannot catch, instead of running on
    with their task."""
    import os
    import signal
    import subprocess
    import sys
    import time

    script = tmp_path / "parent.py"
    script.write_text(_PARENT)
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        worker = int(proc.stdout.readline())
        os.kill(worker, 0)  # running
        proc.kill()
        proc.wait(10)
        deadline = time.monotonic() + 20 * parallel.PARENT_POLL_S + 10
        while time.monotonic() < deadline and _running(worker):
            time.sleep(0.2)
        if not _running(worker):
            return
        os.kill(worker, signal.SIGKILL)
        pytest.fail("the pool's worker outlived its parent")
    finally:
        if proc.poll() is None:
            proc.kill()
