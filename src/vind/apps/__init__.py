"""Whole programs built from the library: the layer above ``vind.sim``, ``vind.node`` and
``vind.interop`` and below ``vind.cli``.

- :mod:`vind.apps.demo`: the design paper's filtering experiment on the simulated Pioneer
  (``vind demo``).

Each program is a typed function that tests and users call directly; the CLI verb is a thin
wrapper around it. Nothing here is imported by the library below it.
"""

__all__: list[str] = []
