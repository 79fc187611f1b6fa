"""The paper plant's written-out RK4 step is the textbook RK4 of its derivative, float for float.

:meth:`PaperPlant.step` is unrolled for speed; the reference here is the plain list form of RK4 over
:meth:`PaperPlant._deriv` (paper eq. 1), which is what the plant computed before. Every state entry
must be the identical float after many steps with every kind of disturbance (noise included), an
input that changes every step, and a tumbling attitude.
"""

from __future__ import annotations

import math
import random

from offboard.scenario import load_scenario
from sitl_mock.disturbances import Constant, Cosine, DisturbanceSet, Gust, Noise, Step
from sitl_mock.paper_plant import PaperPlant, rotor_speeds_rad_s


def _reference_step(plant: PaperPlant, u: tuple[float, float, float, float], h: float) -> None:
    w = rotor_speeds_rad_s(u, plant.p)
    omega = w[0] - w[1] + w[2] - w[3]
    plant.omega_rad_s = omega
    u1m = u[0] / plant.p.mass_kg
    tq = (u[1], u[2], u[3])
    plant.dist.begin_step()
    t, x = plant.t_s, plant.x
    k1 = plant._deriv(x, t, u1m, tq, omega)
    x2 = [xi + 0.5 * h * ki for xi, ki in zip(x, k1)]
    k2 = plant._deriv(x2, t + 0.5 * h, u1m, tq, omega)
    x3 = [xi + 0.5 * h * ki for xi, ki in zip(x, k2)]
    k3 = plant._deriv(x3, t + 0.5 * h, u1m, tq, omega)
    x4 = [xi + h * ki for xi, ki in zip(x, k3)]
    k4 = plant._deriv(x4, t + h, u1m, tq, omega)
    plant.x = [xi + h / 6.0 * (a + 2.0 * b + 2.0 * c + e) for xi, a, b, c, e in zip(x, k1, k2, k3, k4)]
    plant.t_s = t + h


def _disturbances() -> DisturbanceSet:
    return DisturbanceSet([
        Cosine("cosine", ["all"], 1.0, 0.5, 0.3),
        Constant("constant", ["z", "yaw"], -0.7),
        Step("step", ["x"], 2.0, 0.05),
        Gust("gust", ["roll", "pitch"], 3.0, 0.02, 0.1),
        Noise("noise", ["y", "roll"], 0.4, 7),
    ])


def test_unrolled_rk4_step_is_bit_identical_to_the_list_form() -> None:
    params = load_scenario().plant
    x0 = [0.3, -0.2, 1.1, 0.4, 9.0, -0.5, 0.2, 1.5, -0.3, -2.0, 0.7, 3.0]
    fast = PaperPlant(params, _disturbances(), x0)
    ref = PaperPlant(params, _disturbances(), x0)
    rng = random.Random(1)
    for k in range(400):
        u = (rng.uniform(-5.0, 60.0), rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0), rng.uniform(-0.5, 0.5))
        h = 0.001 if k % 7 else 0.0025  # uneven steps too
        fast.step(u, h)
        _reference_step(ref, u, h)
        assert fast.x == ref.x, f"step {k}: {fast.x} != {ref.x}"
        assert [math.copysign(1.0, v) for v in fast.x] == [math.copysign(1.0, v) for v in ref.x]
        assert fast.t_s == ref.t_s and fast.omega_rad_s == ref.omega_rad_s
    assert max(abs(v) for v in fast.x[6:12:2]) > 0.5  # the attitude really moved (trig terms exercised)
