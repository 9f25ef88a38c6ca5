"""The exported policy, evaluated with NumPy only (no JAX needed or imported).

``policy.npz`` holds the observation normalizer, the actor MLP, its
activation and output squashing, and everything the control loop needs
(action offsets, smoothing, dt, PD gains, observation mode and layout, the
training config). The deterministic action is
``tanh(MLP((obs - mean) / std)[:12])``, as Brax's tanh-normal policy mode.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

FORMAT_VERSION = 1
# written for any array module ``xp`` (NumPy here, jax.numpy for the MJX comparison)
ACTIVATIONS = {
    "relu": lambda x, xp: xp.maximum(x, 0.0),
    "tanh": lambda x, xp: xp.tanh(x),
    "swish": lambda x, xp: x / (1.0 + xp.exp(-x)),
    "elu": lambda x, xp: xp.where(x > 0, x, xp.expm1(xp.minimum(x, 0.0))),
}


class PolicyFileError(ValueError):
    """policy.npz is missing, corrupted or of another format."""


class NumpyPolicy:
    """Deterministic actor: observation (..., obs_size) -> action (..., 12) in [-1, 1]."""

    def __init__(self, path: str | Path):
        path = Path(path)
        not_policy = f"{path} is not a policy file (an .npz written by python -m mjx_biped.export)"
        if path.is_dir():
            raise PolicyFileError(f"{path} is a directory: export a policy from it with python -m mjx_biped.export")
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except FileNotFoundError:
            raise PolicyFileError(f"policy file not found: {path}") from None
        except Exception:  # not an npz, or pickled objects we will not load
            raise PolicyFileError(not_policy) from None
        if "meta_json" not in data or "format_version" not in data:
            raise PolicyFileError(not_policy)
        version = int(data["format_version"])
        if version != FORMAT_VERSION:
            raise PolicyFileError(f"{path}: policy format {version}, this version reads {FORMAT_VERSION}")
        self.path = path
        self.meta = json.loads(str(data["meta_json"]))
        self.config_yaml = str(data["config_yaml"])
        self.obs_mean = data["obs_mean"].astype(np.float64)
        self.obs_std = data["obs_std"].astype(np.float64)
        n = int(data["num_layers"])
        self.weights = [data[f"w{i}"].astype(np.float64) for i in range(n)]
        self.biases = [data[f"b{i}"].astype(np.float64) for i in range(n)]
        act = self.meta["activation"]
        if act not in ACTIVATIONS:
            raise PolicyFileError(f"{path}: unknown activation {act!r}")
        self.action_size = int(self.meta["action_size"])
        self.observation_size = int(self.meta["observation_size"])

    @property
    def obs_mode(self) -> str:
        return self.meta["obs_mode"]

    def config(self):
        """The training config (a :class:`mjx_biped.config.Config`)."""
        import yaml

        from mjx_biped.config import config_from_dict

        return config_from_dict(yaml.safe_load(self.config_yaml))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float64)
        if x.shape[-1] != self.observation_size:
            raise ValueError(f"observation has {x.shape[-1]} values, the policy expects {self.observation_size}")
        return self.forward(x)

    def forward(self, x, xp=np, dtype=np.float64):
        """The actor with ``xp`` arrays (jax.numpy gives a jit-able copy for the MJX comparison)."""
        cast = lambda a: xp.asarray(a, dtype=dtype)
        x = (x - cast(self.obs_mean)) / cast(self.obs_std)
        act = ACTIVATIONS[self.meta["activation"]]
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            x = x @ cast(w) + cast(b)
            if i < last:
                x = act(x, xp)
        return xp.tanh(x[..., : self.action_size])
