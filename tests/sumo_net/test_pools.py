"""The pool backends (`sumo_net.pools`): the Ray backend's episodes equal the local pool's for the
same cases, and a worker killed mid-episode fails only its case on either backend when the caller
asks (`on_lost`); without Ray, choosing it is one line and exit code 2."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest

from apprentice.cli.main import main
from sumo_net import Case, Dynamics, RolloutPool, StopSignEnv, run_episode
from sumo_net.errors import InputError
from sumo_net.pools import Backend, current_backend, make_pool, use_backend
from sumo_net.rollout import WorkerError
from tests.conftest import ROOT
from tests.helpers import StopController

CASES = [Case(initial_speed=float(v), seed=seed) for seed, v in enumerate([9, 12, 14, 16, 18, 19])]
KILLED_SEED = 2


class NoisyStop(StopController):
    """The stopping driver with Gaussian pedal noise from the case's generator: an episode that
    depends on its case's seed."""

    def __call__(self, obs: np.ndarray, rng: np.random.Generator) -> float:
        return super().__call__(obs, rng) + 0.1 * float(rng.normal())


def lost(item: Case, message: str) -> str:
    return f"lost: {message}"


def steps_or_die(env: StopSignEnv, case: Case) -> int:
    """A real episode's length, except that the case of `KILLED_SEED` kills its own worker."""
    if case.seed == KILLED_SEED:
        os.kill(os.getpid(), signal.SIGKILL)
    return len(run_episode(env, case, StopController(env.dynamics)))


def assert_one_lost(results: list, reference: list[int]) -> None:
    for case, result, expected in zip(CASES, results, reference, strict=True):
        if case.seed == KILLED_SEED:
            assert str(result).startswith("lost:") and "died" in result, result
        else:
            assert result == expected


@pytest.fixture(scope="module")
def local_steps() -> list[int]:
    """Every case's episode length (the killed case's too: its real length), run in this process:
    a pool gives the same (`tests/sumo_net/test_rollout.py`)."""
    with RolloutPool(0) as pool:
        return pool.map(_steps, CASES)


def _steps(env: StopSignEnv, case: Case) -> int:
    return len(run_episode(env, case, StopController(env.dynamics)))


@pytest.mark.slow  # a killed worker, in make test: tests/apprentice/test_evaluation.py, test_workers.py
def test_local_pool_fails_only_the_killed_case(local_steps):
    with RolloutPool(2) as pool:
        assert_one_lost(pool.map(steps_or_die, CASES, on_lost=lost), local_steps)
        assert pool.map(_steps, CASES[:2]) == local_steps[:2]  # the pool still works afterwards


def test_default_backend_is_the_local_pool():
    assert current_backend() == Backend()
    with make_pool(1) as pool:
        assert isinstance(pool, RolloutPool)


def test_bad_backends_are_input_errors():
    with pytest.raises(InputError, match="backend must be one of local, ray"):
        Backend("spark")
    with pytest.raises(InputError, match="ray backend only"):
        Backend("local", "auto")


def test_ray_absent_is_one_line_and_exit_2(monkeypatch, capsys, tmp_path):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a)
    )
    code = main(["train", "demos", "--backend", "ray", "--run", str(tmp_path / "run")])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "pip install 'apprentice-drive[cluster]'" in lines[0]
    assert not (tmp_path / "run").exists()


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    environment = {"env_vars": {"PYTHONPATH": str(ROOT)}}  # the actors import this test module
    ray.init(num_cpus=2, include_dashboard=False, logging_level="warning", runtime_env=environment)
    yield ray
    ray.shutdown()


@pytest.mark.slow
def test_ray_pool_equals_local_pool(local_ray):
    from sumo_net.ray_pool import RayPool

    policy = NoisyStop(Dynamics())
    with RolloutPool(2) as pool:
        local = pool.run(policy, CASES)
    with use_backend(Backend("ray")), make_pool(2) as pool:
        assert isinstance(pool, RayPool) and pool.workers == 2 and pool.step_length == 0.1
        remote = pool.run(policy, CASES)
    assert len({len(t) for t in local}) > 1  # the cases differ
    for a, b in zip(local, remote, strict=True):
        np.testing.assert_array_equal(a.states, b.states)
        np.testing.assert_array_equal(a.pedal, b.pedal)
        assert a.outcome == b.outcome and a.meta == b.meta


@pytest.mark.slow
def test_ray_pool_fails_only_the_killed_case(local_ray, local_steps):
    from sumo_net.ray_pool import RayPool

    with RayPool(2) as pool:
        assert_one_lost(pool.map(steps_or_die, CASES, on_lost=lost), local_steps)
        with pytest.raises(WorkerError, match="actor died"):
            pool.map(steps_or_die, CASES)
        assert pool.map(_steps, CASES[:3]) == local_steps[:3]
