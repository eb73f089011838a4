"""Importing rrps has no side effects; rrps.configure() is explicit."""

import json
import subprocess
import sys

import pytest

PROBE = r"""
import json, sys
import jax, matplotlib
before = (jax.config.jax_enable_x64, jax.config.jax_compilation_cache_dir)
import rrps, rrps.rrps3.kinematics, rrps.rrps3.dynamics, rrps.singularity, rrps.crossing
import rrps.planning, rrps.sim.control, rrps.sim.verify, rrps.plotting, rrps.report, rrps.cli
after = (jax.config.jax_enable_x64, jax.config.jax_compilation_cache_dir)
out = {"same": before == after, "pyplot": "matplotlib.pyplot" in sys.modules,
       "mujoco": "mujoco" in sys.modules}
from rrps import Mechanism
from rrps.rrps3 import kinematics as kin
import numpy as np
x = np.array([0.1, 0.2, 0.3])
q = kin.inverse_kinematics(Mechanism(), x)  # the compiled (numba) kernel: no JAX
out["x64_before_jax"] = bool(jax.config.jax_enable_x64)
J = kin.twist_jacobian(Mechanism(), x, backend="jax")  # the first JAX kernel configures it
out["x64_after_first_kernel"] = bool(jax.config.jax_enable_x64)
out["dtype"] = str(np.asarray(q).dtype) + "," + str(np.asarray(J).dtype)
print(json.dumps(out))
"""


def test_import_changes_nothing_and_the_first_kernel_configures():
    env = {"RRPS_CACHE_DIR": "off", "PATH": "/usr/bin:/bin", "HOME": "/tmp", "JAX_PLATFORMS": "cpu"}
    r = subprocess.run(
        [sys.executable, "-c", PROBE], capture_output=True, text=True, env=env, timeout=300
    )
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout.strip().splitlines()[-1])
    assert d["same"] and not d["pyplot"] and not d["mujoco"]
    assert not d["x64_before_jax"]  # the check can fail: nothing configured JAX so far
    assert d["x64_after_first_kernel"] and d["dtype"] == "float64,float64"


def test_configure_is_explicit_and_repeatable(tmp_path):
    import jax

    from rrps.runtime import configure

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
from rrps import runtime as config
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
    """rrps.runtime.SharedJit: two processes started together compile the same kernel
    once; the other waits on the lock and loads it from the persistent cache."""
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "JAX_PLATFORMS": "cpu"}
    cache = str(tmp_path / "cache")
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", SHARED, cache],
            env=env,
            text=True,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        for _ in range(2)
    ]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [e for _, e in outs]
    assert len({o for o, _ in outs}) == 1  # the same result
    hits = [e.count("Persistent compilation cache hit for 'jit_kernel'") for _, e in outs]
    assert sorted(hits) == [0, 1], hits  # one compiled it, the other loaded it
    assert len(list((tmp_path / "cache" / "locks").iterdir())) == 1


EXPORTED = r"""
import sys
import numpy as np
from rrps import runtime as config
config.configure(cache_dir=sys.argv[1])
import jax, jax.numpy as jnp

def kernel(geom, x):
    print("traced", file=sys.stderr)  # runs only while JAX traces it
    return {"y": jnp.sin(x) * geom[0] + geom[1]}, jnp.sum(x)

key = None if sys.argv[2] == "-" else sys.argv[2]
args = ((np.full(3, 2.0), np.arange(3.0)), np.linspace(0, 1, 192).reshape(64, 3))
from rrps import defaults as rrps_defaults
out = config.jit(kernel, key=key)(*args)
ref = jax.jit(lambda *a: kernel(*a), compiler_options=rrps_defaults.XLA_OPTIONS)(*args)
same = all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in
           zip(jax.tree_util.tree_leaves(out), jax.tree_util.tree_leaves(ref)))
print(same, float(np.sum(np.asarray(out[0]["y"]))))
"""


