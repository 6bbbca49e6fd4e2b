"""The Taguchi orthogonal arrays :func:`soilbin.doe.designs.taguchi` offers.

One table for the design function and for ``soilbin doe design --help``; it imports
nothing, so the command line can list the arrays without loading numpy or pyDOE3.
"""

from __future__ import annotations

TAGUCHI_ARRAYS = {"L4": "L4(2^3)", "L8": "L8(2^7)", "L9": "L9(3^4)", "L12": "L12(2^11)",
                  "L16": "L16(2^15)", "L27": "L27(2^1 3^12)", "L81": "L81(3^40)"}
"""Array name -> pyDOE3's name (runs and levels^columns; its "2^1" in L27's name is wrong:
all 13 of pyDOE3's L27 columns have three levels)."""

TAGUCHI_FIRST_COLUMNS = {"L8": (1, 2, 4), "L12": (1, 2, 3, 4, 6), "L16": (1, 2, 4, 8),
                         "L27": (1, 2, 5), "L81": (1, 2, 5, 14)}
"""Columns (1-based, Taguchi's numbering, which pyDOE3's tables follow) given to the first
factors; the other columns follow in table order. In L8, L16, L27 and L81 these are the
independent (base) columns: the others are their interaction columns, so the first k columns
would repeat settings (L27 with 3 factors: 9 distinct settings, each run 3 times). With
this order k factors get min(runs, levels^k) distinct settings; in L12 (not a regular
fraction) every 4 columns hold 11 distinct settings, and columns 1-5 only 11, 1-4 and 6 all
12."""
