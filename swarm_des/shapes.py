"""Target loop shapes: loading, validation, interior angles, resampling and the catalogue.

A target shape is a closed, counter-clockwise, equilateral polygon of N nodes with side 1.0;
node k is role k. Only its interior angles are used by the robots (the size comes from the
simulation's spacing), so every shape returned here is *equalised*: all its sides are 1.0, and
its angles can therefore be formed exactly by a loop of equal sides.

The catalogue ships the 11 shapes of the reference for 30 and 100 robots
(``swarm_des/data/shapes``, see its README); any other robot count is served by resampling the
100-node file, so every N works.

Examples
--------
>>> from swarm_des.shapes import catalogue_shape
>>> star = catalogue_shape("star", 30)
>>> star.n, round(float(star.angles.sum() / 3.141592653589793), 6)
(30, 28.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from swarm_des.errors import ConfigError, DataFileError

__all__ = [
    "CATALOGUE",
    "Shape",
    "catalogue_names",
    "catalogue_shape",
    "equalise",
    "find_self_intersection",
    "get_shape",
    "interior_angles",
    "load_shape",
    "random_loop",
    "resample",
    "side_lengths",
    "signed_area",
]

#: The shape catalogue of the reference demos (demo_1 / demo_2), in their order.
CATALOGUE: tuple[str, ...] = (
    "airplane",
    "circle",
    "cross",
    "goblet",
    "hand",
    "K",
    "lamp",
    "square",
    "star",
    "triangle",
    "wrench",
)

#: Robot counts for which the catalogue stores a file; other counts are resampled.
_STORED_COUNTS = (30, 100)
#: Default relative tolerance on every side but the closing one.
SIDE_TOLERANCE = 0.05
#: Default relative tolerance on the closing edge (node N-1 to node 0). The catalogue's 30-K
#: closes with 0.532 (47 % short), so the closing edge gets a wider allowance; the polygon is
#: equalised afterwards, which spreads the defect over the nodes near the closure.
CLOSING_TOLERANCE = 0.5


# ---- geometry --------------------------------------------------------------------------------


def _as_points(points: np.ndarray) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
        raise ConfigError(f"points: expected an (N, 2) array with N >= 3, got shape {p.shape}")
    return p


def side_lengths(points: np.ndarray) -> np.ndarray:
    """Return the N side lengths of a closed polygon; side k joins node k to node k+1.

    Parameters
    ----------
    points : (N, 2) array_like
        Polygon nodes in loop order.

    Returns
    -------
    numpy.ndarray
        Shape (N,); the last entry is the closing edge (node N-1 to node 0).
    """
    p = _as_points(points)
    return np.hypot(*(np.roll(p, -1, axis=0) - p).T)


def signed_area(points: np.ndarray) -> float:
    """Return the signed area (shoelace formula): positive for a counter-clockwise polygon."""
    p = _as_points(points)
    q = np.roll(p, -1, axis=0)
    return 0.5 * float(np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]))


def interior_angles(points: np.ndarray, *, decimals: int | None = None) -> np.ndarray:
    """Return the interior angle at every node (the reference's convention).

    The angle at node i, with left neighbour l = i-1 and right neighbour r = i+1, is the
    angle swept counter-clockwise from the ray i->r to the ray i->l, in [0, 2*pi). For a
    simple counter-clockwise polygon the angles sum to (N-2)*pi.

    Parameters
    ----------
    points : (N, 2) array_like
        Polygon nodes in loop order.
    decimals : int, optional
        Round the cosine to this many decimals before ``acos``, as some reference files do.
        Default: exact (``atan2``).

    Returns
    -------
    numpy.ndarray
        Shape (N,), radians.

    Examples
    --------
    >>> import numpy as np
    >>> interior_angles(np.array([[0, 0], [1, 0], [1, 1], [0, 1]])).round(4).tolist()
    [1.5708, 1.5708, 1.5708, 1.5708]
    """
    p = _as_points(points)
    to_l = np.roll(p, 1, axis=0) - p
    to_r = np.roll(p, -1, axis=0) - p
    cross = to_r[:, 0] * to_l[:, 1] - to_r[:, 1] * to_l[:, 0]
    dot = np.sum(to_r * to_l, axis=1)
    if decimals is None:
        return np.mod(np.arctan2(cross, dot), 2.0 * math.pi)
    norm = np.hypot(*to_l.T) * np.hypot(*to_r.T)
    theta = np.arccos(np.clip(np.round(dot / norm, decimals), -1.0, 1.0))
    return np.where(cross < 0.0, 2.0 * math.pi - theta, theta)


def find_self_intersection(points: np.ndarray, *, eps: float = 1e-9) -> tuple[int, int] | None:
    """Return the first pair of non-adjacent sides (i, j), i < j, that touch or cross.

    Side k joins node k to node k+1 (mod N). Two sides meet when they cross properly or
    when an end of one lies within ``eps`` times the mean side of the other; the tolerance
    keeps collinear runs of nodes (the straight edges of a triangle or a star) from being
    reported because of rounding.

    Returns ``None`` for a simple polygon.
    """
    p = _as_points(points)
    n = len(p)
    tol = eps * float(np.mean(side_lengths(p)))
    a, b = p, np.roll(p, -1, axis=0)
    i, j = np.triu_indices(n, k=2)
    keep = ~((i == 0) & (j == n - 1))  # sides 0 and N-1 share node 0
    i, j = i[keep], j[keep]

    def orient(o: np.ndarray, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        # twice the signed triangle area divided by |s - o|: a signed distance of t
        e = s - o
        area = e[:, 0] * (t[:, 1] - o[:, 1]) - e[:, 1] * (t[:, 0] - o[:, 0])
        return area / np.maximum(np.hypot(e[:, 0], e[:, 1]), 1e-300)

    d1 = orient(a[i], b[i], a[j])
    d2 = orient(a[i], b[i], b[j])
    d3 = orient(a[j], b[j], a[i])
    d4 = orient(a[j], b[j], b[i])
    crossing = (
        (d1 * d2 < 0)
        & (d3 * d4 < 0)
        & (np.minimum.reduce([abs(d1), abs(d2), abs(d3), abs(d4)]) > tol)
    )
    touching = (
        (_point_segment_distance(a[j], a[i], b[i]) <= tol)
        | (_point_segment_distance(b[j], a[i], b[i]) <= tol)
        | (_point_segment_distance(a[i], a[j], b[j]) <= tol)
        | (_point_segment_distance(b[i], a[j], b[j]) <= tol)
    )
    hits = np.flatnonzero(crossing | touching)
    if hits.size == 0:
        return None
    return int(i[hits[0]]), int(j[hits[0]])


def _point_segment_distance(q: np.ndarray, s: np.ndarray, t: np.ndarray) -> np.ndarray:
    e = t - s
    u = np.clip(np.sum((q - s) * e, axis=1) / np.maximum(np.sum(e * e, axis=1), 1e-300), 0, 1)
    return np.hypot(*(s + u[:, None] * e - q).T)


def equalise(points: np.ndarray, *, tol: float = 1e-9, max_iter: int = 200_000) -> np.ndarray:
    """Return a nearby polygon whose sides all equal 1.0.

    Each sweep moves both ends of every side along it by half of the side's error (a Jacobi
    projection onto the constraints, as SHAKE does for bond lengths), so the polygon changes
    only where its sides are wrong.

    Parameters
    ----------
    points : (N, 2) array_like
        Polygon nodes; sides should already be close to 1.0.
    tol : float
        Stop when every side is within ``tol`` of 1.0.
    max_iter : int
        Upper bound on sweeps.

    Raises
    ------
    ConfigError
        If the sides do not converge (the polygon is too far from equilateral).
    """
    p = _as_points(points).copy()
    for _ in range(max_iter):
        e = np.roll(p, -1, axis=0) - p
        length = np.hypot(*e.T)
        err = length - 1.0
        if float(np.max(np.abs(err))) < tol:
            return p
        c = (0.5 * err / np.maximum(length, 1e-12))[:, None] * e
        p += 0.5 * (c - np.roll(c, 1, axis=0))
    raise ConfigError(f"equalise: sides did not converge to 1.0 within {max_iter} sweeps")


def resample(points: np.ndarray, n: int) -> np.ndarray:
    """Resample a closed polygon to ``n`` nodes with all sides 1.0 (scale changes).

    Node 0 stays where the source's node 0 is; the others are spread at equal arc length
    along the outline, then equalised, and the result is scaled to side 1.0.

    Parameters
    ----------
    points : (M, 2) array_like
        Source polygon, counter-clockwise.
    n : int
        Number of nodes wanted, at least 3.

    Returns
    -------
    numpy.ndarray
        Shape (n, 2).
    """
    if n < 3:
        raise ConfigError(f"resample: n must be >= 3, got {n}")
    p = _as_points(points)
    sides = side_lengths(p)
    cum = np.concatenate(([0.0], np.cumsum(sides)))
    s = np.arange(n) * (cum[-1] / n)
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(p) - 1)
    frac = (s - cum[k]) / np.maximum(sides[k], 1e-12)
    q = p[k] + frac[:, None] * (np.roll(p, -1, axis=0)[k] - p[k])
    q = q / float(np.mean(side_lengths(q)))
    return equalise(q)


# ---- the Shape record ------------------------------------------------------------------------


@dataclass(frozen=True)
class Shape:
    """A target loop: N nodes, counter-clockwise, all sides 1.0; node k is role k.

    Attributes
    ----------
    name : str
        Catalogue name or file stem.
    points : numpy.ndarray
        (N, 2) read-only node positions (side 1.0).
    source : str
        Where it came from (file path, ``catalogue:NNN-NAME``, ``resampled:...``).
    """

    name: str
    points: np.ndarray = field(repr=False)
    source: str = ""

    def __post_init__(self) -> None:
        pts = np.array(self.points, dtype=float)
        pts.setflags(write=False)
        object.__setattr__(self, "points", pts)

    @property
    def n(self) -> int:
        """Number of nodes (robots)."""
        return len(self.points)

    @property
    def angles(self) -> np.ndarray:
        """Interior angle at every node (radians); ``angles[k]`` is role k's target."""
        return interior_angles(self.points)

    def scaled(self, spacing: float) -> np.ndarray:
        """Node positions for loop side ``spacing`` (a new writable array)."""
        return np.array(self.points) * spacing


