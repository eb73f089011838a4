"""Mechanisms from a description: joints and bodies in Python
(:mod:`~rrps.described.generic`), a linkage file (:mod:`~rrps.described.linkage`) and the
built-in library (:mod:`~rrps.described.mechanisms`)."""

__all__: list[str] = []  # the modules are the API
