# Faulty link (fault injection): losses, delay and jitter of the messages it relays from `in` to `out`.
# The defaults of the node's declared parameters; tests/test_workspace.py keeps them equal.
fault_node:
  ros__parameters:
    drop: 0.0
    delay_ms: 0.0
    jitter_ms: 0.0
    pass_first: 0
    seed: 0
    diagnostics.period_warn_us: 1500.0
    diagnostics.period_error_us: 5000.0
    diagnostics.latency_warn_us: 1000.0
    diagnostics.latency_error_us: 5000.0
    diagnostics.miss_warn: 0.005
    diagnostics.miss_error: 0.05
    diagnostics.stale_ms: 100.0
    diagnostics.window_s: 10.0
