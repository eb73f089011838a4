"""Every module's ``__all__`` is right: each name it lists exists, and
every public function or class the module defines is listed."""

import importlib
import inspect
import pkgutil

import rrps


def _modules():
    for m in pkgutil.walk_packages(rrps.__path__, "rrps."):
        if not m.name.endswith("__main__"):
            yield importlib.import_module(m.name)


def test_every_all_is_right():
    wrong = []
    for mod in _modules():
        names = getattr(mod, "__all__", None)
        if names is None:
            wrong.append(f"{mod.__name__}: no __all__")
            continue
        wrong += [f"{mod.__name__}: {n} listed, not defined" for n in names if not hasattr(mod, n)]
        wrong += [
            f"{mod.__name__}: {n} defined, not listed"
            for n, v in vars(mod).items()
            if not n.startswith("_")
            and (inspect.isfunction(v) or inspect.isclass(v))
            and v.__module__ == mod.__name__
            and n not in names
        ]
    assert not wrong, wrong
