# Plant (33)-(34), encoders, ground truth and run options. J = 0.0103 kg m^2, not the printed 0.103: see README.
# The defaults of the node's declared parameters; tests/test_workspace.py keeps them equal.
pendulum_node:
  ros__parameters:
    mode: realtime
    J1: 0.0103
    J2: 0.0103
    J3: 0.0103
    K: 2.2625
    K_vt: 0.42
    T_c: 0.075
    T_s: 0.083
    v_s: 0.0001
    sigma_f: 4.0
    sigma_0: 2.0
    sigma_1: 0.1
    sigma_2: 0.0018
    lugre: true
    dt: 0.001
    substeps: 2
    encoder.counts_per_rev: 16000
    encoder.quantize: false
    encoder.noise_std: 0.0
    encoder.seed: 0
    truth.model_gain: 13.49
    truth.model_pole: 0.18
    truth.u_lim_hat: 1.2
    max_steps: 0
    lockstep_timeout_s: 5.0
    resend_period_s: 0.2
    start_subscribers: 1
    input_timeout_ms: 20.0
    diagnostics.period_warn_us: 1500.0
    diagnostics.period_error_us: 5000.0
    diagnostics.latency_warn_us: 1000.0
    diagnostics.latency_error_us: 5000.0
    diagnostics.miss_warn: 0.005
    diagnostics.miss_error: 0.05
    diagnostics.stale_ms: 100.0
    diagnostics.window_s: 10.0