# ---- loading and validation ------------------------------------------------------------------


def _parse_csv(path: Path) -> tuple[np.ndarray, list[int]]:
    """Read ``x,y`` rows; returns the points and the 1-based line number of each row."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise DataFileError(f"{path}:0: cannot read shape file: {exc.strerror or exc}") from exc
    rows: list[tuple[float, float]] = []
    lines: list[int] = []
    header_seen = False
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if not header_seen:
            if line.replace(" ", "").lower() != "x,y":
                raise DataFileError(f"{path}:{lineno}: expected the header 'x,y', got {line!r}")
            header_seen = True
            continue
        parts = [part.strip() for part in line.split(",")]
        if len(parts) != 2:
            raise DataFileError(f"{path}:{lineno}: expected two values 'x,y', got {line!r}")
        try:
            x, y = float(parts[0]), float(parts[1])
        except ValueError:
            raise DataFileError(f"{path}:{lineno}: not a number in {line!r}") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise DataFileError(f"{path}:{lineno}: coordinates must be finite, got {line!r}")
        rows.append((x, y))
        lines.append(lineno)
    if not header_seen:
        raise DataFileError(f"{path}:1: empty shape file (expected the header 'x,y')")
    return np.array(rows, dtype=float).reshape(-1, 2), lines


def _validate(
    p: np.ndarray,
    lines: list[int],
    path: Path,
    side_tolerance: float,
    closing_tolerance: float,
) -> np.ndarray:
    """Check a loaded polygon; returns it scaled to a median side of 1.0."""
    n = len(p)
    if n < 3:
        raise DataFileError(f"{path}:{lines[-1] if lines else 1}: a loop needs >= 3 nodes, got {n}")
    sides = side_lengths(p)
    if float(sides.min()) <= 0.0:
        k = int(np.argmin(sides))
        raise DataFileError(f"{path}:{lines[k]}: node {k} repeats node {(k + 1) % n}")
    p = p / float(np.median(sides))
    sides = side_lengths(p)
    bad = np.flatnonzero(np.abs(sides[:-1] - 1.0) > side_tolerance)
    if bad.size:
        k = int(bad[0])
        raise DataFileError(
            f"{path}:{lines[k]}: unequal sides: side {k}->{k + 1} is {sides[k]:.4f} times "
            f"the median side (tolerance {side_tolerance:g}); a target loop must be equilateral"
        )
    if abs(sides[-1] - 1.0) > closing_tolerance:
        raise DataFileError(
            f"{path}:{lines[-1]}: unequal sides: the closing side {n - 1}->0 is "
            f"{sides[-1]:.4f} times the median side (tolerance {closing_tolerance:g})"
        )
    hit = find_self_intersection(p)
    if hit is not None:
        i, j = hit
        raise DataFileError(
            f"{path}:{lines[i]}: self-intersecting loop: side {i}->{(i + 1) % n} (line "
            f"{lines[i]}) meets side {j}->{(j + 1) % n} (line {lines[j]})"
        )
    if signed_area(p) <= 0.0:
        raise DataFileError(
            f"{path}:{lines[0]}: clockwise loop (signed area {signed_area(p):.4g}); nodes "
            "must run counter-clockwise: reverse the rows"
        )
    return p


def load_shape(
    path: str | Path,
    *,
    robots: int | None = None,
    resample_to_robots: bool = False,
    side_tolerance: float = SIDE_TOLERANCE,
    closing_tolerance: float = CLOSING_TOLERANCE,
    name: str | None = None,
) -> Shape:
    """Load and validate a target loop from a CSV file (header ``x,y``, one row per node).

    Blank lines and lines starting with ``#`` are ignored. A last row equal to the first is
    taken as an explicit closure and dropped (the loop is always closed implicitly).

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file.
    robots : int, optional
        Expected number of nodes. A different count is an error unless
        ``resample_to_robots`` is true.
    resample_to_robots : bool
        Resample the shape to ``robots`` nodes instead of rejecting the count.
    side_tolerance : float
        Allowed relative deviation of every side but the closing one from the median side.
    closing_tolerance : float
        Allowed relative deviation of the closing side (node N-1 to node 0).
    name : str, optional
        Name of the shape; default: the file stem.

    Returns
    -------
    Shape
        Equalised (all sides 1.0) and validated.

    Raises
    ------
    DataFileError
        Malformed file, too few nodes, wrong count, unequal sides, self-intersecting or
        clockwise loop; the message starts with ``path:line:``.
    """
    path = Path(path)
    p, lines = _parse_csv(path)
    if len(p) > 3 and np.array_equal(p[0], p[-1]):
        p, lines = p[:-1], lines[:-1]
    p = _validate(p, lines, path, side_tolerance, closing_tolerance)
    label = name if name is not None else path.stem
    if robots is not None and robots != len(p):
        if not resample_to_robots:
            raise DataFileError(
                f"{path}:{lines[-1]}: wrong count: the shape has {len(p)} nodes but there are "
                f"{robots} robots (resample it, e.g. with --resample)"
            )
        return _resampled(p, robots, label, f"resampled:{path}")
    try:
        q = equalise(p)
    except ConfigError:
        raise DataFileError(f"{path}:{lines[0]}: cannot make the sides equal") from None
    _check_result(q, label, path)
    return Shape(label, q, str(path))


def _check_result(q: np.ndarray, label: str, origin: object) -> None:
    if find_self_intersection(q) is not None or signed_area(q) <= 0.0:
        raise ConfigError(
            f"shape {label!r} ({origin}): equalising or resampling to {len(q)} nodes made the "
            "loop self-intersect; use more robots or another shape"
        )


def _resampled(p: np.ndarray, n: int, label: str, source: str) -> Shape:
    q = resample(p, n)
    _check_result(q, label, source)
    return Shape(label, q, source)


# ---- catalogue -------------------------------------------------------------------------------


def catalogue_names() -> tuple[str, ...]:
    """Return the 11 catalogue shape names."""
    return CATALOGUE


def _catalogue_file(name: str, count: int) -> Path:
    ref = resources.files("swarm_des.data").joinpath("shapes", f"{count}-{name}.csv")
    return Path(str(ref))


def catalogue_shape(name: str, robots: int) -> Shape:
    """Return catalogue shape ``name`` for ``robots`` robots.

    Counts 30 and 100 use the stored files; any other count (>= 3) resamples the 100-node
    file (or the 30-node one below 30 robots, whose outline is coarser but closer in detail
    to what few robots can draw).

    Raises
    ------
    ConfigError
        Unknown name, fewer than 3 robots, or too few robots to draw the shape without
        self-intersection.
    """
    match = {c.lower(): c for c in CATALOGUE}.get(str(name).lower())
    if match is None:
        raise ConfigError(
            f"shape: unknown catalogue name {name!r}; expected one of {', '.join(CATALOGUE)}"
        )
    if robots < 3:
        raise ConfigError(f"robots: a loop needs >= 3 robots, got {robots}")
    if robots in _STORED_COUNTS:
        return load_shape(_catalogue_file(match, robots), robots=robots, name=match)
    base = load_shape(_catalogue_file(match, 100), name=match)
    return _resampled(base.points, robots, match, f"resampled:catalogue:100-{match}")


def get_shape(spec: str | Path, robots: int, *, resample_to_robots: bool = False) -> Shape:
    """Return a shape from a catalogue name or a CSV path.

    Parameters
    ----------
    spec : str or pathlib.Path
        A catalogue name (case-insensitive) or the path of a CSV file.
    robots : int
        Number of robots (nodes).
    resample_to_robots : bool
        For a CSV with another node count, resample instead of raising.
    """
    text = str(spec)
    if text.lower() in {c.lower() for c in CATALOGUE} and not Path(text).exists():
        return catalogue_shape(text, robots)
    if not text.lower().endswith(".csv") and not Path(text).exists():
        raise ConfigError(
            f"shape: {text!r} is neither a catalogue name ({', '.join(CATALOGUE)}) nor a CSV file"
        )
    return load_shape(text, robots=robots, resample_to_robots=resample_to_robots)


# ---- random loops ----------------------------------------------------------------------------


def random_loop(
    n: int, rng: np.random.Generator, *, roughness: float = 0.3, modes: int = 4
) -> Shape:
    """Return a random simple, counter-clockwise, equilateral loop of ``n`` nodes (side 1).

    The outline is a star-shaped curve r(phi) = 1 + sum_k a_k cos(k phi + b_k), k = 2..modes+1,
    with random amplitudes whose sum is at most ``roughness`` (< 1 keeps r > 0), resampled
    to equal sides. Node 0 is at a random place on it.

    Parameters
    ----------
    n : int
        Number of nodes, >= 3.
    rng : numpy.random.Generator
        Source of randomness.
    roughness : float
        Total relative amplitude of the bumps, in [0, 1).
    modes : int
        Number of Fourier modes.
    """
    if not 0.0 <= roughness < 1.0:
        raise ConfigError(f"roughness: must be in [0, 1), got {roughness}")
    for _ in range(100):
        amp = rng.dirichlet(np.ones(modes)) * roughness * rng.uniform(0.5, 1.0)
        phase = rng.uniform(0.0, 2.0 * math.pi, modes)
        phi = np.linspace(0.0, 2.0 * math.pi, max(8 * n, 400), endpoint=False)
        phi = phi + rng.uniform(0.0, 2.0 * math.pi)
        k = np.arange(2, modes + 2)
        r = 1.0 + np.sum(amp[:, None] * np.cos(k[:, None] * phi[None, :] + phase[:, None]), 0)
        outline = np.column_stack((r * np.cos(phi), r * np.sin(phi)))
        q = resample(outline, n)
        if find_self_intersection(q) is None and signed_area(q) > 0.0:
            return Shape("random", q, "random")
    raise ConfigError(f"random_loop: could not draw a simple loop of {n} nodes")  # pragma: no cover
