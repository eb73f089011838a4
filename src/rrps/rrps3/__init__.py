"""The 3-(rR)PS: parameters and configurations, kinematics, the compiled kernel, dynamics,
closed forms, its MuJoCo model and its view as a mechanism model (:mod:`rrps.rrps3.builtin`)."""

__all__: list[str] = []  # the modules are the API
