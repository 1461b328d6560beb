"""The UC-Ika 1 model of the paper (eqs. 2-26): pure Python, numpy, scipy and numba, no ROS.

A one-way stack (each module imports only those below it; docs/CONTRACTS.md):
simulate -> power -> dynamics (FishModel) -> drivers (compiled RKF45 on the model) ->
equations (eqs. 9-26 on plain floats) -> integrator, polynomial, motor, linkage, hydro,
parameters, jit. See docs/model.md for every equation, frame, unit and interpretation.
"""

from __future__ import annotations

import importlib
import sys
import types

#: Where each public name lives: imported on first use (PEP 562), so that importing one
#: submodule (``ucika_ros.model.parameters``, as ``ucika --help`` does) does not import
#: numba and scipy with the dynamics.
_LAZY = {
    "FishModel": "dynamics",
    "Kinematics": "dynamics",
    "STATE_NAMES": "equations",
    "IntegrationError": "integrator",
    "integrate_adaptive": "integrator",
    "rkf45_step": "integrator",
    "LinkageError": "linkage",
    "LinkageState": "linkage",
    "TailLinkage": "linkage",
    "BiasSchedule": "motor",
    "load_bias_schedule": "motor",
    "MotorCurve": "motor",
    "PhaseActuation": "motor",
    "TorqueSchedule": "motor",
    "load_torque_schedule": "motor",
    "DEFAULT_PROFILE": "parameters",
    "PARAMETER_SPECS": "parameters",
    "PROFILE_NAMES": "parameters",
    "ParameterError": "parameters",
    "Parameters": "parameters",
    "ParameterSpec": "parameters",
    "default_config_path": "parameters",
    "dump_parameters": "parameters",
    "load_parameters": "parameters",
    "load_profile": "parameters",
    "parameters_from_params_tree": "parameters",
    "profile_path": "parameters",
    "SimResult": "simulate",
    "simulate": "simulate",
    "simulate_batch": "simulate",
    "warm_up": "simulate",
    "warm_up_stepping": "simulate",
}

__all__ = [
    "FishModel",
    "Kinematics",
    "STATE_NAMES",
    "IntegrationError",
    "integrate_adaptive",
    "rkf45_step",
    "LinkageError",
    "LinkageState",
    "TailLinkage",
    "MotorCurve",
    "PhaseActuation",
    "TorqueSchedule",
    "load_torque_schedule",
    "BiasSchedule",
    "load_bias_schedule",
    "PARAMETER_SPECS",
    "ParameterError",
    "Parameters",
    "ParameterSpec",
    "default_config_path",
    "dump_parameters",
    "load_parameters",
    "parameters_from_params_tree",
    "DEFAULT_PROFILE",
    "PROFILE_NAMES",
    "load_profile",
    "profile_path",
    "SimResult",
    "simulate",
    "simulate_batch",
    "warm_up",
    "warm_up_stepping",
]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


class _Package(types.ModuleType):
    """Importing the submodule ``simulate`` sets the package's attribute of that name to the
    module; the package's ``simulate`` is the function (as when it was imported eagerly)."""

    def __setattr__(self, name: str, value) -> None:
        if name in _LAZY and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