def _run(code: str, *args, home) -> tuple[str, str]:
    env = {"PATH": "/usr/bin:/bin", "HOME": str(home), "JAX_PLATFORMS": "cpu"}
    p = subprocess.run(
        [sys.executable, "-c", code, *args], env=env, text=True, capture_output=True, timeout=300
    )
    assert p.returncode == 0, p.stderr
    return p.stdout, p.stderr


def test_a_keyed_kernel_is_traced_once_across_processes(tmp_path):
    """rrps.runtime.SharedJit with a key: the first process traces the kernel and exports
    it; a later one loads it without tracing and gets the same bits as jax.jit; a kernel
    with no key (user code) is traced every time and nothing is kept for it."""
    cache = str(tmp_path / "cache")
    out1, err1 = _run(EXPORTED, cache, "test.kernel", home=tmp_path)
    files = list((tmp_path / "cache" / "exported").iterdir())
    out2, err2 = _run(EXPORTED, cache, "test.kernel", home=tmp_path)
    # the first run traces kernel twice (rrps' export and the jax.jit reference); the
    # second only for the reference
    assert err1.count("traced") == 2 and err2.count("traced") == 1, (err1, err2)
    assert out1 == out2 and out1.startswith("True "), (out1, out2)
    assert len(files) == 1 and list((tmp_path / "cache" / "exported").iterdir()) == files
    out3, err3 = _run(EXPORTED, cache, "-", home=tmp_path)
    assert err3.count("traced") == 2 and out3 == out1
    assert list((tmp_path / "cache" / "exported").iterdir()) == files


@pytest.fixture
def counted_kernel(tmp_path):
    """(calls, kernel, x): x -> 2 x, counting its traces, with rrps' kernel cache in
    tmp_path/cache for the test (JAX's own cache folder restored after)."""
    import jax
    import numpy as np

    from rrps import runtime as config

    old = jax.config.jax_compilation_cache_dir
    calls: list = []

    def kernel(x):
        calls.append(1)
        return x * 2.0

    config.configure(str(tmp_path / "cache"))
    try:
        yield calls, kernel, np.ones((4, 3))
    finally:
        jax.config.update("jax_compilation_cache_dir", old)


def test_an_exported_kernel_of_an_older_source_is_replaced(tmp_path, monkeypatch, counted_kernel):
    """The exported file carries rrps' source digest: after an edit the kernel is traced
    again and the stale file removed, so the folder does not grow with each change."""
    import numpy as np

    from rrps import runtime as config

    calls, kernel, x = counted_kernel
    for digest in ("a" * 40, "b" * 40, "b" * 40):
        monkeypatch.setattr(config, "_DIGEST", [digest])
        assert np.array_equal(np.asarray(config.jit(kernel, key="t.k")(x)), 2 * x)
    files = list((tmp_path / "cache" / "exported").iterdir())
    assert len(calls) == 2, calls  # traced for "a" and for "b"; loaded for "b" again
    assert len(files) == 1, files  # "a"'s file went when "b"'s was written


def test_a_damaged_exported_kernel_is_traced_again_not_trusted(
    tmp_path, monkeypatch, counted_kernel
):
    """An exported kernel's file carries the SHA-256 of its content: a file cut short or
    with one byte altered is not loaded (the kernel is traced again, its values right)
    and is written whole again; a whole file is loaded without tracing."""
    import numpy as np

    from rrps import runtime as config

    calls, kernel, x = counted_kernel
    monkeypatch.setattr(config, "_DIGEST", ["c" * 40])
    assert np.array_equal(np.asarray(config.jit(kernel, key="t.d")(x)), 2 * x)
    (f,) = (tmp_path / "cache" / "exported").iterdir()
    data = f.read_bytes()
    assert data.startswith(config.SEAL) and config._load_exported(str(f)) is not None
    for damaged in (data[:-7], data[:-1] + bytes([data[-1] ^ 1])):
        f.write_bytes(damaged)
        before = len(calls)
        assert np.array_equal(np.asarray(config.jit(kernel, key="t.d")(x)), 2 * x)
        assert len(calls) == before + 1  # traced again: the file was not trusted
        assert config._load_exported(str(f)) is not None  # and is whole again
    before = len(calls)
    config.jit(kernel, key="t.d")(x)
    assert len(calls) == before  # a whole file: loaded, not traced


