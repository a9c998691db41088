"""What a run is judged by that no part of the rig computes: the true modelling error Φ of (37).

Φ compares the rig (33) with the controller's model (36) and its saturation estimate ĝ(u), so
it needs both the plant's state and the controller's parameters. The plant publishes physics
only (angles, rates, bristle states); the headless, batched and graph loops all call this one
function on it.
"""
from __future__ import annotations

import numpy as np

from aofc_controller.params import ControllerParams
from pendulum_sim.actuator import saturation
from pendulum_sim.plant import PendulumState


def modelling_error(plant, model: ControllerParams, x: PendulumState, applied, commanded):
    """Φ of (37) [V]: (1/K_n)·[(K/J3)(θ2 − θ3) − f_c3(θ̇3)/J3 + (K_vt/J3)·g(u) + c·θ̇3] − ĝ(u).

    plant: the rig's constants, a PendulumParams (floats) or a BatchPlant's ``params`` (arrays,
    one entry per pendulum), either with its ``friction`` of (34); model: K_n, c and û_lim of
    the controller; x: the state at the sample; applied = g(u) [V]; commanded = u [V]."""
    _, f3 = plant.friction(x.w3, x.z3)
    accel = (plant.K * (x.th2 - x.th3) - f3 + plant.K_vt * applied) / plant.J3
    if isinstance(commanded, np.ndarray):
        estimated = np.clip(commanded, -model.u_lim_hat, model.u_lim_hat)
    else:
        estimated = saturation(commanded, model.u_lim_hat)
    return (accel + model.model_pole * x.w3) / model.model_gain - estimated
