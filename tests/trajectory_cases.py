"""Shared inputs of the trajectory tests: fixed limits (so that no test depends on the configuration files)."""

from __future__ import annotations

import math

from offboard.control.types import Reference
from offboard.trajectory import Limits

#: PX4's defaults (as the daemon's daemon.limits), a 30° tilt, a ±50 m box up to 30 m.
LIMITS = Limits(max_speed_xy_m_s=5.0, max_speed_up_m_s=3.0, max_speed_down_m_s=1.5, max_acc_xy_m_s2=3.0,
                max_acc_up_m_s2=4.0, max_acc_down_m_s2=3.0, max_yaw_rate_rad_s=0.785, max_yaw_acc_rad_s2=1.047,
                max_tilt_rad=math.radians(30.0), geofence_min_enu_m=(-50.0, -50.0, -1.0),
                geofence_max_enu_m=(50.0, 50.0, 30.0), gravity_m_s2=9.81)
#: 3 m up at the origin, facing north (ENU yaw π/2, from east).
START = Reference(pos_enu_m=(0.0, 0.0, 3.0), yaw_rad=math.pi / 2)
