"""The Taguchi orthogonal arrays :func:`soilbin.doe.designs.taguchi` offers.

One table for the design function and for ``soilbin doe design --help``; it imports
nothing, so the command line can list the arrays without loading numpy or pyDOE3.
"""

from __future__ import annotations

TAGUCHI_ARRAYS = {"L4": "L4(2^3)", "L8": "L8(2^7)", "L9": "L9(3^4)", "L12": "L12(2^11)",
                  "L16": "L16(2^15)", "L27": "L27(2^1 3^12)", "L81": "L81(3^40)"}
"""Array name -> pyDOE3's name, which gives the runs and the levels^columns."""
