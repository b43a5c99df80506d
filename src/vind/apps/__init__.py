"""Whole programs built from the library: the layer above ``vind.node``, ``vind.sim``,
``vind.interop`` and ``vind.tools``, and below ``vind.cli``.

- :mod:`vind.apps.replay`: a configuration's filters over a recording (``vind replay``);
- :mod:`vind.apps.demo`: the design paper's filtering experiment on the simulated Pioneer
  (``vind demo``).

They read and write files and combine every layer below. Each is a typed function that tests
and users call directly; the CLI verb is a thin wrapper around it. The library packages never
import them.
"""

__all__: list[str] = []
