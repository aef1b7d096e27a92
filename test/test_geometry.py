"""core.geometry, core.space, core.maps, scenario.nav2_map: areas, wall segments, occupancy
grids and Nav2 map files."""
from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

from ped_sim_ros.core.geometry import Area, point_in_polygon, polygon_segments, polyline_segments
from ped_sim_ros.core.maps import MapError, OccupancyMap
from ped_sim_ros.scenario.nav2_map import image_to_occupancy, load_nav2_map, save_nav2_map
from ped_sim_ros.core.space import nearest_on_segments, segments_intersect
from ped_sim_ros.core.spec import SpecError
from ped_sim_ros.scenario import bundled

L_SHAPE = [[0, 0], [4, 0], [4, 1], [1, 1], [1, 3], [0, 3]]   # area 4 + 2 = 6


# --------------------------------------------------------------------------- areas
def test_from_spec_each_kind_and_round_trip():
    specs = [{"rect": [0, 1, 2, 3]}, {"circle": [1, 1, 0.5]}, {"point": [2, 3]},
             {"polygon": L_SHAPE}]
    for spec in specs:
        a = Area.from_spec(spec)
        assert a.kind == next(iter(spec))
        assert Area.from_spec(a.to_dict()) == a
    assert Area.from_spec({"rect": [0, 1, 2, 3]}).bbox == (0.0, 1.0, 2.0, 3.0)
    assert Area.from_spec({"polygon": L_SHAPE}).area == pytest.approx(6.0)
    assert Area.circle(0, 0, 2).area == pytest.approx(4 * math.pi)


@pytest.mark.parametrize("spec, message", [
    ({"rect": [5, 1, 2, 9]},
     "rect: expected [x0, y0, x1, y1] with x0 < x1 and y0 < y1, got [5.0, 1.0, 2.0, 9.0]"),
    ({"rect": [0, 0, 1]}, "rect: expected 4 numbers [x0, y0, x1, y1], got 3 values [0, 0, 1]"),
    ({"rect": [0, 0, float("nan"), 1]},
     "rect: expected finite 4 numbers [x0, y0, x1, y1], got [0, 0, .nan, 1]"),
    ({"circle": [0, 0, 0]}, "circle: expected [x, y, r] with radius r > 0, got [0.0, 0.0, 0.0]"),
    ({"point": [1, "a"]}, "point: expected 2 numbers [x, y], got [1, 'a']"),
    ({"polygon": [[0, 0], [1, 1]]}, "polygon: expected a list of at least 3 vertices"),
    ({"polygon": [[0, 0], [2, 2], [2, 0], [0, 2]]},
     "polygon: expected a simple polygon (edges must not cross), got edges 0 and 2 crossing"),
    ({"polygon": [[0, 0], [1, 1], [2, 2]]}, "polygon: expected vertices enclosing a non-zero"),
    ({"box": [0, 0, 1, 1]}, "expected an area: one of {rect: [x0, y0, x1, y1]}"),
    ([0, 0, 1, 1], "got a list [0, 0, 1, 1]"),
])
def test_bad_area_specs_say_what_was_expected(spec, message):
    with pytest.raises(SpecError) as e:
        Area.from_spec(spec)
    assert message in str(e.value)
    assert "\n" not in str(e.value)


def test_contains_each_kind():
    r = Area.rect(0, 0, 2, 1)
    assert r.contains([[1, 0.5], [2, 1], [2.01, 0.5], [-0.01, 0]]).tolist() == [
        True, True, False, False]
    c = Area.circle(1, 1, 1)
    assert c.contains([[1, 1], [2, 1], [1.8, 1.8]]).tolist() == [True, True, False]
    p = Area.point(3, 4)
    assert p.contains([[3, 4], [3, 4.0001]]).tolist() == [True, False]
    poly = Area.polygon(L_SHAPE)
    # (2, 2) lies in the notch of the L, outside; the boundary counts as inside
    assert poly.contains([[0.5, 2.5], [3, 0.5], [2, 2], [4, 0.5], [1, 2]]).tolist() == [
        True, True, False, True, True]


