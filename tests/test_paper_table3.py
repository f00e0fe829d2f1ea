"""Table 3 of the paper: the rigid-body model's MPF descent from 8600 m ("Trovarelli" columns).

Initial conditions (Table 3 caption): z0 = 8600 m, y0 = 0, gamma0 = theta0 = -25.83 deg,
theta_dot0 = 0.  The printed V0 = 386 m/s contradicts the Vz0 = -175.3 m/s printed in the same
table (NOTES); V0 = 402.3 m/s gives Vz0 = -175.3 m/s and is used here.  Crossing times and vertical
speeds are interpolated linearly between RK4 steps at the COM altitude.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from chute_env.physics import kernel
from chute_env.physics import layout as L
from chute_env.simulator import Simulator, rigid_initial_state

TABLE3_RTOL = 0.02  # 2 % of the paper's simulated values
V0_M_S = 402.3
GAMMA0_DEG = -25.83
# h [m]: (t [s], Vz [m/s]), Trovarelli columns of Table 3
TABLE3 = {
    6500.0: (22.4, -75.1),
    4700.0: (46.0, -77.2),
    1500.0: (89.0, -70.2),
    300.0: (106.6, -66.5),
    50.0: (110.4, -65.8),
}


def rigid_descent(speed_m_s: float = V0_M_S, stop_altitude_m: float = 40.0):
    sim = Simulator(model="rigid")
    sim.reset(rigid_initial_state(8600.0, speed_m_s, GAMMA0_DEG))
    times, altitudes, vz = [0.0], [sim.state[L.Z]], [sim.state[L.VZ]]
    while sim.state[L.Z] > stop_altitude_m:
        assert sim.advance(0.0, 1) == kernel.OK
        times.append(sim.t_s)
        altitudes.append(sim.state[L.Z])
        vz.append(sim.state[L.VZ])
    return np.array(times), np.array(altitudes), np.array(vz)


def crossing(times, altitudes, values, h):
    """Linear interpolation of (t, value) at the first downward crossing of altitude h."""
    i = int(np.nonzero(altitudes < h)[0][0])
    f = (altitudes[i - 1] - h) / (altitudes[i - 1] - altitudes[i])
    return (times[i - 1] + f * (times[i] - times[i - 1]),
            values[i - 1] + f * (values[i] - values[i - 1]))


@pytest.fixture(scope="module")
def descent():
    return rigid_descent()


def test_initial_vertical_speed():
    state = rigid_initial_state(8600.0, V0_M_S, GAMMA0_DEG)
    assert state[L.VZ] == pytest.approx(-175.3, abs=0.05)
    assert state[L.THETA] == pytest.approx(math.radians(GAMMA0_DEG))
    # the printed 386 m/s would start at -168.2 m/s
    assert rigid_initial_state(8600.0, 386.0, GAMMA0_DEG)[L.VZ] == pytest.approx(-168.18, abs=0.01)


@pytest.mark.parametrize("h", sorted(TABLE3, reverse=True))
def test_table3_trovarelli(descent, h):
    times, altitudes, vz = descent
    t, v = crossing(times, altitudes, vz, h)
    t_paper, v_paper = TABLE3[h]
    print(f"h={h:.0f} m: t={t:.2f} s (paper {t_paper}, {100 * (t / t_paper - 1):+.2f} %), "
          f"Vz={v:.2f} m/s (paper {v_paper}, {100 * (v / v_paper - 1):+.2f} %)")
    assert t == pytest.approx(t_paper, rel=TABLE3_RTOL)
    assert v == pytest.approx(v_paper, rel=TABLE3_RTOL)
