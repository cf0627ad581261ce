# A simulated rig with no hardware: function robots and models that need no coils or servos.
# It holds no device, so it takes no rig lock: any number of runs and sessions share it.
rig: sim
kind: sim
simulated: true
