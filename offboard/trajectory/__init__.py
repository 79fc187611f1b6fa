"""References for the law: trajectories (pure math, ENU/FLU, vehicle time) and the sources that fly them.

:class:`Trajectory` (goto, circle, waypoints, a CSV file) planned within :class:`Limits`;
:class:`TrajectorySource` flies one as a :class:`ReferenceSource`. docs/trajectories.md.
"""

from offboard.trajectory.limits import Limits, MotionLimits, Peaks, TrajectoryError
from offboard.trajectory.source import ReferenceSource, TrajectorySource
from offboard.trajectory.trajectory import Trajectory

__all__ = ["Limits", "MotionLimits", "Peaks", "ReferenceSource", "Trajectory", "TrajectoryError", "TrajectorySource"]
