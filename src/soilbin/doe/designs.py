"""Experimental designs in coded units, in standard order and in a seeded run order.

Each function returns a :class:`Design`: the coded settings in *standard order* (the
order Design-Expert lists as "Std"), the kind of each point (factorial, axial, edge, centre,
...), and a run order. The point sets come from pyDOE3; this module puts them in
Design-Expert's standard order (two-level factorial parts in Yates order, the first factor
changing fastest; centre points last), attaches the factors, and randomises.

Examples
--------
>>> from soilbin.doe.factors import Factor
>>> abc = [Factor(name=n, low=-1.0, high=1.0) for n in "ABC"]
>>> d = box_behnken(abc, center_points=5)
>>> d.run_count, d.coded[:2].tolist()
(17, [[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0]])
"""

from __future__ import annotations

import csv
import io
import itertools
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

import numpy as np

from soilbin.atomic import write_text_atomic
from soilbin.doe.factors import Factor, to_actual
from soilbin.doe.orthogonal_arrays import TAGUCHI_ARRAYS
from soilbin.errors import InputError

__all__ = [
    "Design",
    "box_behnken",
    "central_composite",
    "fractional_factorial",
    "full_factorial",
    "latin_hypercube",
    "plackett_burman",
    "taguchi",
    "write_design_csv",
]

DesignKind = Literal["box-behnken", "central-composite", "full-factorial",
                     "fractional-factorial", "plackett-burman", "taguchi", "latin-hypercube"]


@dataclass(frozen=True, eq=False)
class Design:
    """An experimental design.

    Attributes
    ----------
    kind : str
        Design family, e.g. ``"box-behnken"``.
    factors : tuple of Factor, length k
        The factors, one per column.
    coded : ndarray of shape (n, k)
        Coded settings in standard order (row i is standard-order run i + 1).
    point_types : tuple of str, length n
        Kind of each point: ``"factorial"``, ``"axial"``, ``"edge"``, ``"center"``,
        ``"array"`` (orthogonal arrays, Plackett-Burman) or ``"space-filling"``.
    run_order : ndarray of int, shape (n,)
        ``run_order[i]`` is the (1-based) run number of standard-order point i.
        Equal to ``1..n`` until :meth:`randomized` is called.
    seed : int or None
        Seed of the randomisation, or ``None`` for standard order.
    """

    kind: str
    factors: tuple[Factor, ...]
    coded: np.ndarray
    point_types: tuple[str, ...]
    run_order: np.ndarray
    seed: int | None = None

    @property
    def run_count(self) -> int:
        """Number of runs n."""
        return int(self.coded.shape[0])

    @property
    def factor_names(self) -> tuple[str, ...]:
        """Names of the factors, in column order."""
        return tuple(f.name for f in self.factors)

    @property
    def actual(self) -> np.ndarray:
        """Actual settings, ndarray of shape (n, k), each column in its factor's unit."""
        return to_actual(self.factors, self.coded)

    def randomized(self, *, seed: int) -> Design:
        """Return the same design with a seeded random run order.

        Parameters
        ----------
        seed : int
            Seed of ``numpy.random.default_rng``; the same seed gives the same order.
        """
        order = np.random.default_rng(seed).permutation(self.run_count) + 1
        return replace(self, run_order=order, seed=int(seed))

    def in_run_order(self) -> np.ndarray:
        """Standard-order indices (0-based) sorted by run number, shape (n,)."""
        return np.argsort(self.run_order, kind="stable")

    def to_csv(self, *, coded: bool = False, by_run: bool = True) -> str:
        """CSV text: ``std_order``, ``run_order``, ``point_type``, then one column per factor.

        Parameters
        ----------
        coded : bool
            Write coded values instead of actual ones.
        by_run : bool
            List the rows in run order (as the experimenter runs them) instead of
            standard order.
        """
        values = self.coded if coded else self.actual
        rows = self.in_run_order() if by_run else np.arange(self.run_count)
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(["std_order", "run_order", "point_type", *self.factor_names])
        for i in rows:
            writer.writerow([i + 1, int(self.run_order[i]), self.point_types[i],
                             *(f"{v:.10g}" for v in values[i])])
        return buffer.getvalue()


def write_design_csv(design: Design, path: str | Path, *, coded: bool = False,
                     by_run: bool = True) -> Path:
    """Write ``design`` as CSV (see :meth:`Design.to_csv`), atomically.

    Returns
    -------
    Path
        The written file.
    """
    return write_text_atomic(path, design.to_csv(coded=coded, by_run=by_run))


def _make(kind: str, factors: Sequence[Factor], coded: np.ndarray,
          point_types: Sequence[str]) -> Design:
    coded = np.asarray(coded, dtype=float) + 0.0  # + 0.0 turns -0.0 into 0.0
    n = coded.shape[0]
    return Design(kind=kind, factors=tuple(factors), coded=coded,
                  point_types=tuple(point_types), run_order=np.arange(1, n + 1))


