# Amplifier g(u): dead zone and saturation of Fig. 8; the other elements off.
# Defaults of the core's parameter dataclass; tests/test_config.py keeps the two equal.
actuator_node:
  ros__parameters:
    dead_zone: 0.1
    u_lim: 1.2
    rate_limit: 0.0
    backlash: 0.0
    hysteresis: 0.0
    hysteresis_plays: 5
    dt: 0.001
