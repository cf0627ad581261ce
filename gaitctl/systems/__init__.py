"""Layer 5, the papers' systems, one package each (millirobot, quadratot, biped, soft_arm, and the
standard test functions): a simulator, its robot, the learners only it uses, its calibration and its
paper's report, registered through entry points as a plugin's would be. A system imports the layers
below it and never another system."""
