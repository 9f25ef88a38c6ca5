"""Where the shipped data lives: ``configs/`` and ``assets/`` (model, shipped policies).

A wheel carries them inside the package (``mjx_biped/_data/``, mapped there by the build, see
pyproject.toml); a source checkout or an editable install reads the top-level folders of the
repository. One lookup for both, through ``importlib.resources``.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def data_dir(name: str) -> Path:
    """The directory ``name`` (``configs`` or ``assets``) of this installation."""
    packaged = resources.files("mjx_biped") / "_data" / name
    if packaged.is_dir():
        return Path(str(packaged))
    checkout = Path(__file__).resolve().parent.parent / name
    if checkout.is_dir():
        return checkout
    raise FileNotFoundError(f"mjx_biped's {name}/ is missing from this installation ({packaged} or {checkout})")
