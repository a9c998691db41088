# The Section V command: square wave, 1 rad amplitude, 0.2 Hz.
# Defaults of the core's parameter dataclass; tests/test_config.py keeps the two equal.
reference_node:
  ros__parameters:
    shape: square
    amplitude: 1.0
    frequency: 0.2
    frequency_end: 5.0
    chirp_duration: 20.0
    offset: 0.0
    start: 0.0