def test_centres():
    assert Area.rect(0, 0, 2, 4).center.tolist() == [1, 2]
    assert Area.circle(3, 4, 1).center.tolist() == [3, 4]
    # L-shape centroid: (4*(2, 0.5) + 2*(0.5, 2)) / 6
    np.testing.assert_allclose(Area.polygon(L_SHAPE).center, [9 / 6, 6 / 6])


def test_nearest_point_examples():
    r = Area.rect(0, 0, 2, 1)
    np.testing.assert_allclose(r.nearest_point([[3, 3], [1, 0.5], [-1, 0.5]]),
                               [[2, 1], [1, 0.5], [0, 0.5]])
    c = Area.circle(0, 0, 1)
    np.testing.assert_allclose(c.nearest_point([[3, 0], [0, -0.5]]), [[1, 0], [0, -0.5]])
    p = Area.point(1, 2)
    np.testing.assert_allclose(p.nearest_point([[5, 5], [0, 0]]), [[1, 2], [1, 2]])
    poly = Area.polygon(L_SHAPE)
    # from inside the notch the nearest boundary point is on the inner corner's edges
    np.testing.assert_allclose(poly.nearest_point([[2, 1.2], [1.2, 2]]), [[2, 1], [1, 2]])
    assert poly.distance([[2, 1.2]])[0] == pytest.approx(0.2)


coord = st.floats(-50, 50, allow_nan=False, allow_infinity=False)
size = st.floats(0.05, 20, allow_nan=False, allow_infinity=False)


@st.composite
def areas(draw):
    kind = draw(st.sampled_from(["rect", "circle", "polygon"]))
    x, y = draw(coord), draw(coord)
    if kind == "rect":
        return Area.rect(x, y, x + draw(size), y + draw(size))
    if kind == "circle":
        return Area.circle(x, y, draw(size))
    # a star-shaped polygon: sorted angles, positive radii -> always simple
    k = draw(st.integers(3, 9))
    ang = np.sort(np.array(draw(st.lists(st.floats(0, 2 * np.pi - 1e-3), min_size=k,
                                         max_size=k, unique=True))))
    if np.min(np.diff(np.r_[ang, ang[0] + 2 * np.pi])) < 0.05:
        ang = np.linspace(0, 2 * np.pi, k, endpoint=False)
    rad = np.array(draw(st.lists(size, min_size=k, max_size=k)))
    pts = np.stack([x + rad * np.cos(ang), y + rad * np.sin(ang)], 1)
    try:
        return Area.polygon(pts)
    except SpecError:  # a degenerate draw (collinear star); use the regular polygon
        ang = np.linspace(0, 2 * np.pi, k, endpoint=False)
        return Area.polygon(np.stack([x + np.cos(ang), y + np.sin(ang)], 1))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(areas(), st.integers(0, 2**32 - 1))
def test_samples_lie_inside(area, seed):
    pts = area.sample(np.random.default_rng(seed), 200)
    assert pts.shape == (200, 2)
    assert area.contains(pts).all()
    x0, y0, x1, y1 = area.bbox
    assert (pts[:, 0] >= x0).all() and (pts[:, 0] <= x1).all()
    assert (pts[:, 1] >= y0).all() and (pts[:, 1] <= y1).all()


