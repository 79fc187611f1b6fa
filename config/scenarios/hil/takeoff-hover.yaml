# Take off from the ground and hover 3 m above the start for 15 s, calm air, clean link; then land.
name: takeoff-hover
description: Vertical take-off, hover 3 m above the start (mission hover-3m), land; no disturbance.
mission: hover-3m
mock:
  vehicle: quad-x                # the paper's quadrotor as a PX4 quad-X (not the personality's default SITL airframe)
  estimator: {model: ideal}        # the law judged on exact truth (the calibrated estimate: sitl_mock/estimator.py)
criteria:
  mission_complete: {equals: true, why: "the hover point was reached and held for its 15 s"}
  hover_settle_worst_s: {max: 15.0, why: "the daemon issue's settle bound (5 cm), counted from the segment start"}
  hover_rms_error_worst_m: {max: 0.01, why: "calm air, clean link: measured 0.1 mm; 1 cm still flags any loop that does not converge"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the law's tilt limit (30 deg) is never commanded past"}
  handover_mode: {one_of: [AUTO.LAND, LAND], why: "the daemon hands over to the autopilot's land mode (PX4 / ArduPilot); after \"Disarmed by landing\" PX4 shows the mode the user last chose (OFFBOARD), as the real SITL does, so the final mode says nothing here"}
  landed: {equals: true, why: "the mock's land detector saw the touchdown"}
  disarmed: {equals: true, why: "the vehicle auto-disarms after landing"}
  failsafe_count: {max: 0, why: "no offboard-loss failsafe on a clean link"}
