"""mjx_biped: a JVRC-1 humanoid learning to walk to a destination among obstacles in MJX.

Importing the package compiles nothing and touches no accelerator: the
JAX-heavy parts load on first use.
"""

from __future__ import annotations

import importlib
from typing import Any

from mjx_biped.config import Config, ConfigError, load_config

__version__ = "0.1.0"

_LAZY = {
    "make_env": ("mjx_biped.env", "make_env"),
    "BipedEnv": ("mjx_biped.env", "BipedEnv"),
    "EnvState": ("mjx_biped.env", "EnvState"),
    "train": ("mjx_biped.run_kind", "train"),
    "TrainResult": ("mjx_biped.training", "TrainResult"),
    "export_policy": ("mjx_biped.export", "export_policy"),
    "NumpyPolicy": ("mjx_biped.numpy_policy", "NumpyPolicy"),
}

__all__ = ["Config", "ConfigError", "load_config", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module, attr = _LAZY[name]
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'mjx_biped' has no attribute {name!r}")
