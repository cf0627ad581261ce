"""The magnetic soft millirobot: gait waveform, coil currents and a reduced-order simulator."""