@settings(max_examples=60, deadline=None)
@given(areas(), st.lists(st.tuples(coord, coord), min_size=1, max_size=20))
def test_nearest_point_is_in_area_and_no_farther_than_any_boundary_point(area, pts):
    p = np.array(pts, dtype=float)
    q = area.nearest_point(p)
    inside = area.contains(p)
    np.testing.assert_array_equal(q[inside], p[inside])   # inside points stay put
    d = np.hypot(*(p - q).T)
    # the projection is in the area (within rounding) ...
    assert (area.distance(q) <= 1e-9 * (1 + np.abs(q).max())).all()
    # ... and at least as close as a dense sample of the boundary (circle: exact polygon
    # of 4000 points, whose chord error r(1 - cos(pi/4000)) is below 1e-6 r)
    if area.kind == "circle":
        cx, cy, r = area.coords
        a = np.linspace(0, 2 * np.pi, 4000, endpoint=False)
        boundary = np.stack([cx + r * np.cos(a), cy + r * np.sin(a)], 1)
        slack = 1e-6 * r + 1e-9
    else:
        segs = area.segments()
        t = np.linspace(0, 1, 200)[:, None, None]
        boundary = (segs[None, :, :2] + t * (segs[None, :, 2:] - segs[None, :, :2])).reshape(-1, 2)
        slack = 1e-9
    brute = np.min(np.hypot(p[:, None, 0] - boundary[None, :, 0],
                            p[:, None, 1] - boundary[None, :, 1]), axis=1)
    assert (d[~inside] <= brute[~inside] + slack).all()


def test_rect_and_polygon_samples_are_uniform():
    rng = np.random.default_rng(7)
    n = 40000
    poly = Area.polygon(L_SHAPE)
    pts = poly.sample(rng, n)
    # the L's foot [0,4]x[0,1] has 4/6 of the area: binomial sd sqrt(p(1-p)/n) = 0.0024,
    # so 0.01 is > 4 sd
    foot = np.mean(pts[:, 1] <= 1)
    assert abs(foot - 4 / 6) < 0.01
    r = Area.rect(2, 3, 6, 4)
    q = r.sample(rng, n)
    # mean of U(2, 6) has sd 4/sqrt(12 n) = 0.0058; 0.03 is > 5 sd
    assert abs(q[:, 0].mean() - 4) < 0.03 and abs(q[:, 1].mean() - 3.5) < 0.01
    c = Area.circle(0, 0, 2)
    s = c.sample(rng, n)
    # uniform in area: P(r < 1) = 1/4 (sd 0.0022)
    assert abs(np.mean(np.hypot(*s.T) < 1) - 0.25) < 0.01


def test_sample_is_reproducible_from_the_seed():
    a = Area.polygon(L_SHAPE)
    np.testing.assert_array_equal(a.sample(np.random.default_rng(3), 50),
                                  a.sample(np.random.default_rng(3), 50))
    assert Area.point(1, 2).sample(np.random.default_rng(0), 3).tolist() == [[1, 2]] * 3


# --------------------------------------------------------------------------- segments
def test_polyline_and_polygon_segments():
    line = polyline_segments([[0, 0], [1, 0], [1, 1]])
    assert line.tolist() == [[0, 0, 1, 0], [1, 0, 1, 1]]
    sq = polygon_segments([[0, 0], [1, 0], [1, 1], [0, 1]])
    assert sq.shape == (4, 4) and sq[-1].tolist() == [0, 1, 0, 0]
    # a repeated closing vertex does not add a zero-length edge
    assert polygon_segments([[0, 0], [1, 0], [1, 1], [0, 0]]).shape == (3, 4)
    assert polyline_segments([[0, 0]]).shape == (0, 4)


def test_segments_intersect_cases():
    wall = np.array([[0.0, 0.0, 2.0, 0.0]])
    cases = [
        (([1, -1], [1, 1]), True),       # crossing
        (([1, 1], [1, 2]), False),       # disjoint
        (([1, 1], [1, 0]), True),        # ending on the wall
        (([2, 1], [2, -1]), True),       # through the end point
        (([3, 1], [3, -1]), False),      # past the end
        (([0.5, 0], [1.5, 0]), True),    # collinear overlap
        (([2.5, 0], [3, 0]), False),     # collinear, apart
        (([0, 1], [2, 1]), False),       # parallel
        (([1, 0], [1, 0]), True),        # a zero-length move on the wall
    ]
    for (p0, p1), expected in cases:
        assert segments_intersect(p0, p1, wall)[0] == expected, (p0, p1)
    # vectorised over moves and segments
    p0 = np.array([[1, -1], [1, 1], [5, 5]], float)
    p1 = np.array([[1, 1], [1, 2], [6, 4]], float)
    segs = np.array([[0, 0, 2, 0], [5, 4, 6, 5]], float)
    assert segments_intersect(p0, p1, segs).tolist() == [True, False, True]
    assert segments_intersect(p0, p1, np.zeros((0, 4))).tolist() == [False] * 3


