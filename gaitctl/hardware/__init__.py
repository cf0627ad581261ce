"""Drivers for real rigs, and the emulated hardware their tests run against."""
