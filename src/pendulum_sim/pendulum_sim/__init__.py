"""Emulated ECP Model 205 torsional pendulum: plant (33)-(34), amplifier g(u), encoders."""
