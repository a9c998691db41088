# Controller of Sections III-V: the paper's values and the documented choices for what it leaves open.
# The defaults of the node's declared parameters; tests/test_workspace.py keeps them equal.
aofc_node:
  ros__parameters:
    mode: realtime
    dt: 0.001
    c_gain: 0.67
    c_zero: 0.1786
    c_pole: 4.8
    model_gain: 13.49
    model_pole: 0.18
    k_gain: 29.65
    k_zero: 0.18
    k_pole: 32.0
    u_lim_hat: 1.2
    observer_pole_re: -82.12
    observer_pole_im: 82.12
    n_hidden: 20
    n_u_delays: 4
    n_y_delays: 6
    gamma_m: 0.5
    gamma_n: 0.5
    sigma_mod: 1.3
    delay_samples: 10
    sigmoid_slope: 1.0
    init_weight_scale: 0.5
    seed: 0
    lyapunov_q: 1.0
    discretization: zoh
    use_dc: true
    use_nn: true
    use_hedge: true
    diagnostics.period_warn_us: 1500.0
    diagnostics.period_error_us: 5000.0
    diagnostics.latency_warn_us: 1000.0
    diagnostics.latency_error_us: 5000.0
    diagnostics.miss_warn: 0.005
    diagnostics.miss_error: 0.05
    diagnostics.stale_ms: 100.0
    diagnostics.window_s: 10.0
