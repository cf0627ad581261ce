# The simulated QuadraTot: nine Dynamixel AX-12 servos (four inner and four outer leg joints
# and the centre hip) with the crop limits in force when the 2010 logs were recorded (Robot.py
# of November 2010: inner 150-770, outer 30-800, centre 512 +- 180), and the overhead IR
# tracker's scale.
rig: quadratot-sim
kind: servo
simulated: true
body_length_m: 0.25
servos:
  - {name: inner_fl, id: 1, min: 150, max: 770, home: 770}
  - {name: inner_fr, id: 2, min: 150, max: 770, home: 770}
  - {name: inner_bl, id: 3, min: 150, max: 770, home: 770}
  - {name: inner_br, id: 4, min: 150, max: 770, home: 770}
  - {name: outer_fl, id: 5, min: 30, max: 800, home: 40}
  - {name: outer_fr, id: 6, min: 30, max: 800, home: 40}
  - {name: outer_bl, id: 7, min: 30, max: 800, home: 40}
  - {name: outer_br, id: 8, min: 30, max: 800, home: 40}
  - {name: centre, id: 9, min: 332, max: 692, home: 512}
limits:
  slew_units_per_s: 1200    # about 350 deg/s: under load an AX-12 turns at about 60 rpm
  ramp_s: 1.0
  control_hz: 50