def _check_factors(factors: Sequence[Factor], *, minimum: int, kind: str,
                   maximum: int | None = None) -> int:
    k = len(factors)
    if k < minimum or (maximum is not None and k > maximum):
        allowed = f"{minimum}..{maximum}" if maximum is not None else f"at least {minimum}"
        raise InputError(f"a {kind} design needs {allowed} factors; got {k}")
    names = [f.name for f in factors]
    if len(set(names)) != k:
        raise InputError(f"factor names must be unique; got {', '.join(names)}")
    return k


def _check_count(value: int, name: str, *, minimum: int = 0) -> int:
    if int(value) != value or value < minimum:
        raise InputError(f"{name} = {value!r}: must be an integer >= {minimum}")
    return int(value)


def _yates(points: np.ndarray) -> np.ndarray:
    """Sort two-level points so that the first column changes fastest (Yates order)."""
    return points[np.lexsort(points.T)] if points.size else points


def _yates_base(points: np.ndarray) -> np.ndarray:
    """Yates order of a 2^(k-p) fraction, keyed on its base factors (the first k-p columns).

    The fraction's first ``m = log2(runs)`` columns are its base factors (a full 2^m
    factorial) in pyDOE3; if they are not, the points are returned unchanged.
    """
    m = int(round(np.log2(points.shape[0])))
    base = points[:, :m]
    if len({tuple(r) for r in base}) != points.shape[0]:
        return points
    return points[np.lexsort(base.T)]


def box_behnken(factors: Sequence[Factor], *, center_points: int = 5) -> Design:
    """Box-Behnken design.

    Parameters
    ----------
    factors : sequence of Factor, 3 or more
        The factors.
    center_points : int
        Number of centre points (Design-Expert's default for 3 factors is 5, giving 17 runs).

    Returns
    -------
    Design
        Edge midpoints (each pair of factors at ±1, the others at 0), pair by pair in the
        order AB, AC, BC, ..., each pair in Yates order, then the centre points.
    """
    import pyDOE3

    k = _check_factors(factors, minimum=3, kind="Box-Behnken")
    center_points = _check_count(center_points, "center_points")
    edges = pyDOE3.bbdesign(k, center=0)
    blocks = []
    # pyDOE3 lists the pairs in the order (0,1), (0,2), ..., each as a 2^2 block; regroup
    # the rows by their non-zero columns so every block is put in Yates order.
    for pair in itertools.combinations(range(k), 2):
        mask = np.all((edges != 0) == np.isin(np.arange(k), pair), axis=1)
        blocks.append(_yates(edges[mask]))
    edges = np.vstack(blocks)
    coded = np.vstack([edges, np.zeros((center_points, k))])
    return _make("box-behnken", factors, coded,
                 ["edge"] * len(edges) + ["center"] * center_points)


def central_composite(factors: Sequence[Factor], *,
                      face: Literal["faced", "rotatable", "inscribed"] = "faced",
                      center_points: int = 6) -> Design:
    """Central composite design: a 2^k factorial, 2k axial points and centre points.

    Parameters
    ----------
    factors : sequence of Factor, 2 or more
        The factors.
    face : {"faced", "rotatable", "inscribed"}
        ``"faced"``: axial points at ±1 (three levels per factor, stays in the box).
        ``"rotatable"``: axial points at ±alpha with alpha = (2^k)^(1/4), outside the
        low..high range (circumscribed). ``"inscribed"``: the rotatable design scaled so
        the axial points sit at ±1.
    center_points : int
        Number of centre points.

    Returns
    -------
    Design
        Factorial points (Yates order), axial points (−alpha, +alpha for each factor in
        turn), centre points.
    """
    import pyDOE3

    k = _check_factors(factors, minimum=2, kind="central composite")
    center_points = _check_count(center_points, "center_points")
    pyface = {"faced": "ccf", "rotatable": "ccc", "inscribed": "cci"}.get(face)
    if pyface is None:
        raise InputError(f"face = {face!r}: allowed are 'faced', 'rotatable', 'inscribed'")
    points = pyDOE3.ccdesign(k, center=(0, 0), alpha="rotatable", face=pyface)
    n_fact = 2 ** k
    factorial, axial = points[:n_fact], points[n_fact:n_fact + 2 * k]
    coded = np.vstack([_yates(factorial), axial, np.zeros((center_points, k))])
    return _make("central-composite", factors, coded,
                 ["factorial"] * n_fact + ["axial"] * (2 * k) + ["center"] * center_points)


def full_factorial(factors: Sequence[Factor], *, levels: int = 2,
                   center_points: int = 0) -> Design:
    """Full factorial design with 2 or 3 levels per factor.

    Parameters
    ----------
    factors : sequence of Factor, 1 or more
        The factors.
    levels : {2, 3}
        Levels per factor: 2 gives ±1, 3 gives −1 / 0 / +1.
    center_points : int
        Extra centre points added after the factorial points.

    Returns
    -------
    Design
        ``levels^k`` points in standard order (first factor fastest), then centre points.
    """
    import pyDOE3

    k = _check_factors(factors, minimum=1, kind="full factorial")
    if levels not in (2, 3):
        raise InputError(f"levels = {levels!r}: allowed are 2 and 3")
    center_points = _check_count(center_points, "center_points")
    grid = pyDOE3.fullfact([levels] * k)  # first column fastest, values 0..levels-1
    grid = grid * (2.0 / (levels - 1)) - 1.0
    coded = np.vstack([grid, np.zeros((center_points, k))])
    return _make("full-factorial", factors, coded,
                 ["factorial"] * len(grid) + ["center"] * center_points)


