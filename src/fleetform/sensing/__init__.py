"""fleetform.sensing: simulated sensors of thesis Appendix A and the identification of detections.

- :mod:`.localization` — the overhead camera (5 Hz, the A.3 delay chain, noise, dropped frames, missed
  markers, wrong IDs);
- :mod:`.imu` — gyroscope and accelerometer at 400 Hz (white noise, bias random walk);
- :mod:`.identify` — the thesis's nearest-previous-position rule (A.1.1) and a robust tracker.

Pure numpy/scipy, seeded through an explicit ``numpy.random.Generator``; nothing here imports the
simulator, the CLI or viz. See docs/sensing.md.
"""
