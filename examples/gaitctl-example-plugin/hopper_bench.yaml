# The hopper's bench as a simulation: `gaitctl rig check hopper_bench.yaml`. On the real bench,
# set `simulated: false` and `port:` (a device such as /dev/ttyUSB0, or a pyserial URL).
rig: hopper-bench
kind: hopper_bench
simulated: true
spring_min_n_per_m: 150
spring_max_n_per_m: 1800
