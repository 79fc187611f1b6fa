# 30 % heavier vehicle than the controller believes (2.6 kg flown, 2.0 kg modelled), from take-off on.
# (The issue's mid-flight +30 % mass change needs the mock to change mass at run time; its API has no
# such call, so this is the static form: the observer must absorb a 30 % thrust deficit.)
name: payload-30pct
description: Paper hover point under cos(0.5 t), mock plant mass 2.6 kg, controller model 2.0 kg.
mission: paper-hover
mock:
  plant: {mass_kg: 2.6}
  disturbance:
    - {kind: cosine, channels: [x, y, z], amplitude: 1.0, omega_rad_s: 0.5}
criteria:
  mission_complete: {equals: true, why: "the point was reached and held"}
  settle_time_s: {max: 15.0, why: "the daemon issue's settle bound"}
  rms_position_error_m: {max: 0.03, why: "the daemon issue's 3 cm bound with the unmodelled payload"}
  max_commanded_tilt_rad: {max: 0.5237, why: "the 30 deg tilt limit is never commanded past"}
  landed: {equals: true, why: "the flight ends on the ground"}
