"""The passive-dynamic biped's frontal plane: a rigid body rocking on two curved feet with
ankle-roll servos (`model`), one step on the return map at a time (`walker`), tile-coded
ankle policies (`tiles`) and return-map analysis (`returnmap`). See docs/biped.md."""
