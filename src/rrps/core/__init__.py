"""Mechanics shared by every mechanism: batched small-matrix algebra and jets."""

__all__: list[str] = []  # the modules are the API
