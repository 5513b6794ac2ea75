"""Tests of swarm_des.shapes: loading, validation, angles, resampling, catalogue."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from swarm_des import shapes as S
from swarm_des.errors import ConfigError, DataFileError

PACKAGE_SHAPES = Path(S.__file__).resolve().parent / "data" / "shapes"  # shipped catalogue
LOOP_DATA = Path(__file__).resolve().parents[1] / "data" / "loop-data"  # tests/data


def regular(n: int) -> np.ndarray:
    """Regular CCW n-gon with side 1."""
    r = 0.5 / math.sin(math.pi / n)
    phi = 2 * math.pi * np.arange(n) / n
    return np.column_stack((r * np.cos(phi), r * np.sin(phi)))


def write_csv(path: Path, points: np.ndarray, header: str = "x,y") -> Path:
    lines = [header] + [f"{float(x)!r},{float(y)!r}" for x, y in np.asarray(points)]
    path.write_text("\n".join(lines) + "\n")
    return path


# ---- angles ----------------------------------------------------------------------------------


def test_interior_angles_square_and_reflex() -> None:
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    assert np.allclose(S.interior_angles(square), math.pi / 2)
    # an arrow head: node 2 is a reflex vertex (> pi)
    dart = np.array([[0, 0], [2, 1], [0, 2], [0.5, 1]], dtype=float)
    ang = S.interior_angles(dart)
    assert ang[3] > math.pi
    assert ang.sum() == pytest.approx(2 * math.pi)


def test_interior_angles_rounded_matches_exact() -> None:
    p = regular(30)
    assert np.allclose(S.interior_angles(p, decimals=6), S.interior_angles(p), atol=2e-3)


@pytest.mark.parametrize("n", [30, 100])
@pytest.mark.parametrize("name", S.CATALOGUE)
def test_catalogue_files_ccw_angle_sum(name: str, n: int) -> None:
    shape = S.catalogue_shape(name, n)
    assert shape.n == n
    assert shape.angles.sum() == pytest.approx((n - 2) * math.pi)
    assert np.allclose(S.side_lengths(shape.points), 1.0, atol=1e-8)
    assert S.find_self_intersection(shape.points) is None


def test_catalogue_angles_equal_file_angles_where_equilateral() -> None:
    raw = np.loadtxt(PACKAGE_SHAPES / "30-star.csv", delimiter=",", skiprows=1)
    assert np.allclose(S.catalogue_shape("star", 30).angles, S.interior_angles(raw), atol=1e-9)


def test_closing_edge_is_equalised() -> None:
    k = S.catalogue_shape("K", 30)
    sides = S.side_lengths(k.points)
    assert sides[-1] == pytest.approx(1.0, abs=1e-8)  # the stored file closes with 0.532


# ---- catalogue and resampling ----------------------------------------------------------------


def test_catalogue_name_case_insensitive_and_unknown() -> None:
    assert S.catalogue_shape("k", 30).name == "K"
    with pytest.raises(ConfigError, match="unknown catalogue name 'blob'"):
        S.catalogue_shape("blob", 30)


@pytest.mark.parametrize("n", [5, 12, 31, 64, 300])
def test_every_n_works(n: int) -> None:
    for name in S.CATALOGUE:
        shape = S.catalogue_shape(name, n)
        assert shape.n == n
        assert np.allclose(S.side_lengths(shape.points), 1.0, atol=1e-8)
        assert shape.angles.sum() == pytest.approx((n - 2) * math.pi)
        assert S.signed_area(shape.points) > 0


def test_resample_keeps_outline() -> None:
    square = S.catalogue_shape("square", 100)
    q = S.resample(square.points, 40)
    # 100 nodes have side 25 -> 40 nodes have side 10: same square scaled by 10/25
    assert np.ptp(q, axis=0) == pytest.approx([10.0, 10.0], abs=0.3)
    assert np.sort(S.interior_angles(q))[:4] == pytest.approx([math.pi / 2] * 4, abs=0.35)


def test_too_few_robots() -> None:
    with pytest.raises(ConfigError, match="robots: a loop needs >= 3"):
        S.catalogue_shape("star", 2)


def test_random_loop_is_simple_equilateral_and_seeded() -> None:
    a = S.random_loop(30, np.random.default_rng(1))
    b = S.random_loop(30, np.random.default_rng(1))
    c = S.random_loop(30, np.random.default_rng(2))
    assert np.array_equal(a.points, b.points)
    assert not np.allclose(a.points, c.points)
    assert S.find_self_intersection(a.points) is None
    assert np.allclose(S.side_lengths(a.points), 1.0, atol=1e-8)


# ---- loading and validation --------------------------------------------------------------------


def test_load_user_csv_scales_to_unit_side(tmp_path: Path) -> None:
    path = write_csv(tmp_path / "hexagon.csv", 3.0 * regular(6))
    shape = S.load_shape(path, robots=6)
    assert shape.name == "hexagon"
    assert np.allclose(S.side_lengths(shape.points), 1.0)
    assert np.allclose(shape.angles, 2 * math.pi / 3)


def test_explicit_closure_row_dropped(tmp_path: Path) -> None:
    p = regular(8)
    path = write_csv(tmp_path / "closed.csv", np.vstack((p, p[:1])))
    assert S.load_shape(path).n == 8


def test_wrong_count_and_resample(tmp_path: Path) -> None:
    path = write_csv(tmp_path / "oct.csv", regular(8))
    with pytest.raises(DataFileError, match=r"oct.csv:9: wrong count: the shape has 8 nodes"):
        S.load_shape(path, robots=12)
    assert S.load_shape(path, robots=12, resample_to_robots=True).n == 12
    assert S.get_shape(path, 12, resample_to_robots=True).n == 12


def test_clockwise_rejected(tmp_path: Path) -> None:
    path = write_csv(tmp_path / "cw.csv", regular(10)[::-1])
    with pytest.raises(DataFileError, match=r"cw.csv:2: clockwise loop .*reverse the rows"):
        S.load_shape(path)


def test_reference_clockwise_file_rejected() -> None:
    path = LOOP_DATA / "100-4.csv"
    with pytest.raises(DataFileError, match="100-4.csv:2: clockwise"):
        S.load_shape(path)


def test_self_intersecting_rejected(tmp_path: Path) -> None:
    bowtie = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], dtype=float) * [1.0, 1.0]
    # a figure eight with equal sides: a square whose last two nodes are swapped
    path = write_csv(tmp_path / "eight.csv", bowtie)
    with pytest.raises(DataFileError, match=r"eight.csv:\d+: (self-intersecting|unequal)"):
        S.load_shape(path, side_tolerance=0.5)
    p = regular(12)
    p[[3, 8]] = p[[8, 3]]
    path = write_csv(tmp_path / "tangle.csv", p)
    with pytest.raises(DataFileError, match=r"tangle.csv:\d+: self-intersecting loop: side"):
        S.load_shape(path, side_tolerance=10.0, closing_tolerance=10.0)


def test_unequal_sides_rejected_with_line(tmp_path: Path) -> None:
    p = regular(12)
    p[5] *= 1.3
    path = write_csv(tmp_path / "bumpy.csv", p)
    with pytest.raises(DataFileError, match=r"bumpy.csv:6: unequal sides: side 4->5"):
        S.load_shape(path)


def test_closing_edge_tolerance(tmp_path: Path) -> None:
    # K's reference file closes with 0.532: accepted by the wide closing tolerance ...
    assert S.load_shape(PACKAGE_SHAPES / "30-K.csv")
    # ... but not by a strict one
    with pytest.raises(DataFileError, match=r"30-K.csv:31: unequal sides: the closing side"):
        S.load_shape(S._catalogue_file("K", 30), closing_tolerance=0.05)


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("", r":1: empty shape file"),
        ("a,b\n0,0\n", r":1: expected the header 'x,y'"),
        ("x,y\n0,0\n1\n", r":3: expected two values"),
        ("x,y\n0,0\n1,zz\n", r":3: not a number"),
        ("x,y\n0,0\nnan,1\n", r":3: coordinates must be finite"),
        ("x,y\n0,0\n1,0\n", r":3: a loop needs >= 3 nodes"),
        ("x,y\n0,0\n0,0\n1,0\n", r":2: node 0 repeats node 1"),
    ],
)
def test_malformed_files(tmp_path: Path, text: str, pattern: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(DataFileError, match="bad.csv" + pattern):
        S.load_shape(path)


def test_missing_file_and_bad_spec(tmp_path: Path) -> None:
    with pytest.raises(DataFileError, match="nope.csv:0: cannot read"):
        S.get_shape(tmp_path / "nope.csv", 30)
    with pytest.raises(ConfigError, match="neither a catalogue name"):
        S.get_shape("blob", 30)


def test_shape_points_read_only() -> None:
    shape = S.catalogue_shape("circle", 30)
    with pytest.raises(ValueError):
        shape.points[0, 0] = 1.0
    assert shape.scaled(0.52)[1] - shape.scaled(0.52)[0] == pytest.approx(
        0.52 * (shape.points[1] - shape.points[0])
    )
