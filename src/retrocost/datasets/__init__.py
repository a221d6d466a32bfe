"""Measured records shipped with the package (no network at run time).

- `silverbox`: the Silverbox benchmark (Wigren & Schoukens, ECC 2013), an
  electronic Duffing oscillator; ``data/silverbox/README.md`` gives the source,
  the checksums and the standard protocol.
"""

from .silverbox import Record, SilverboxData, silverbox

__all__ = ["silverbox", "SilverboxData", "Record"]
