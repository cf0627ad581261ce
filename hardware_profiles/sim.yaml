# A simulated rig with no hardware: function robots and models that need no coils or servos.
# Sessions lock it like any rig, so two sessions on it take turns.
rig: sim
kind: sim
simulated: true
