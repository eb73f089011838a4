"""MuJoCo: the independent checks of a plan (:mod:`~rrps.sim.verify`) and the closed-loop
controllers (:mod:`~rrps.sim.control`)."""

__all__: list[str] = []  # the modules are the API
