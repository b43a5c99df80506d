"""Vind: robot self-localization by multi-sensor fusion.

The root package holds only the version, the error root and a logging NullHandler; everything
else is imported from its subpackage (``vind.msg``, ``vind.geometry``, ``vind.config``, ...).
"""

import logging

from vind.errors import VindError

__version__ = "0.1.0"
__all__ = ["VindError", "__version__"]

logging.getLogger(__name__).addHandler(logging.NullHandler())