@settings(max_examples=100, deadline=None)
@given(coord, coord, size, st.floats(0.01, 10), st.floats(0.01, 10), coord)
def test_a_move_from_one_side_to_the_other_crosses(x0, y0, length, above, below, t):
    """A wall from (x0, y0) along +x; a move from above to below it at x in the wall's
    span must cross, and the same move shifted past the end must not."""
    wall = np.array([[x0, y0, x0 + length, y0]])
    x = x0 + (t + 50) / 100 * length                      # inside [x0, x0 + length]
    assert segments_intersect([x, y0 + above], [x, y0 - below], wall)[0]
    xo = x0 + length + 0.01 + abs(t)
    assert not segments_intersect([xo, y0 + above], [xo, y0 - below], wall)[0]


def test_point_in_polygon_and_nearest_on_segments():
    inside = point_in_polygon([[0.5, 0.5], [2, 2], [0.5, 2.5], [3.9, 0.1]], L_SHAPE)
    assert inside.tolist() == [True, False, True, True]
    q, d, k = nearest_on_segments([[1, 1], [3, -1]], [[0, 0, 2, 0], [2, 0, 2, 2]])
    np.testing.assert_allclose(q, [[1, 0], [2, 0]])
    np.testing.assert_allclose(d, [1, math.sqrt(2)])
    assert k[0] == 0
    _, d, k = nearest_on_segments([[0, 0]], np.zeros((0, 4)))
    assert d[0] == np.inf and k[0] == -1


# --------------------------------------------------------------------------- grids
def test_occupancy_map_cells_bounds_and_masks():
    data = np.array([[0, 100, -1], [100, 0, 0]], np.int8)   # row 0 = bottom
    m = OccupancyMap(data, 0.5, (1.0, 2.0, 0.0))
    assert (m.width, m.height) == (3, 2)
    assert m.bounds() == (1.0, 2.0, 2.5, 3.0)
    cells = m.world_to_cell([[1.1, 2.1], [2.4, 2.9], [0.9, 2.1]])
    assert cells.tolist() == [[0, 0], [2, 1], [-1, 0]]
    assert m.in_grid(cells).tolist() == [True, True, False]
    np.testing.assert_allclose(m.cell_center([[0, 0], [2, 1]]), [[1.25, 2.25], [2.25, 2.75]])
    # the centre of a cell maps back to that cell
    np.testing.assert_array_equal(m.world_to_cell(m.cell_center([[1, 1], [2, 0]])),
                                  [[1, 1], [2, 0]])
    assert m.occupied_mask().tolist() == [[False, True, True], [True, False, False]]
    assert m.occupied_mask(unknown_blocked=False)[0, 2] == False  # noqa: E712
    assert m.blocked_at([[1.75, 2.25], [1.25, 2.25], [0, 0]]).tolist() == [True, False, False]
    assert m.blocked_at([[0, 0]], outside_blocked=True).tolist() == [True]
    assert m.value_at([[2.25, 2.25], [9, 9]]).tolist() == [-1, -1]


@pytest.mark.parametrize("kwargs, message", [
    (dict(origin=(0, 0, 0.3)), "origin: expected yaw 0 (rotated maps are not supported"),
    (dict(resolution=0), "resolution: expected a number > 0"),
    (dict(data=np.array([[0, 101]])), "data: expected cell values in -1..100, got 0..101"),
    (dict(data=np.zeros(3, np.int8)), "data: expected a non-empty 2-D grid"),
])
def test_occupancy_map_rejects_bad_input(kwargs, message):
    args = dict(data=np.zeros((2, 2), np.int8), resolution=0.1, origin=(0, 0, 0))
    args.update(kwargs)
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(".", r"\.")):
        OccupancyMap(**args)


