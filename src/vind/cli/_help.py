"""Help texts that list what the registries hold (recording formats, driver kinds).

The registries load their plugins (entry points) and the built-in readers, which costs an
import of numpy and more; so a description names them with a placeholder that is expanded
only when the help is printed, and ``vind`` starts as fast as before.
"""

from __future__ import annotations

import argparse

__all__ = ["DRIVER_KINDS", "RECORDING_FORMATS", "RegistryHelpFormatter"]

#: Placeholder for the readable recording formats (:func:`vind.interop.formats_text`).
RECORDING_FORMATS = "{recording_formats}"
#: Placeholder for the driver kinds (:func:`vind.node.drivers.driver_specs`).
DRIVER_KINDS = "{driver_kinds}"


def _driver_kinds() -> str:
    from vind.node.drivers import driver_specs

    specs = sorted(driver_specs().values(), key=lambda s: s.name)
    return "; ".join(f"{s.name}: {s.description}" for s in specs)


class RegistryHelpFormatter(argparse.HelpFormatter):
    """Expands :data:`RECORDING_FORMATS` and :data:`DRIVER_KINDS` in descriptions."""

    def _format_text(self, text: str) -> str:
        if RECORDING_FORMATS in text:
            from vind.interop import formats_text

            text = text.replace(RECORDING_FORMATS, formats_text())
        if DRIVER_KINDS in text:
            text = text.replace(DRIVER_KINDS, _driver_kinds())
        return super()._format_text(text)

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        # format and driver names hold hyphens (vind-mcap, poses-csv): a line break inside one
        # would print half a name, so lines break at spaces only
        import textwrap

        text = self._whitespace_matcher.sub(" ", text).strip()
        return textwrap.fill(
            text,
            width,
            initial_indent=indent,
            subsequent_indent=indent,
            break_on_hyphens=False,
        )
