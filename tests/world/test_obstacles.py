"""obstacles.py: capped cylinders against brute force (ray march, dense surface samples), their
validation and packing; the sphere kind is guarded by tests/sensors/test_sonar.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv3d.sensors.sonar import ray_directions
from auv3d.vehicle.rotations import Rzyx
from auv3d.world.obstacles import (
    Cylinders,
    ObstacleBatch,
    cast_rays,
    check_cylinders,
    clearance,
    pad_obstacles,
    set_obstacles,
)

RANGE = 25.0
NO_SPHERES = (np.zeros((0, 3)), np.zeros(0))


# Reference geometry, written independently of the module (NumPy, by definition of the solid)


def _local(points, c, a):
    """Axial coordinate s and distance q from the axis of points (..., 3)."""
    v = points - c
    s = v @ a
    q = np.linalg.norm(v - s[..., None] * a, axis=-1)
    return s, q


def _inside(points, c, a, r, h):
    s, q = _local(points, c, a)
    return (np.abs(s) <= h) & (q <= r)


def _random_cylinder(rng):
    a = rng.normal(size=3)
    if rng.random() < 0.3:  # axis-aligned ones too (vertical pillars, horizontal pipes)
        a = np.eye(3)[rng.integers(3)]
    a /= np.linalg.norm(a)
    return rng.uniform(-3, 3, 3), a, rng.uniform(0.5, 4.0), rng.uniform(0.3, 8.0)


def _one(c, a, r, h):
    return pad_obstacles([(*NO_SPHERES, Cylinders(c[None], a[None], np.array([r]),
                                                  np.array([2 * h])))])  # fmt: skip


def _aim_rays(rng, p, c, a, r, h, n):
    """n unit NED directions from p towards points in and around the cylinder: in its box
    (side hits, misses close by), on its caps (cap hits) and on its rim (grazing)."""
    u = np.cross(a, np.eye(3)[int(np.argmin(np.abs(a)))])
    u /= np.linalg.norm(u)
    w = np.cross(a, u)
    phi = rng.uniform(0, 2 * np.pi, n)
    kind = rng.integers(0, 3, n)
    rho = np.where(kind == 0, rng.uniform(0, 1.3, n) * r,
                   np.where(kind == 1, np.sqrt(rng.random(n)) * r, r))  # fmt: skip
    s = np.where(kind == 0, rng.uniform(-1.3, 1.3, n) * h,
                 np.where(rng.random(n) < 0.5, -h, h))  # fmt: skip
    target = c + s[:, None] * a + rho[:, None] * (np.cos(phi)[:, None] * u
                                                  + np.sin(phi)[:, None] * w)  # fmt: skip
    target += 1e-3 * rng.normal(size=(n, 3)) * (kind == 2)[:, None]  # either side of the rim
    d = target - p
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _march(p, d, c, a, r, h, step):
    """First sample t = 0, step, 2 step, ... up to one step past RANGE inside the solid along
    each ray (inf if none). Only samples within the bounding sphere can be inside: the others
    are skipped."""
    L, rb = np.linalg.norm(c - p), math.hypot(r, h)
    k0 = max(math.floor((L - rb) / step) - 1, 0)
    k1 = min(math.ceil((L + rb) / step) + 1, math.ceil(RANGE / step) + 1)
    t = step * np.arange(k0, k1 + 1)
    if t.size == 0:  # the whole solid lies beyond range
        return np.full(len(d), np.inf)
    inside = _inside(p + t[None, :, None] * d[:, None, :], c, a, r, h)
    first = np.where(inside.any(1), inside.argmax(1), -1)
    return np.where(first >= 0, t[first], np.inf)


def test_ray_cylinder_matches_a_ray_march():
    """Exact distances against a 5 mm march over random cylinders (arbitrary axes) and
    rays aimed at their sides, caps and rims: a marched hit lies at most one step behind the
    exact one, an exact hit lies on the surface, and a ray the march misses only grazes."""
    rng = np.random.default_rng(1)
    step = 0.005
    n_side = n_cap = n_graze_only = 0
    for _ in range(30):
        c, a, r, h = _random_cylinder(rng)
        ob = _one(c, a, r, h)
        while True:  # sonar outside, at most ~20 m from the centre
            p = c + rng.uniform(-20, 20, 3)
            if not _inside(p, c, a, r, h):
                break
        # Look roughly at the centre (the fan only has rays with x_b > 0), roll at random
        to_c = c - p
        att = np.array([rng.uniform(-1, 1), -math.asin(to_c[2] / np.linalg.norm(to_c)),
                        math.atan2(to_c[1], to_c[0])])  # fmt: skip
        R = Rzyx(*att)
        d_n = _aim_rays(rng, p, c, a, r, h, 200)
        d_b = d_n @ R  # R^T d for each row
        keep = d_b[:, 0] > 1e-3
        d_n, d_b = d_n[keep], d_b[keep]
        out = np.empty((1, len(d_b)))
        cast_rays(ob, 0, p, att, np.ascontiguousarray(d_b[None]), RANGE, out)
        exact = out[0]
        marched = _march(p, d_n, c, a, r, h, step)
        hit = exact < RANGE
        # No solid before the exact hit (or within range, for a miss) ...
        assert np.all(marched >= exact - 1e-9)
        # ... and the march finds the exact hit within one step
        m_hit = hit & np.isfinite(marched)
        assert np.all(marched[m_hit] - exact[m_hit] < step + 1e-9)
        # Every exact hit is on the surface (the reference signed distance is ~0)
        x = p + exact[hit, None] * d_n[hit]
        s, q = _local(x, c, a)
        on_side = (np.abs(q - r) < 1e-7) & (np.abs(s) <= h + 1e-7)
        on_cap = (np.abs(np.abs(s) - h) < 1e-7) & (q <= r + 1e-7)
        assert np.all(on_side | on_cap)
        n_side += int(np.sum(on_side & ~on_cap))
        n_cap += int(np.sum(on_cap & ~on_side))
        # Hits the march misses: the chord through the solid is shorter than a step
        for k in np.flatnonzero(hit & ~m_hit):
            fine = np.linspace(exact[k], exact[k] + step, 201)
            assert np.sum(_inside(p + fine[:, None] * d_n[k], c, a, r, h)) < 201
            n_graze_only += 1
    assert n_side > 500 and n_cap > 500 and n_graze_only > 0  # every case was exercised


def test_ray_cylinder_analytic_cases():
    """A vertical pillar r 3 m, 15 m dead ahead: 12 m straight ahead, the right slant distance
    up the fan, a cap seen from above, a pipe seen end-on, and misses read range."""
    c, a = np.array([15.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    dirs = ray_directions()
    out = np.empty((15, 15))
    cast_rays(_one(c, a, 3.0, 10.0), 0, np.zeros(3), np.zeros(3), dirs, RANGE, out)
    assert out[7, 7] == pytest.approx(12.0, abs=1e-12)
    el = math.radians(10.0)  # row 6: 10 deg up, still meets the side (|z| = 2.1 < 10)
    assert out[6, 7] == pytest.approx(12.0 / math.cos(el), abs=1e-12)
    assert out[7, 0] == RANGE  # 70 deg to port: nothing
    # A cap from 5 m above the top (z = -10) of a short pillar, looking straight down
    p = np.array([15.0, 0.0, -15.0])
    out1 = np.empty((1, 1))
    cast_rays(_one(c, a, 3.0, 10.0), 0, p, np.array([0.0, -math.pi / 2, 0.0]),
              np.array([[[1.0, 0.0, 0.0]]]), RANGE, out1)  # fmt: skip
    assert out1[0, 0] == pytest.approx(5.0, abs=1e-12)
    # A horizontal pipe along x, seen end-on from 20 m before its near cap (x = 10)
    ob = _one(np.array([30.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), 2.0, 20.0)
    cast_rays(ob, 0, np.array([-10.0, 0.5, 0.5]), np.zeros(3), np.array([[[1.0, 0.0, 0.0]]]),
              RANGE, out1)  # fmt: skip
    assert out1[0, 0] == pytest.approx(20.0, abs=1e-12)
    # Beyond range or behind: culled, read as nothing
    cast_rays(ob, 0, np.array([-20.0, 0.5, 0.5]), np.zeros(3), np.array([[[1.0, 0.0, 0.0]]]),
              RANGE, out1)  # fmt: skip
    assert out1[0, 0] == RANGE
    cast_rays(ob, 0, np.array([60.0, 0.0, 0.0]), np.zeros(3), dirs[:1, :1].copy(), RANGE, out1)
    assert out1[0, 0] == RANGE


def test_cylinder_mostly_behind_the_sonar_is_still_seen():
    """A pipe across the vehicle, its axis 1 m behind and 2.5 m below the sonar (r 2 m): its
    front edge reaches x_b = +1 m, where the steep downward rays meet it (the behind-the-vehicle
    cull must use the solid's full extent along x_b)."""
    c, a, r, h = np.array([-1.0, 0.0, 2.5]), np.array([0.0, 1.0, 0.0]), 2.0, 20.0
    dirs = ray_directions()
    out = np.empty((15, 15))
    cast_rays(_one(c, a, r, h), 0, np.zeros(3), np.zeros(3), dirs, RANGE, out)
    marched = _march(np.zeros(3), dirs.reshape(-1, 3), c, a, r, h, 0.005).reshape(15, 15)
    hit = out < RANGE
    assert hit.sum() >= 15 and np.all(hit == np.isfinite(marched))
    assert np.all((marched[hit] >= out[hit] - 1e-9) & (marched[hit] - out[hit] < 0.005 + 1e-9))
    # Straight down the fan's last row (70 deg down): the root of the side's quadratic
    el = math.radians(70.0)
    t = np.roots([1.0, 2 * (math.cos(el) - 2.5 * math.sin(el)), 1 + 6.25 - 4])
    assert out[14, 7] == pytest.approx(t.min(), abs=1e-6)


def test_sonar_inside_a_cylinder_reads_zero_everywhere():
    rng = np.random.default_rng(2)
    dirs = ray_directions()
    out = np.empty((15, 15))
    for _ in range(20):
        c, a, r, h = _random_cylinder(rng)
        s, rho = rng.uniform(-h, h), rng.uniform(0, r)
        u = np.cross(a, np.eye(3)[int(np.argmin(np.abs(a)))])
        p = c + s * a + rho * u / np.linalg.norm(u)
        cast_rays(_one(c, a, r, h), 0, p, rng.uniform(-1, 1, 3), dirs, RANGE, out)
        assert np.all(out == 0.0)


def test_cylinder_and_sphere_together_nearest_wins():
    """Both kinds in one scene: each ray reads the nearer of the two single-kind readings."""
    dirs = ray_directions()
    sph = (np.array([[20.0, -4.0, 0.0]]), np.array([3.0]))
    cyl = Cylinders(np.array([[14.0, 5.0, 0.0]]), np.array([[0.0, 0.0, 1.0]]), np.array([2.0]),
                    np.array([30.0]))  # fmt: skip
    reads = []
    for entry in ((*sph, cyl), sph, (*NO_SPHERES, cyl)):
        out = np.empty((15, 15))
        cast_rays(pad_obstacles([entry]), 0, np.zeros(3), np.zeros(3), dirs, RANGE, out)
        reads.append(out)
    both, only_s, only_c = reads
    np.testing.assert_array_equal(both, np.minimum(only_s, only_c))
    assert np.any(only_s < RANGE) and np.any(only_c < RANGE)


def test_clearance_matches_dense_surface_samples():
    """|clearance| is the distance to the nearest of ~90k surface samples (within their
    spacing), negative exactly inside the solid."""
    rng = np.random.default_rng(3)
    n_inside = n_outside = 0
    for _ in range(8):
        c, a, r, h = _random_cylinder(rng)
        ob = _one(c, a, r, h)
        u = np.cross(a, np.eye(3)[int(np.argmin(np.abs(a)))])
        u /= np.linalg.norm(u)
        w = np.cross(a, u)
        n_phi, n_s, n_rho = 360, 120, 60
        phi = np.linspace(0, 2 * np.pi, n_phi, endpoint=False)
        ring = np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * w
        side = c + (np.linspace(-h, h, n_s)[:, None, None] * a + r * ring[None]).reshape(-1, 3)
        rho = np.linspace(0, r, n_rho)
        caps = [c + e * a + (rho[:, None, None] * ring[None]).reshape(-1, 3) for e in (-h, h)]
        surface = np.vstack([side, *caps])
        tol = 0.5 * math.hypot(2 * np.pi * r / n_phi, max(2 * h / n_s, r / n_rho)) + 1e-9
        pts = c + rng.uniform(-1.5, 1.5, (40, 3)) * max(r, h)
        got = np.array([clearance(ob, 0, *q) for q in pts])
        ref = np.array([np.min(np.linalg.norm(surface - q, axis=1)) for q in pts])
        inside = _inside(pts, c, a, r, h)
        assert np.all((got < 0) == inside)
        np.testing.assert_allclose(np.abs(got), ref, atol=tol)
        n_inside += int(inside.sum())
        n_outside += int((~inside).sum())
    assert n_inside > 10 and n_outside > 10


def test_clearance_analytic_and_mixed():
    c, a = np.zeros(3), np.array([0.0, 0.0, 1.0])
    ob = _one(c, a, 2.0, 5.0)  # r 2, caps at z = +-5
    assert clearance(ob, 0, 0.0, 0.0, -8.0) == pytest.approx(3.0)  # on the axis, above
    assert clearance(ob, 0, 6.0, 0.0, 1.0) == pytest.approx(4.0)  # beside the side
    assert clearance(ob, 0, 5.0, 0.0, 9.0) == pytest.approx(5.0)  # off the rim: 3-4-5
    assert clearance(ob, 0, 1.5, 0.0, 0.0) == pytest.approx(-0.5)  # inside, near the side
    assert clearance(ob, 0, 0.0, 0.0, 4.8) == pytest.approx(-0.2)  # inside, near a cap
    # Spheres and cylinders together: the nearer surface
    pillar = Cylinders(c[None], a[None], np.array([2.0]), np.array([10.0]))
    both = pad_obstacles([(np.array([[10.0, 0.0, 0.0]]), np.array([1.0]), pillar)])
    assert clearance(both, 0, 7.0, 0.0, 0.0) == pytest.approx(2.0)  # sphere nearer
    assert clearance(both, 0, 4.0, 0.0, 0.0) == pytest.approx(2.0)  # cylinder nearer
    assert clearance(pad_obstacles([NO_SPHERES]), 0, 0.0, 0.0, 0.0) == math.inf


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (([[0, 0, 0]], [[0, 0, 1]], [0.0], [1.0]), "cylinder 0: radius must be > 0"),
        (([[0, 0, 0], [1, 1, 1]], [[0, 0, 1]] * 2, [1.0, 1.0], [1.0, -2.0]),
         "cylinder 1: length must be > 0"),
        (([[0, 0, 0]], [[0, 0, 0]], [1.0], [1.0]), "cylinder 0: axis must be non-zero"),
        (([[0, np.nan, 0]], [[0, 0, 1]], [1.0], [1.0]), "cylinder 0: center contains NaN"),
        (([[0, 0, 0]], [[0, 0, np.inf]], [1.0], [1.0]), "cylinder 0: axis contains NaN or inf"),
        (([[0, 0, 0]], [[0, 0, 1]], [1.0, 2.0], [1.0]), "radius must have shape"),
        (([0, 0, 0], [[0, 0, 1]], [1.0], [1.0]), "center must have shape"),
    ],
)  # fmt: skip
def test_check_cylinders_names_the_cylinder_and_field(args, message):
    with pytest.raises(ValueError, match=message):
        check_cylinders(*args)


