"""run_tasks: order, errors and dead workers on the local backend; the Ray backend equals the local one."""
import contextlib
import os
import signal
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from smc_gym.config_io import ConfigError
from smc_gym.parallel import WorkerDied, run_tasks


@contextlib.contextmanager
def deadline(seconds: int):
    """Fail (instead of hanging the suite) if the block takes longer than ``seconds``."""
    def alarm(signum, frame):
        raise TimeoutError(f"still running after {seconds} s: hung")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


def square_slowly(x):
    time.sleep(0.02 * (x % 3))  # finish out of order
    return x * x


def fail_on_3(x):
    if x == 3:
        raise ValueError(f"item {x} is bad")
    return x


def die_on_2(job):
    x, pid_dir = job
    Path(pid_dir, str(os.getpid())).touch()
    if x == 2:
        time.sleep(0.2)
        os.kill(os.getpid(), signal.SIGKILL)
    if x == 5:
        os._exit(3)
    time.sleep(0.1 if x < 2 else 30)  # the others are still computing when item 2 dies
    return x


def episode(k3):
    """A short closed loop of the paper's controller at gain k3: the bytes of its torques and observations."""
    from smc_gym import make_policy

    env = gym.make("TwoLinkTracking-v0")
    policy = make_policy("proposed", env, k3=k3)
    obs, _ = env.reset(seed=0)
    out = []
    for _ in range(50):
        action, _ = policy.predict(obs, deterministic=True)
        obs, *_ = env.step(action)
        out.append(np.concatenate([np.ravel(action), np.ravel(obs)]))
    return np.array(out).tobytes()


@pytest.mark.parametrize("jobs", [1, 2, 3])
def test_results_in_item_order(jobs):
    calls = []
    with deadline(30):
        got = run_tasks(square_slowly, range(7), jobs=jobs, progress=lambda done, total: calls.append((done, total)))
    assert got == [x * x for x in range(7)]
    assert calls == [(i, 7) for i in range(1, 8)]
    assert run_tasks(square_slowly, [], jobs=jobs) == []


def test_an_exception_in_a_worker_is_reraised_with_its_traceback():
    with deadline(30), pytest.raises(ValueError, match="item 3 is bad") as info:
        run_tasks(fail_on_3, range(6), jobs=2)
    assert "fail_on_3" in str(info.value.__cause__)  # the worker's traceback


def test_sigkilled_worker_is_an_error_within_seconds_and_the_others_stop(tmp_path):
    t0 = time.monotonic()
    with deadline(20), pytest.raises(WorkerDied, match=r"worker running item-2 died \(signal 9, SIGKILL"):
        run_tasks(die_on_2, [(x, str(tmp_path)) for x in range(6)], jobs=2, describe=lambda j: f"item-{j[0]}")
    assert time.monotonic() - t0 < 10  # an item sleeps 30 s: the failure did not wait for it
    pids = [int(p.name) for p in tmp_path.iterdir()]
    assert len(pids) == 2 and not any(alive(p) for p in pids)


def test_worker_exiting_is_an_error(tmp_path):
    with deadline(20), pytest.raises(WorkerDied, match=r"running \(5, .*died \(exit status 3\)"):
        run_tasks(die_on_2, [(x, str(tmp_path)) for x in (0, 5, 1)], jobs=2)


def test_progress_bar_goes_to_stderr(capsys):
    run_tasks(square_slowly, range(3), jobs=1, progress=True)
    captured = capsys.readouterr()
    assert captured.out == "" and "runs: " in captured.err


@pytest.mark.parametrize("kw, match", [
    (dict(backend="dask"), "--backend dask: unknown; allowed: local, ray"),
    (dict(jobs=0), "--jobs 0: must be an integer >= 1"),
    (dict(address="ray://x:1"), "--address is only used with --backend ray"),
])
def test_bad_arguments(kw, match):
    with pytest.raises(ConfigError, match=match):
        run_tasks(square_slowly, [1], **kw)


def test_ray_missing_is_one_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(ConfigError, match=r'pip install "smc-gym\[ray\]"'):
        run_tasks(square_slowly, [1], backend="ray")


# --- Ray, on a local instance ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray")
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the tests folder is no package for the workers
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="WARNING")
    yield ray
    ray.shutdown()


@pytest.mark.slow
def test_ray_equals_local(ray_local):
    with deadline(120):
        local = run_tasks(episode, [5.0, 10.0, 20.0], jobs=2)
        on_ray = run_tasks(episode, [5.0, 10.0, 20.0], jobs=2, backend="ray")
        assert on_ray == local and local[0] != local[1]
        assert run_tasks(square_slowly, range(7), backend="ray") == [x * x for x in range(7)]
    assert ray_local.is_initialized()  # a caller's instance is reused, not shut down


def test_ray_task_exception_and_dead_worker(ray_local, tmp_path):
    with deadline(120):
        with pytest.raises(ValueError, match="item 3 is bad"):
            run_tasks(fail_on_3, range(5), backend="ray")
        with pytest.raises(WorkerDied, match="Ray worker running item-2 died"):
            run_tasks(die_on_2, [(x, str(tmp_path)) for x in range(3)], backend="ray", describe=lambda j: f"item-{j[0]}")


def test_backend_arguments_and_a_local_session():
    import argparse

    from smc_gym.parallel import add_backend_arguments, session

    parser = argparse.ArgumentParser()
    add_backend_arguments(parser)
    assert vars(parser.parse_args([])) == {"backend": "local", "address": None}
    assert vars(parser.parse_args(["--backend", "ray", "--address", "auto"])) == {"backend": "ray", "address": "auto"}
    with session("local", jobs=2):
        assert run_tasks(square_slowly, range(4), jobs=2) == [0, 1, 4, 9]
    with pytest.raises(ConfigError, match="--backend spark: unknown"), session("spark"):
        pass
