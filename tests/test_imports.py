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


SHARED = r"""
import sys
import numpy as np
from rrps import config
config.configure(cache_dir=sys.argv[1])
import jax, jax.numpy as jnp
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)
jax.config.update("jax_log_compiles", True)  # logs persistent cache hits

def kernel(x):
    for k in range(60):
        x = jnp.sin(x) * jnp.cos(k * x) + x
    return x

print(float(np.sum(np.asarray(config.jit(kernel)(np.ones((64, 3)))))))
"""


def test_processes_sharing_the_cache_compile_a_kernel_once(tmp_path):
    """rrps.config.SharedJit: two processes started together compile the same kernel
    once; the other waits on the lock and loads it from the persistent cache."""
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "JAX_PLATFORMS": "cpu"}
    cache = str(tmp_path / "cache")
    procs = [subprocess.Popen([sys.executable, "-c", SHARED, cache], env=env, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE)
             for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [e for _, e in outs]
    assert len({o for o, _ in outs}) == 1  # the same result
    hits = [e.count("Persistent compilation cache hit for 'jit_kernel'") for _, e in outs]
    assert sorted(hits) == [0, 1], hits  # one compiled it, the other loaded it
    assert len(list((tmp_path / "cache" / "locks").iterdir())) == 1
