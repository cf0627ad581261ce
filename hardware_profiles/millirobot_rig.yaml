# The real six-coil electromagnet of the millirobot rig: an Arduino Mega 2560 running
# firmware/coil_controller and six SyRen25 drivers (addresses 128-133), and an overhead
# camera. Point a recipe at this file instead of millirobot_sim.yaml to run it on the rig;
# `gaitctl rig check hardware_profiles/millirobot_rig.yaml` checks it first. docs/rigs.md
# walks through wiring, flashing and calibrating.
rig: millirobot-coils
kind: coil
port: /dev/ttyACM0          # or a pyserial URL: rfc2217://bench-pc:4000, socket://...
baud: 115200
read_timeout_s: 0.1
write_timeout_s: 0.1
boot_timeout_s: 5.0         # the board resets when the port opens (and may wait 2 s for the drivers)
heartbeat_s: 0.05           # the firmware zeroes the coils after 200 ms without one
calibration:
  coil_names: [x1, x2, y1, y2, z1, z2]
  # field (mT) at the workspace centre per ampere in each coil, rows x, y, z: measure it
  # with a gaussmeter, one coil at a time (docs/rigs.md)
  actuation_matrix:
    - [1.62, 1.58, 0.03, -0.02, 0.01, 0.02]
    - [0.02, -0.03, 1.71, 1.66, 0.04, -0.01]
    - [0.01, 0.02, -0.02, 0.03, 1.49, 1.53]
  full_scale_current_a: 12.0  # COIL_FULL_SCALE_MA in config.h
limits:
  coil_current_a: 6.0       # COIL_LIMIT_MA in config.h: the firmware clamps every sample to it
  field_mt: 15.0            # at most FIELD_LIMIT_UT in config.h
  coil_continuous_a: 3.0    # at most COIL_CONTINUOUS_MA: a coil may carry this for ever
  coil_heat_a2s: 300        # at most COIL_HEAT_A2S: I^2 t above it before the firmware zeroes every coil
tracker:
  kind: camera
  device: 0
  pixel_um: 27.0            # measured with a calibration grid at the robot's height
  frame_timeout_s: 2.0
