"""Design sweeps: the designs and their metrics (:mod:`~rrps.sweeps.design`) and the Dask
cluster that runs them (:mod:`~rrps.sweeps.cluster`)."""

__all__: list[str] = []  # the modules are the API
