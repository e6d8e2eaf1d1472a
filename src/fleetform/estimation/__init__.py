"""fleetform.estimation: state estimates from simulated or real sensors.

- :mod:`.observer` — the delay-compensated error-state Kalman filter (IMU + late camera fixes).

Pure numpy/scipy; imports sensing/ and geometry/, never the simulator, the CLI or viz. See docs/sensing.md.
"""