def test_check_cylinders_normalises_axes():
    cyl = check_cylinders([[1, 2, 3]], [[0, 3, 4]], [1.0], [2.0])
    np.testing.assert_allclose(cyl.axis, [[0, 0.6, 0.8]], rtol=1e-15)
    assert cyl.count == 1 and check_cylinders([], [], [], []).count == 0


def test_set_obstacles_grows_and_keeps_sphere_only_calls():
    batch = ObstacleBatch.empty(2, 1)
    assert batch.cylinder_capacity == 1
    batch = set_obstacles(batch, 0, np.array([[1.0, 2, 3]]), np.array([1.0]))  # spheres only
    cyl = check_cylinders(np.zeros((3, 3)), [[0, 0, 1]] * 3, [1.0, 2.0, 3.0], [2.0, 4.0, 6.0])
    batch = set_obstacles(batch, 1, np.zeros((0, 3)), np.zeros(0), cyl)
    assert batch.cylinder_capacity == 3 and list(batch.n_cylinders) == [0, 3]
    np.testing.assert_array_equal(batch.cyl_half_length[1], [1.0, 2.0, 3.0])
    assert list(batch.n_spheres) == [1, 0]
    # Re-setting environment 1 without cylinders empties it
    batch = set_obstacles(batch, 1, np.zeros((0, 3)), np.zeros(0))
    assert list(batch.n_cylinders) == [0, 0]
    with pytest.raises(ValueError, match="got a tuple of 1"):
        pad_obstacles([(np.zeros((0, 3)),)])