def test_from_geometry_rasterises_walls_and_polygons():
    m = OccupancyMap.from_geometry((0, 0, 4, 2), 0.1, segments=[[0, 1, 4, 1]],
                                   polygons=[np.array([[1, 0], [2, 0], [2, 0.5], [1, 0.5]])])
    assert (m.width, m.height) == (40, 20)
    assert m.blocked_at([[0.05, 1.0], [3.95, 1.0], [1.5, 0.25]]).all()
    assert not m.blocked_at([[0.5, 0.5], [3, 1.5], [2.5, 0.25]]).any()


# --------------------------------------------------------------------------- map files
def write_pgm(path, pixels, ascii=False, maxval=255):
    pixels = np.asarray(pixels)
    h, w = pixels.shape
    if ascii:
        body = "\n".join(" ".join(str(v) for v in row) for row in pixels)
        path.write_text(f"P2\n# a comment\n{w} {h}\n# another\n{maxval}\n{body}\n")
    else:
        dtype = ">u2" if maxval > 255 else "u1"
        path.write_bytes(f"P5\n# made by a test\n{w} {h}\n{maxval}\n".encode()
                         + pixels.astype(dtype).tobytes())


def write_yaml(path, image, **kw):
    d = dict(resolution=0.1, origin=[-1.0, 2.0, 0.0], negate=0, occupied_thresh=0.65,
             free_thresh=0.196)
    d.update(kw)
    lines = [f"image: {image}"] + [f"{k}: {v}" for k, v in d.items() if v is not None]
    path.write_text("\n".join(lines) + "\n")
    return path


# image rows top to bottom; p = 1 - v/255: 0 -> 1.0, 254 -> 0.0039, 205 -> 0.196,
# 100 -> 0.608, 90 -> 0.647, 89 -> 0.651
IMAGE = np.array([[0, 254, 205],
                  [100, 90, 89]], dtype=np.uint8)


@pytest.mark.parametrize("ascii", [False, True])
def test_load_trinary_pgm_orientation_origin_and_cells(tmp_path, ascii):
    write_pgm(tmp_path / "m.pgm", IMAGE, ascii=ascii)
    m = load_nav2_map(write_yaml(tmp_path / "m.yaml", "m.pgm"))
    assert m.origin == (-1.0, 2.0, 0.0) and m.resolution == 0.1
    assert (m.width, m.height) == (3, 2)
    # image row 0 (top) becomes data row 1; data row 0 (bottom) is the image's last row.
    # trinary: p >= 0.65 -> 100, p <= 0.196 -> 0, else -1
    assert m.data.tolist() == [[-1, -1, 100],
                               [100, 0, -1]]
    # the bottom-left cell is at the origin
    assert m.value_at([[-0.95, 2.05]])[0] == -1        # image (row 1, col 0) = 100 -> p .608
    assert m.value_at([[-0.95, 2.15]])[0] == 100       # image (row 0, col 0) = 0 -> occupied
    assert m.bounds() == pytest.approx((-1.0, 2.0, -0.7, 2.2))


def test_load_negate_and_thresholds(tmp_path):
    write_pgm(tmp_path / "m.pgm", IMAGE)
    # negate: p = v/255: 0 -> 0 (free), 254 -> 0.996 (occ), 205 -> 0.804 (occ with 0.65)
    m = load_nav2_map(write_yaml(tmp_path / "n.yaml", "m.pgm", negate=1))
    assert m.data.tolist()[::-1] == [[0, 100, 100], [-1, -1, -1]]
    # a tighter occupied threshold: only p >= 0.9 is occupied; free below 0.5
    m = load_nav2_map(write_yaml(tmp_path / "t.yaml", "m.pgm", occupied_thresh=0.9,
                                 free_thresh=0.5))
    assert m.data.tolist()[::-1] == [[100, 0, 0], [-1, -1, -1]]
    # negate as a YAML boolean is accepted as map_server does
    m = load_nav2_map(write_yaml(tmp_path / "b.yaml", "m.pgm", negate="true"))
    assert m.data[1, 1] == 100