HELP_PROBE = r"""
import json, sys
from rrps.cli import run
codes = [run(["--help"]), run(["plan", "--help"]), run(["--version"])]
heavy = sorted(m for m in ("jax", "mujoco", "matplotlib", "dask", "plotly", "numba")
               if m in sys.modules)
print(json.dumps({"codes": codes, "heavy": heavy}))
"""


def test_help_and_version_import_nothing_heavy():
    """`rrps --help`, `rrps plan --help` and `rrps --version` answer without loading JAX,
    MuJoCo, matplotlib, Dask, plotly or numba (the command line configures JAX only for a
    command that computes)."""
    r = subprocess.run(
        [sys.executable, "-c", HELP_PROBE], capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout.strip().splitlines()[-1])
    assert d["codes"] == [0, 0, 0] and d["heavy"] == []


POSE_PROBE = r"""
import json, sys
from rrps.cli import run
code = run(["pose", "--config", "III", "--x", "0,60,0.33802", "--json"])
print(json.dumps({"code": code, "jax": "jax" in sys.modules}))
"""


def test_a_pose_is_answered_without_jax():
    """rrps pose of the 3-(rR)PS comes from the compiled kernel (q, A, det A, the twist and
    chart Jacobians): JAX is never imported; a command that needs a JAX kernel imports and
    configures it (the check can fail: rrps dynamics does import it)."""
    env = {"PATH": "/usr/bin:/bin", "HOME": "/tmp", "JAX_PLATFORMS": "cpu"}
    r = subprocess.run(
        [sys.executable, "-c", POSE_PROBE], capture_output=True, text=True, env=env, timeout=300
    )
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout.strip().splitlines()[-1])
    assert d == {"code": 0, "jax": False}
    probe = (
        "import sys\nfrom rrps.rrps3 import kinematics as kin\nfrom rrps import Mechanism\n"
        "import numpy as np\nkin.q_velocity(Mechanism(), np.array([0.1, 0.2, 0.3]), "
        "np.array([0.0, 1.0, 0.0]))\nimport jax\nprint('jax' in sys.modules, "
        "jax.config.jax_enable_x64)"
    )
    r = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, env=env, timeout=300
    )
    assert r.stdout.split() == ["True", "True"], r.stderr[-2000:]


FIVE_BAR_PROBE = r"""
import json, sys
from rrps.cli import run
code = run(["pose", "--mechanism", "five-bar", "--x", "0,0.08", "--json"])
import jax
print(json.dumps({"code": code, "x64": bool(jax.config.jax_enable_x64)}))
"""


def test_a_command_that_needs_jax_configures_it_on_first_use():
    """The command line does not configure JAX ahead of a command: a described mechanism's
    pose (JAX kernels) configures it when it first touches JAX, so its arithmetic is in
    float64 all the same."""
    env = {"PATH": "/usr/bin:/bin", "HOME": "/tmp", "JAX_PLATFORMS": "cpu"}
    r = subprocess.run(
        [sys.executable, "-c", FIVE_BAR_PROBE], capture_output=True, text=True, env=env,
        timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    assert json.loads(r.stdout.strip().splitlines()[-1]) == {"code": 0, "x64": True}


def test_jax_is_reached_only_through_the_configuring_stand_in():
    """No module imports JAX itself (``import jax``, ``from jax ...``), outside the runtime
    that configures it: every other use goes through rrps.core.lazy, which configures
    JAX first, so no JAX array is made in float32."""
    import ast
    from pathlib import Path

    src = Path(__file__).resolve().parents[1] / "src" / "rrps"
    bad = []
    for f in sorted(src.rglob("*.py")):
        if f.relative_to(src).as_posix() in ("runtime.py", "core/lazy.py"):
            continue
        for node in ast.walk(ast.parse(f.read_text())):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            bad += [
                f"{f.relative_to(src)}:{node.lineno}" for n in names if n.split(".")[0] == "jax"
            ]
    assert bad == []
