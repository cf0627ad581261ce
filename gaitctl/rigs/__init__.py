"""Layer 4, rigs: what any real rig needs: serial links and servo buses, their emulators, the servo
safety layer, trackers, and `gaitctl rig check`. It imports the core and runs, never a system."""
