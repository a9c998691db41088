# Amplifier g(u): dead zone and saturation of Fig. 8 (the other elements off) and its watchdog.
# The defaults of the node's declared parameters; tests/test_workspace.py keeps them equal.
actuator_node:
  ros__parameters:
    mode: realtime
    dead_zone: 0.1
    u_lim: 1.2
    rate_limit: 0.0
    backlash: 0.0
    hysteresis: 0.0
    hysteresis_plays: 5
    dt: 0.001
    timeout_ms: 20.0
    diagnostics.period_warn_us: 1500.0
    diagnostics.period_error_us: 5000.0
    diagnostics.latency_warn_us: 1000.0
    diagnostics.latency_error_us: 5000.0
    diagnostics.miss_warn: 0.005
    diagnostics.miss_error: 0.05
    diagnostics.stale_ms: 100.0
    diagnostics.window_s: 10.0