def test_thresholds_are_inclusive_like_jazzy_map_server():
    """Jazzy map_io.cpp: occupied if p >= occupied_thresh, free if p <= free_thresh."""
    gray = np.array([[0, 255]], np.uint8)            # p = 1.0 and p = 0.0
    out = image_to_occupancy(gray, None, "trinary", False, occupied_thresh=1.0,
                             free_thresh=0.0)
    assert out.tolist() == [[100, 0]]


def test_load_scale_and_raw_modes(tmp_path):
    write_pgm(tmp_path / "m.pgm", IMAGE)
    m = load_nav2_map(write_yaml(tmp_path / "s.yaml", "m.pgm", mode="scale",
                                 free_thresh=0.25))
    # scale: between thresholds round((p - 0.25)/(0.65 - 0.25) * 100):
    # 100 -> p 0.6078 -> 89.46 -> 89; 90 -> 0.6471 -> 99.26 -> 99; 205 -> 0.196 -> free
    assert m.data.tolist()[::-1] == [[100, 0, 0], [89, 99, 100]]
    write_pgm(tmp_path / "r.pgm", np.array([[0, 50, 100], [101, 200, 255]]))
    m = load_nav2_map(write_yaml(tmp_path / "r.yaml", "r.pgm", mode="Raw"))
    # raw: the value itself if 0..100, else unknown (mode is case-insensitive)
    assert m.data.tolist()[::-1] == [[0, 50, 100], [-1, -1, -1]]


def test_load_16_bit_pgm(tmp_path):
    # 16-bit values are scaled to 8 bits first: 65535 -> 255 (free), 0 -> occupied
    write_pgm(tmp_path / "w.pgm", np.array([[65535, 0]]), maxval=65535)
    m = load_nav2_map(write_yaml(tmp_path / "w.yaml", "w.pgm"))
    assert m.data.tolist() == [[0, 100]]


def test_load_png_with_alpha(tmp_path):
    rgba = np.zeros((2, 2, 4), np.uint8)
    rgba[..., :3] = [[[0, 0, 0], [254, 254, 254]], [[255, 255, 255], [0, 0, 0]]]
    rgba[..., 3] = [[255, 255], [255, 128]]      # the bottom-right pixel is translucent
    Image.fromarray(rgba, "RGBA").save(tmp_path / "m.png")
    m = load_nav2_map(write_yaml(tmp_path / "m.yaml", "m.png"))
    # top row -> data row 1; any alpha < 255 -> unknown (Jazzy map_io)
    assert m.data.tolist() == [[0, -1], [100, 0]]
    # a grey PNG without alpha, and a colour one reduced to luma (pure red: 76 -> p 0.70)
    Image.fromarray(np.array([[0, 255]], np.uint8), "L").save(tmp_path / "g.png")
    assert load_nav2_map(write_yaml(tmp_path / "g.yaml", "g.png")).data.tolist() == [[100, 0]]
    Image.fromarray(np.array([[[255, 0, 0]]], np.uint8), "RGB").save(tmp_path / "c.png")
    assert load_nav2_map(write_yaml(tmp_path / "c.yaml", "c.png")).data.tolist() == [[100]]


@pytest.mark.parametrize("edit, message", [
    (dict(resolution=None), "resolution: expected a value (map_server requires"),
    (dict(resolution=-0.1), "resolution: expected a number > 0.0, got -0.1"),
    (dict(origin="[0, 0]"), "origin: expected 3 values [x, y, yaw], got [0, 0]"),
    (dict(origin="[0, 0, 0.5]"), "origin: expected yaw 0 (rotated maps are not supported"),
    (dict(negate="maybe"), "negate: expected 0, 1, true or false, got 'maybe'"),
    (dict(mode="fancy"), "mode: expected trinary, scale or raw, got 'fancy'"),
    (dict(free_thresh=".nan"), "free_thresh: expected a finite number, got .nan"),
])
def test_bad_map_yaml_names_file_and_key(tmp_path, edit, message):
    write_pgm(tmp_path / "m.pgm", IMAGE)
    y = write_yaml(tmp_path / "bad.yaml", "m.pgm", **edit)
    with pytest.raises(MapError) as e:
        load_nav2_map(y)
    text = str(e.value)
    assert text.startswith(str(y) + ": ") and message in text and "\n" not in text


