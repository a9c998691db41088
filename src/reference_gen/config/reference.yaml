# The Section V command: square wave, 1 rad amplitude, 0.2 Hz.
# The defaults of the node's declared parameters; tests/test_workspace.py keeps them equal.
reference_node:
  ros__parameters:
    mode: realtime
    shape: square
    amplitude: 1.0
    frequency: 0.2
    frequency_end: 5.0
    chirp_duration: 20.0
    offset: 0.0
    start: 0.0
    start_subscribers: 1
    diagnostics.period_warn_us: 1500.0
    diagnostics.period_error_us: 5000.0
    diagnostics.latency_warn_us: 1000.0
    diagnostics.latency_error_us: 5000.0
    diagnostics.miss_warn: 0.005
    diagnostics.miss_error: 0.05
    diagnostics.stale_ms: 100.0
    diagnostics.window_s: 10.0
