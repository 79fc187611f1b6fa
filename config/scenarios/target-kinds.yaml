# Default settle band per HIL target kind and autopilot (offboard/hil/scenario.py for_target): the
# radius about a hover point the position error (by the vehicle's own estimate: all the daemon knows)
# must stay within, until the end of the segment, for the point to count as settled
# (hover_settle_worst_s, settle_time_s). A scenario may override it per kind / autopilot
# (targets.KIND[.AUTOPILOT].settle_tol_m). Figures: ../shared/sitl/README.md and
# docs/harness-real-targets.md.
mock:
  settle_tol_m: 0.05
  why: "the daemon issue's 5 cm: the mock reports its exact truth, the error is the loop's own"
sitl:
  px4:
    settle_tol_m: 0.35
    why: >-
      PX4 SIH's EKF estimate moves against SIH truth by up to 0.21-0.32 m within 1 s while hovering
      (p99, the robust and pid hover recordings): that much by-estimate error appears faster than any
      loop can answer, so a tighter band is left by the estimate alone (5 cm is never held; PX4's own
      Hold wanders 0.25-0.34 m RMS about its mean)
  ardupilot:
    settle_tol_m: 0.05
    why: >-
      ArduCopter SITL's EKF is mm-level (its own GUIDED hold: 1.6-4.8 mm RMS about its mean): the
      mock's 5 cm, 10x the autopilot's own wander
vehicle:
  settle_tol_m: 1.0
  why: >-
    a real GPS-aided EKF without RTK wanders more than SIH's GPS model (0.35 m) and wind adds to it;
    not calibrated on a real flight of this daemon yet (none recorded): a loose band that still
    catches a loop that does not converge