def test_bad_map_image_and_files(tmp_path):
    y = write_yaml(tmp_path / "a.yaml", "missing.pgm")
    with pytest.raises(MapError, match="image: expected an existing image file, got 'missing"):
        load_nav2_map(y)
    (tmp_path / "trunc.pgm").write_bytes(b"P5\n4 4\n255\n\x00\x00")
    with pytest.raises(MapError, match=r"image: expected a readable map image \(trunc.pgm\), "
                                       r"got expected 16 bytes of pixels"):
        load_nav2_map(write_yaml(tmp_path / "b.yaml", "trunc.pgm"))
    (tmp_path / "junk.pgm").write_bytes(b"not an image at all")
    with pytest.raises(MapError, match="image: expected a readable map image"):
        load_nav2_map(write_yaml(tmp_path / "c.yaml", "junk.pgm"))
    with pytest.raises(MapError, match="expected an existing Nav2 map YAML file"):
        load_nav2_map(tmp_path / "nope.yaml")
    (tmp_path / "d.yaml").write_text("image: [unclosed\n")
    with pytest.raises(MapError, match="expected valid YAML"):
        load_nav2_map(tmp_path / "d.yaml")


def test_save_then_load_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    data = rng.choice(np.array([-1, 0, 100], np.int8), size=(7, 11))
    m = OccupancyMap(data, 0.05, (-3.25, 4.5, 0.0))
    y = save_nav2_map(m, tmp_path / "sub" / "room.yaml")
    assert (tmp_path / "sub" / "room.pgm").is_file()
    back = load_nav2_map(y)
    np.testing.assert_array_equal(back.data, data)
    assert back.origin == m.origin and back.resolution == m.resolution
    # image orientation on disk: the first PGM row is the TOP row of the map
    raw = (tmp_path / "sub" / "room.pgm").read_bytes()
    first_row = np.frombuffer(raw[-7 * 11:][:11], np.uint8)
    expected = np.where(data[-1] == 100, 0, np.where(data[-1] == 0, 254, 205))
    np.testing.assert_array_equal(first_row, expected)
    # raw mode keeps every value 0..100
    vals = rng.integers(-1, 101, size=(5, 6)).astype(np.int8)
    y = save_nav2_map(OccupancyMap(vals, 0.1), tmp_path / "raw.yaml", mode="raw")
    np.testing.assert_array_equal(load_nav2_map(y).data, vals)


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 12), st.integers(1, 12), st.integers(0, 2**32 - 1),
       st.floats(0.01, 2.0), coord, coord)
def test_round_trip_property(w, h, seed, res, ox, oy):
    data = np.random.default_rng(seed).choice(np.array([-1, 0, 100], np.int8), size=(h, w))
    with tempfile.TemporaryDirectory() as d:
        m = OccupancyMap(data, res, (ox, oy, 0.0))
        back = load_nav2_map(save_nav2_map(m, Path(d) / "m.yaml"))
    np.testing.assert_array_equal(back.data, data)
    assert back.origin == (ox, oy, 0.0) and back.resolution == res


def test_bundled_room_map_matches_its_description():
    m = load_nav2_map(bundled("maps/room.yaml"))
    assert (m.width, m.height, m.resolution) == (420, 220, 0.05)
    assert m.origin == (-0.5, -0.5, 0.0)
    v = m.value_at([[5, 5], [15, 5], [10, 5], [10, 2], [10, 8], [-0.1, 5], [20.1, 5],
                    [5, 10.1], [-0.4, -0.4], [20.45, 10.45]])
    # free rooms and gap; internal wall; outer walls; unknown outside
    assert v.tolist() == [0, 0, 0, 100, 100, 100, 100, 100, -1, -1]
