"""What the law is stepped with at a tick — shared by the daemon and the exact replay.

At a tick at vehicle time t_s the newest complete state was measured at t_state ≤ t_s (telemetry
latency; in lockstep exactly the link's delay). The law is stepped at t_law = max(t_s, t_state)
with the state predicted to t_law at constant velocity and Euler rates (``predict_latency``), and
with ``state_time_s = t_state`` so the observers pair each measured velocity change with the
inputs that were in force over it (:class:`offboard.control.ndo.InputHistory`).

With a :class:`~offboard.control.velocity_filter.VelocityConsistencyFilter` (``controller.velocity_filter``)
the measured velocity is first made consistent with the measured position, position sample by
position sample at that sample's own time, and the prediction then uses that velocity.
"""

from __future__ import annotations

from dataclasses import dataclass

from offboard.control.types import VehicleState
from offboard.control.velocity_filter import VelocityConsistencyFilter
from offboard.daemon.state import StateAssembler


@dataclass(frozen=True, slots=True)
class LawInputs:
    t_law_s: float
    state: VehicleState
    state_time_s: float


def predict(st: VehicleState, dt_s: float) -> VehicleState:
    """The state *dt_s* later at constant velocity and Euler rates (telemetry-latency compensation)."""
    p, v, e, r = st.pos_enu_m, st.vel_enu_m_s, st.euler_rad, st.euler_rate_rad_s
    return VehicleState((p[0] + v[0] * dt_s, p[1] + v[1] * dt_s, p[2] + v[2] * dt_s), v,
                        (e[0] + r[0] * dt_s, e[1] + r[1] * dt_s, e[2] + r[2] * dt_s), r, st.rotor_gyro_rad_s)


def law_inputs(assembler: StateAssembler, t_s: float, predict_latency: bool,
               velocity_filter: VelocityConsistencyFilter | None = None) -> LawInputs | None:
    st = assembler.state()
    if st is None:
        return None
    t_state = assembler.state_time_s
    if velocity_filter is not None:
        # Stepped at the position sample's own time: the state's time is the older of attitude and
        # position, and a position held while the attitude moves on is not a position at a new time.
        # (dataclasses.replace, written out: it costs more than the rest of this function.)
        st = VehicleState(st.pos_enu_m, velocity_filter.update(assembler.position.vehicle_time_s, st.pos_enu_m,
                                                               st.vel_enu_m_s),
                          st.euler_rad, st.euler_rate_rad_s, st.rotor_gyro_rad_s)
    t_law = max(t_s, t_state)
    if predict_latency and t_law > t_state:
        st = predict(st, t_law - t_state)
    return LawInputs(t_law, st, t_state)
