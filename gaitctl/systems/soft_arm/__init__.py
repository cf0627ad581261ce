"""The pneumatic soft arm (an I-Support-like two-module arm) and its CPG gait controller."""
