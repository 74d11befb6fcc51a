"""The Beetle's longitudinal dynamics: plausible figures, and a consistent inverse."""

import numpy as np
import pytest

from sumo_net import Dynamics, VehicleParams
from sumo_net.dynamics import G


@pytest.fixture(scope="module")
def car() -> Dynamics:
    return Dynamics()


def integrate(car: Dynamics, pedal: float, v0: float, until, dt: float = 0.01, t_max: float = 300):
    """Euler-integrate speed under a constant pedal until `until(v)`; returns (time s, speed m/s)."""
    t, v = 0.0, v0
    while not until(v) and t < t_max:
        v = max(0.0, v + car.acceleration(pedal, v) * dt)
        t += dt
    return t, v


def test_top_speed_is_the_governed_150_kmh(car):
    _, v = integrate(car, 1.0, 30.0, until=lambda v: False, t_max=200)
    assert v * 3.6 == pytest.approx(150.0, abs=3.0)


def test_zero_to_hundred_is_plausible_for_an_electric_beetle(car):
    t, _ = integrate(car, 1.0, 0.0, until=lambda v: v >= 100 / 3.6)
    assert 8.0 < t < 16.0


def test_full_brake_is_the_tyre_limit(car):
    for v in (5.0, 16.7, 30.0):
        assert 9.0 <= car.max_braking(v) <= 10.5
    assert car.max_braking(16.7) == pytest.approx(G + car.resistance(16.7) / car.params.mass)


def test_coasting_slows_the_car(car):
    speeds = np.linspace(1.0, 40.0, 20)
    assert np.all(car.acceleration(np.zeros_like(speeds), speeds) < 0.0)


def test_inverse_recovers_the_pedal_where_not_saturated(car):
    rng = np.random.default_rng(0)
    pedal = rng.uniform(-1, 1, 1000)
    v = rng.uniform(0.0, 40.0, 1000)
    back = car.pedal(car.acceleration(pedal, v), v)
    np.testing.assert_allclose(back, pedal, atol=1e-9)


def test_inverse_clips_impossible_demands(car):
    assert car.pedal(-30.0, 10.0) == -1.0
    assert car.pedal(+30.0, 10.0) == 1.0


def test_floats_and_arrays_agree(car):
    pedal = np.array([-1.0, -0.3, 0.0, 0.4, 1.0])
    v = np.array([0.0, 5.0, 12.0, 20.0, 41.0])
    array = car.acceleration(pedal, v)
    scalar = [car.acceleration(float(p), float(s)) for p, s in zip(pedal, v, strict=True)]
    assert isinstance(scalar[0], float)
    np.testing.assert_allclose(array, scalar)
    np.testing.assert_allclose(
        car.pedal(array, v), [car.pedal(a, s) for a, s in zip(array, v, strict=True)]
    )


def test_parameters_must_be_positive():
    with pytest.raises(ValueError, match="mass"):
        VehicleParams(mass=-1.0)
