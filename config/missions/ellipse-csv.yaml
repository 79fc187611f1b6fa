# A trajectory file (config/missions/paths/ellipse.csv: an ellipse of 5 m x 6 m flown in 24 s, rest to rest,
# positions only, PX4 local NED), heading along the velocity. It starts 1 m north and 0.5 m above the hover
# point, so the daemon flies a goto lead-in there first, turning to the path's first heading (north) on
# the way; the last hover is back at the start of the lead-in.
name: ellipse-csv
segments:
  - kind: hover
    position_ned_m: [0.0, 0.0, -3.0]
    yaw_ned_rad: 0.0
    acceptance_m: 0.1
    hold_s: 2.0
  - kind: trajectory
    file: paths/ellipse.csv
    yaw: velocity
  - kind: hover
    position_ned_m: [0.0, 0.0, -3.0]
    yaw_ned_rad: 0.0
    acceptance_m: 0.1
    hold_s: 2.0
land_at_end: true
