"""train.cpu_devices (mjx_biped.cpu_devices): the count auto takes per machine, set before JAX's CPU backend starts,
and an XLA_FLAGS that forces a count left to win."""

import os
import subprocess
import sys

import pytest

from mjx_biped import cpu_devices

PROBE = (
    "from mjx_biped import cpu_devices; print(cpu_devices.apply({}), end=' '); import jax; print(jax.device_count())"
)


def test_auto_takes_four_devices_on_eight_cores_or_more_and_one_below():
    assert [cpu_devices.chosen(0, c) for c in (1, 2, 4, 7, 8, 16, 128)] == [1, 1, 1, 1, 4, 4, 4]
    assert cpu_devices.chosen(3, 2) == 3  # a count given is a count taken


@pytest.mark.timeout(120)
@pytest.mark.parametrize("setting, flags, want", [(3, "", "3 3"), (3, f"{cpu_devices.FORCED}=2", "None 2")])
def test_the_count_is_what_jax_makes_unless_xla_flags_force_one(setting, flags, want):
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "XLA_FLAGS": flags}
    r = subprocess.run([sys.executable, "-c", PROBE.format(setting)], capture_output=True, text=True, timeout=100,
                       env=env)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == want