def fractional_factorial(factors: Sequence[Factor], *, generators: str | None = None,
                         resolution: int | None = None, center_points: int = 0) -> Design:
    """Two-level fractional factorial design.

    Parameters
    ----------
    factors : sequence of Factor, 3 or more
        The factors.
    generators : str, optional
        pyDOE3 generator string, one word per factor, e.g. ``"a b c ab"`` (D = AB).
    resolution : int, optional
        Smallest design of this resolution (used when ``generators`` is not given;
        default III).
    center_points : int
        Centre points added at the end.

    Returns
    -------
    Design
        The fraction in Yates order of its base factors, then centre points.
    """
    import pyDOE3

    k = _check_factors(factors, minimum=3, kind="fractional factorial")
    center_points = _check_count(center_points, "center_points")
    try:
        if generators is not None:
            words = generators.split()
            if len(words) != k:
                raise InputError(f"generators {generators!r} has {len(words)} words; "
                                 f"expected one per factor ({k})")
            points = pyDOE3.fracfact(generators)
        else:
            points = pyDOE3.fracfact_by_res(k, 3 if resolution is None else resolution)
    except ValueError as exc:
        raise InputError(f"fractional factorial for {k} factors "
                         f"(generators={generators!r}, resolution={resolution!r}): {exc}"
                         ) from None
    coded = np.vstack([_yates_base(points), np.zeros((center_points, k))])
    return _make("fractional-factorial", factors, coded,
                 ["factorial"] * len(points) + ["center"] * center_points)


def plackett_burman(factors: Sequence[Factor]) -> Design:
    """Plackett-Burman screening design (runs: the next multiple of 4 above k).

    Parameters
    ----------
    factors : sequence of Factor, 2 or more
        The factors.
    """
    import pyDOE3

    _check_factors(factors, minimum=2, kind="Plackett-Burman")
    points = pyDOE3.pbdesign(len(factors))
    return _make("plackett-burman", factors, points, ["array"] * len(points))


def taguchi(factors: Sequence[Factor], *, array: str = "L9") -> Design:
    """Taguchi orthogonal-array design.

    Parameters
    ----------
    factors : sequence of Factor
        The factors; at most as many as the array has columns (L9: 4).
    array : str
        ``"L4"``, ``"L8"``, ``"L9"``, ``"L12"``, ``"L16"``, ``"L27"`` or ``"L81"``. Two-level
        arrays use the levels ±1, three-level arrays −1 / 0 / +1.

    Returns
    -------
    Design
        The first k columns of the array (for L27, its three-level columns).
    """
    import pyDOE3

    name = TAGUCHI_ARRAYS.get(array.upper())
    if name is None:
        raise InputError(f"array = {array!r}: allowed are {', '.join(TAGUCHI_ARRAYS)}")
    table = np.asarray(pyDOE3.get_orthogonal_array(name), dtype=float)
    if name.startswith("L27"):
        table = table[:, 1:]  # drop the two-level column: keep the 3^12 part
    k = _check_factors(factors, minimum=1, kind=f"Taguchi {array}", maximum=table.shape[1])
    table = table[:, :k]
    levels = table.max(axis=0, keepdims=True)
    coded = table * (2.0 / levels) - 1.0
    return _make("taguchi", factors, coded, ["array"] * len(coded))


def latin_hypercube(factors: Sequence[Factor], *, samples: int, seed: int,
                    criterion: Literal["random", "center", "maximin", "correlation"]
                    = "maximin") -> Design:
    """Latin hypercube sample of the coded box [−1, 1]^k.

    Parameters
    ----------
    factors : sequence of Factor, 1 or more
        The factors.
    samples : int
        Number of runs n (>= 2).
    seed : int
        Seed; the same seed gives the same points.
    criterion : {"random", "center", "maximin", "correlation"}
        pyDOE3 space-filling criterion.
    """
    import pyDOE3

    _check_factors(factors, minimum=1, kind="Latin hypercube")
    samples = _check_count(samples, "samples", minimum=2)
    if criterion not in ("random", "center", "maximin", "correlation"):
        raise InputError(f"criterion = {criterion!r}: allowed are random, center, maximin, "
                         "correlation")
    unit = pyDOE3.lhs(len(factors), samples=samples,
                      criterion=None if criterion == "random" else criterion, seed=int(seed))
    design = _make("latin-hypercube", factors, 2.0 * unit - 1.0, ["space-filling"] * samples)
    return replace(design, seed=int(seed))
