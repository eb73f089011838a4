"""Issue 11, item 7: importing rrps has no side effects; rrps.configure() is explicit."""

import json
import subprocess
import sys

PROBE = r"""
import json, sys
import jax, matplotlib
before = (jax.config.jax_enable_x64, jax.config.jax_compilation_cache_dir)
import rrps, rrps.kinematics, rrps.dynamics, rrps.singularity, rrps.crossing, rrps.planning
import rrps.control, rrps.verify, rrps.plotting, rrps.report, rrps.cli
after = (jax.config.jax_enable_x64, jax.config.jax_compilation_cache_dir)
out = {"same": before == after, "pyplot": "matplotlib.pyplot" in sys.modules,
       "mujoco": "mujoco" in sys.modules}
from rrps import Mechanism, kinematics as kin
import numpy as np
x = np.array([0.1, 0.2, 0.3])
q = kin.inverse_kinematics(Mechanism(), x)  # the compiled (numba) kernel: no JAX
out["x64_before_jax"] = bool(jax.config.jax_enable_x64)
J = kin.twist_jacobian(Mechanism(), x)  # the first JAX kernel configures JAX
out["x64_after_first_kernel"] = bool(jax.config.jax_enable_x64)
out["dtype"] = str(np.asarray(q).dtype) + "," + str(np.asarray(J).dtype)
print(json.dumps(out))
"""


def test_import_changes_nothing_and_the_first_kernel_configures():
    env = {"RRPS_CACHE_DIR": "off", "PATH": "/usr/bin:/bin", "HOME": "/tmp",
           "JAX_PLATFORMS": "cpu"}
    r = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, env=env,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout.strip().splitlines()[-1])
    assert d["same"] and not d["pyplot"] and not d["mujoco"]
    assert not d["x64_before_jax"]  # the check can fail: nothing configured JAX so far
    assert d["x64_after_first_kernel"] and d["dtype"] == "float64,float64"


def test_configure_is_explicit_and_repeatable(tmp_path):
    import jax

    from rrps.config import configure

    old = jax.config.jax_compilation_cache_dir
    try:
        configure(str(tmp_path / "cache"))
        configure(str(tmp_path / "cache"))
        assert jax.config.jax_enable_x64 and (tmp_path / "cache").is_dir()
        assert jax.config.jax_compilation_cache_dir == str(tmp_path / "cache")
    finally:
        jax.config.update("jax_compilation_cache_dir", old)
