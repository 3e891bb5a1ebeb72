"""Progress bars (tqdm) of optimize and parallel studies, a caller's progress callable, and
optimize(stop=Event)."""

import threading

import pytest

import chainopt
from chainopt import parallel


@pytest.fixture(scope="module")
def rider():
    return chainopt.Rider.default()


def test_bar_on_request_and_quiet_off_a_terminal(rider, capsys):
    chainopt.optimize(rider, 90, ring="circular", method="sa", max_evals=8, progress=True)
    err = capsys.readouterr().err
    assert "sa 90 rpm" in err and "8/8" in err and "best" in err and "eval" in err
    # progress=None: pytest's stderr is no terminal and no kernel runs here, so no bar
    chainopt.optimize(rider, 90, ring="circular", method="sa", max_evals=8)
    assert capsys.readouterr().err == ""


def test_progress_callable_sees_every_evaluation(rider, capsys):
    seen = []
    res = chainopt.optimize(rider, 90, ring="circular", method="LN_BOBYQA", max_evals=7,
                            progress=lambda n, total, best: seen.append((n, total, best)))
    assert [s[0] for s in seen] == list(range(1, 8)) and {s[1] for s in seen} == {7}
    best = [s[2] for s in seen]
    assert best == sorted(best) and best[-1] == res.objective_power
    assert capsys.readouterr().err == ""  # a callable replaces the bar


def test_stop_event_ends_the_run_with_the_best_point(rider):
    stop = threading.Event()

    def progress(n, total, best):
        if n == 4:
            stop.set()

    res = chainopt.optimize(rider, 90, ring=chainopt.Chainring.circular(),
                            method="LN_BOBYQA", max_evals=200, progress=progress, stop=stop)
    assert res.interrupted and res.nfev == 4
    with pytest.raises(TypeError, match="is_set"):
        chainopt.optimize(rider, 90, ring="circular", max_evals=2, stop=True)
    with pytest.raises(TypeError, match="progress"):
        chainopt.optimize(rider, 90, ring="circular", max_evals=2, progress="yes")


def test_stop_set_before_the_first_evaluation(rider):
    stop = threading.Event()
    stop.set()
    with pytest.raises(chainopt.OptimizationError, match="evaluated no point"):
        chainopt.optimize(rider, 90, ring="circular", method="LN_BOBYQA", max_evals=50,
                          stop=stop)


def test_stop_from_another_thread_in_annealing(rider):
    stop = threading.Event()
    out = {}

    def progress(n, total, best):
        if n >= 6:
            stop.set()

    def run():
        out["res"] = chainopt.optimize(rider, 90, ring="circular", method="sa",
                                       max_evals=400, progress=progress, stop=stop)

    t = threading.Thread(target=run)
    t.start()
    t.join(120)
    res = out["res"]
    # annealing evaluates its chains in batches: it stops at the end of the batch in flight
    assert res.interrupted and 6 <= res.nfev < 400


def test_study_bar(capsys):
    tasks = parallel.grid(cadence_rpm=[60, 90])
    parallel.map_study(parallel.simulate_task, tasks, executor="serial", progress=True)
    err = capsys.readouterr().err
    assert "study" in err and "2/2" in err and "task" in err
    parallel.map_study(parallel.simulate_task, tasks, executor="serial")
    assert capsys.readouterr().err == ""
