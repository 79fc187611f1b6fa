# Take off and hover 2.5 m above the start for 35 s, then land: the mission of the PX4 SIH hover
# recordings (../shared/sitl/px4-sih-hover-2p5-30-*.mcap, made before recordings held their mission),
# so `offboard hil judge … takeoff-hover --mission hover-2p5-30` judges them over what they flew.
name: hover-2p5-30
segments:
  - kind: hover
    position_ned_m: [0.0, 0.0, -2.5]
    yaw_ned_rad: 0.0
    acceptance_m: 0.3
    hold_s: 35.0
land_at_end: true
