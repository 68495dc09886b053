"""sonar.py: ray grid, exact ray-sphere distances, culling, closeness, pooling, sector weights."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from auv3d.sensors.sonar import (
    SonarConfig,
    closeness,
    pool_closeness_batch,
    pooled_closeness,
    ray_angles,
    ray_directions,
    scan,
    scan_batch,
    sector_weights,
)
from auv3d.vehicle.rotations import Rzyx
from auv3d.world.obstacles import pad_obstacles

CFG = SonarConfig()
RANGE = CFG.range_m
CENTRE = 7  # row / column of the ray straight ahead
ZERO = np.zeros(3)

# Ray grid written out independently of the module: row j at elevation 70 - 10 j deg (up
# first), column i at azimuth -70 + 10 i deg (port first).
ELEV_DEG = 70.0 - 10.0 * np.arange(15)
AZIM_DEG = -70.0 + 10.0 * np.arange(15)


def body_ray(j: int, i: int) -> np.ndarray:
    th, ps = math.radians(ELEV_DEG[j]), math.radians(AZIM_DEG[i])
    return np.array([math.cos(th) * math.cos(ps), math.cos(th) * math.sin(ps), -math.sin(th)])


BODY_RAYS = np.array([[body_ray(j, i) for i in range(15)] for j in range(15)])


def reference_scan(p, att, centers, radii, range_m=RANGE):
    """Brute force in NumPy: rays rotated to NED, every sphere, textbook quadratic, no culling."""
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    d_n = BODY_RAYS.reshape(-1, 3) @ Rzyx(*att).T  # (225, 3)
    oc = centers - np.asarray(p, dtype=float)  # (M, 3)
    c2 = np.einsum("mk,mk->m", oc, oc) - radii**2
    if np.any(c2 <= 0):
        return np.zeros((15, 15))
    b = d_n @ oc.T  # (225, M)
    disc = b**2 - c2
    with np.errstate(invalid="ignore"):
        t = b - np.sqrt(disc)
    t = np.where((disc >= 0) & (t >= 0), t, np.inf)
    return np.minimum(t.min(axis=1, initial=np.inf), range_m).reshape(15, 15)


def deadend_shell() -> tuple[np.ndarray, np.ndarray]:
    """Spec §8 dead end: 101 spheres on a closed half-shell of radius 25 m around (30, 0, 0)."""
    from auv3d.world.scenarios import deadend

    sc = deadend()
    return sc.obstacle_centers, sc.obstacle_radii


# --------------------------------------------------------------------------------------------
# Configuration and ray grid
# --------------------------------------------------------------------------------------------


def test_default_config_matches_spec():
    assert (CFG.n_rows, CFG.n_cols, CFG.apex_deg, CFG.range_m) == (15, 15, 140.0, 25.0)
    assert (CFG.update_period_steps, CFG.pool, CFG.pooled_shape) == (10, 2, (8, 8))
    theta, psi = ray_angles(CFG)
    np.testing.assert_allclose(np.degrees(theta), ELEV_DEG, atol=1e-12)
    np.testing.assert_allclose(np.degrees(psi), AZIM_DEG, atol=1e-12)


def test_ray_directions_orientation():
    d = ray_directions(CFG)
    assert d.shape == (15, 15, 3)
    np.testing.assert_allclose(d, BODY_RAYS, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0, atol=1e-15)
    np.testing.assert_allclose(d[CENTRE, CENTRE], [1.0, 0.0, 0.0], atol=1e-15)
    assert d[0, CENTRE, 2] < -0.9  # row 0 looks up (-z_b)
    assert d[-1, CENTRE, 2] > 0.9  # last row looks down
    assert d[CENTRE, 0, 1] < -0.9  # column 0 looks to port (-y_b)
    assert d[CENTRE, -1, 1] > 0.9  # last column to starboard
    assert d[..., 0].min() > 0.11  # corner ray: cos 70 deg * cos 70 deg = 0.117, forward


@pytest.mark.parametrize(
    "field, value",
    [
        ("n_rows", 0),
        ("n_cols", 2.5),
        ("n_rows", True),
        ("apex_deg", 0.0),
        ("apex_deg", 180.0),
        ("apex_deg", float("nan")),
        ("range_m", -1.0),
        ("range_m", float("inf")),
        ("update_period_steps", 0),
        ("pool", 0),
    ],
)
def test_config_rejects_bad_values_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        SonarConfig(**{field: value})


# --------------------------------------------------------------------------------------------
# Analytic scans
# --------------------------------------------------------------------------------------------


def test_sphere_dead_ahead_distances_and_symmetry():
    D, r = 15.0, 5.0
    img = scan(ZERO, ZERO, [[D, 0.0, 0.0]], [r])
    assert img[CENTRE, CENTRE] == pytest.approx(D - r, abs=1e-12)
    # A ray at angle a from x_b hits iff D sin a <= r (a <= 19.47 deg): the 3 x 3 block around
    # the centre (angles 0, 10 and 14.1 deg), nothing at 20 deg.
    hit = img < RANGE
    assert hit.sum() == 9 and hit[6:9, 6:9].all()
    for j, i in zip(*np.nonzero(hit), strict=True):
        cos_a = BODY_RAYS[j, i, 0]
        sin_a = math.sqrt(1 - cos_a**2)
        assert img[j, i] == pytest.approx(D * cos_a - math.sqrt(r**2 - (D * sin_a) ** 2), abs=1e-9)
    np.testing.assert_allclose(img, img[::-1, :], atol=1e-12)
    np.testing.assert_allclose(img, img[:, ::-1], atol=1e-12)
    np.testing.assert_allclose(img, img.T, atol=1e-12)


def test_sphere_above_appears_in_top_rows():
    # Centre 12 m away at elevation +60 deg (up is -z): the row-1 centre ray points at it.
    el = math.radians(60.0)
    c = 12.0 * np.array([math.cos(el), 0.0, -math.sin(el)])
    img = scan(ZERO, ZERO, [c], [3.0])
    assert img[1, CENTRE] == pytest.approx(9.0, abs=1e-12)
    assert np.unravel_index(np.argmin(img), img.shape) == (1, CENTRE)
    assert np.all(img[CENTRE:] == RANGE)  # nothing level or below


def test_sphere_to_starboard_appears_in_right_columns():
    az = math.radians(50.0)
    c = 12.0 * np.array([math.cos(az), math.sin(az), 0.0])
    img = scan(ZERO, ZERO, [c], [3.0])
    assert img[CENTRE, 12] == pytest.approx(9.0, abs=1e-12)
    assert np.unravel_index(np.argmin(img), img.shape) == (CENTRE, 12)
    assert np.all(img[:, : CENTRE + 1] == RANGE)


def test_sphere_behind_is_not_seen():
    img = scan(ZERO, ZERO, [[-10.0, 0.0, 0.0], [-8.0, 5.0, -3.0]], [4.0, 3.0])
    assert np.all(img == RANGE)


def test_inside_a_sphere_reads_zero_everywhere():
    centers = [[20.0, 0.0, 0.0], [1.0, -1.0, 0.5]]  # the second one contains the origin
    assert np.all(scan(ZERO, [0.3, -0.2, 1.0], centers, [5.0, 2.0]) == 0.0)
    # Just outside it, the centre ray reads the small exact gap.
    img = scan([1.0 - 2.01, -1.0, 0.5], ZERO, centers, [5.0, 2.0])
    assert img[CENTRE, CENTRE] == pytest.approx(0.01, abs=1e-12)
    assert img.min() == img[CENTRE, CENTRE]


def test_rolled_vehicle_sees_starboard_obstacle_above_or_below():
    """phi = +90 deg (starboard side down): R_b^n maps z_b to -y_n, so a NED-starboard point
    (y_n > 0) has z_b = -y_n < 0, i.e. it is above the vehicle: top rows. phi = -90 deg: bottom."""
    az = math.radians(50.0)
    c = 12.0 * np.array([math.cos(az), math.sin(az), 0.0])
    for phi, row in [(math.pi / 2, 2), (-math.pi / 2, 12)]:  # elevation +50 / -50 deg
        img = scan(ZERO, [phi, 0.0, 0.0], [c], [3.0])
        assert img[row, CENTRE] == pytest.approx(9.0, abs=1e-12)
        assert np.unravel_index(np.argmin(img), img.shape) == (row, CENTRE)
    level = scan(ZERO, ZERO, [c], [3.0])
    assert np.unravel_index(np.argmin(level), level.shape) == (CENTRE, 12)


def test_pitched_and_yawed_vehicle():
    obstacle = ([[15.0, 0.0, 0.0]], [4.0])  # level, due north
    # Nose up 30 deg: the obstacle is 30 deg below the body x axis -> row 10.
    img = scan(ZERO, [0.0, math.radians(30.0), 0.0], *obstacle)
    assert np.unravel_index(np.argmin(img), img.shape) == (10, CENTRE)
    assert img[10, CENTRE] == pytest.approx(11.0, abs=1e-12)
    # Heading 40 deg east of north: the obstacle is 40 deg to port -> column 3.
    img = scan(ZERO, [0.0, 0.0, math.radians(40.0)], *obstacle)
    assert np.unravel_index(np.argmin(img), img.shape) == (CENTRE, 3)
    assert img[CENTRE, 3] == pytest.approx(11.0, abs=1e-12)


@given(
    phi=st.floats(-math.pi, math.pi),
    theta=st.floats(-1.4, 1.4),
    psi=st.floats(-math.pi, math.pi),
    j=st.integers(0, 14),
    i=st.integers(0, 14),
    D=st.floats(3.0, 24.0),
    r=st.floats(0.2, 2.0),
    p=st.tuples(*[st.floats(-100, 100)] * 3),
)
def test_sphere_on_any_ray_for_any_attitude(phi, theta, psi, j, i, D, r, p):
    """A sphere centred on body ray (j, i), placed with R_zyx, reads D - r on exactly that ray."""
    p = np.array(p)
    c = p + D * Rzyx(phi, theta, psi) @ BODY_RAYS[j, i]
    img = scan(p, [phi, theta, psi], [c], [r])
    assert img[j, i] == pytest.approx(D - r, abs=1e-9)
    assert np.unravel_index(np.argmin(img), img.shape) == (j, i)


def test_range_limit_and_far_cull_boundary():
    r = 3.0
    assert np.all(scan(ZERO, ZERO, [[RANGE + r + 1e-6, 0, 0]], [r]) == RANGE)
    img = scan(ZERO, ZERO, [[RANGE + r - 0.01, 0, 0]], [r])
    assert img[CENTRE, CENTRE] == pytest.approx(RANGE - 0.01, abs=1e-9)
    assert np.all(scan(ZERO, ZERO, np.zeros((0, 3)), np.zeros(0)) == RANGE)


def test_culling_keeps_spheres_at_the_window_edge():
    """Spheres a cull must not drop: one straddling the plane x_b = 0 (centre behind), one whose
    centre is outside the +-70 deg window but whose surface reaches the 70 deg rays."""
    straddling = np.array([-3.0, 6.0, 0.0])
    img = scan(ZERO, ZERO, [straddling], [5.0])
    d = BODY_RAYS[CENTRE, 14]  # +70 deg azimuth
    b, c2 = d @ straddling, straddling @ straddling - 25.0
    assert img[CENTRE, 14] == pytest.approx(b - math.sqrt(b * b - c2), abs=1e-9)
    assert img[CENTRE, 14] < 4.0
    az = math.radians(85.0)
    outside = 10.0 * np.array([math.cos(az), math.sin(az), 0.0])
    img = scan(ZERO, ZERO, [outside], [3.0])
    assert img[CENTRE, 14] < RANGE  # 15 deg off a 10 m centre: 2.59 m < 3 m
    np.testing.assert_allclose(img, reference_scan(ZERO, ZERO, [outside], [3.0]), atol=1e-9)


@pytest.mark.parametrize("inside", [1.0 - 1e-6, 1.0 + 1e-6])
@pytest.mark.parametrize("side", [1.0, -1.0])
def test_row_cull_keeps_a_sphere_grazing_a_row(inside, side):
    """The row broad phase skips a row only when its elevation lies outside a sphere's
    angular disc: a sphere whose disc reaches just over (or stops just short of) the
    elevation of row 3 is hit (or missed) by the ray of row 3 beneath its centre."""
    L, r = 15.0, 2.0
    alpha = math.asin(r / L)
    el = math.radians(ELEV_DEG[3]) - side * alpha * inside
    az = math.radians(AZIM_DEG[9])
    c = L * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), -math.sin(el)])
    img = scan(ZERO, ZERO, [c], [r])
    np.testing.assert_allclose(img, reference_scan(ZERO, ZERO, [c], [r]), atol=1e-9)
    assert (img[3, 9] < RANGE) == (inside < 1.0)


@pytest.mark.parametrize("inside", [1.0 - 1e-6, 1.0 + 1e-6])
@pytest.mark.parametrize("side", [1.0, -1.0])
def test_column_cull_keeps_a_sphere_grazing_a_column(inside, side):
    """The column broad phase drops a column only when a sphere's centre lies farther than
    its radius from the column's vertical plane: a sphere level with row 7 whose surface
    reaches just over (or stops just short of) column 9's plane is hit (or missed) by the
    ray of row 7, column 9."""
    L, r = 15.0, 2.0
    az = math.radians(AZIM_DEG[9]) + side * math.asin(r * inside / L)
    c = L * np.array([math.cos(az), math.sin(az), 0.0])
    img = scan(ZERO, ZERO, [c], [r])
    np.testing.assert_allclose(img, reference_scan(ZERO, ZERO, [c], [r]), atol=1e-9)
    assert (img[CENTRE, 9] < RANGE) == (inside < 1.0)


def test_single_row_layout_keeps_every_column():
    """A one-row ray set gives no column plane (its end rays coincide): nothing is culled
    by column, and the readings match brute force."""
    from auv3d.world.obstacles import cast_rays

    rays = np.ascontiguousarray(BODY_RAYS[CENTRE : CENTRE + 1])
    rng = np.random.default_rng(11)
    for _ in range(30):
        centers, radii = random_field(rng, int(rng.integers(1, 8)))
        c2 = np.einsum("mk,mk->m", centers, centers) - radii**2
        if np.any(c2 <= 0):
            continue
        out = np.empty((1, 15))
        cast_rays(pad_obstacles([(centers, radii)]), 0, ZERO, ZERO, rays, RANGE, out)
        ref = reference_scan(ZERO, ZERO, centers, radii)[CENTRE : CENTRE + 1]
        np.testing.assert_allclose(out, ref, atol=1e-9)


def test_row_cull_with_rays_of_varying_elevation_in_a_row():
    """Rays that do not share an elevation per row (any ray set cast_rays accepts): each
    row's band covers them all, so random scenes still match brute force."""
    from auv3d.world.obstacles import cast_rays

    rng = np.random.default_rng(5)
    rays = BODY_RAYS + rng.normal(0.0, 0.08, BODY_RAYS.shape)
    rays[..., 0] = np.abs(rays[..., 0]) + 0.05
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    for _ in range(50):
        centers, radii = random_field(rng, int(rng.integers(1, 10)))
        ob = pad_obstacles([(centers, radii)])
        out = np.empty((15, 15))
        cast_rays(ob, 0, ZERO, ZERO, rays, RANGE, out)
        oc = centers
        c2 = np.einsum("mk,mk->m", oc, oc) - radii**2
        if np.any(c2 <= 0):
            continue
        b = rays.reshape(-1, 3) @ oc.T
        disc = b**2 - c2
        with np.errstate(invalid="ignore"):
            t = np.where((disc >= 0) & (b > 0), b - np.sqrt(disc), np.inf)
        ref = np.minimum(t.min(axis=1), RANGE).reshape(15, 15)
        np.testing.assert_allclose(out, ref, atol=1e-6)


# --------------------------------------------------------------------------------------------
# Against brute force
# --------------------------------------------------------------------------------------------


def random_field(rng, m):
    centers = rng.uniform([-10, -25, -25], [35, 25, 25], (m, 3))
    radii = rng.uniform(0.5, 8.0, m)
    return centers, radii


def test_matches_brute_force_on_random_fields():
    rng = np.random.default_rng(1234)
    hits = 0
    for _ in range(200):
        centers, radii = random_field(rng, int(rng.integers(1, 12)))
        p = rng.uniform(-3, 3, 3)
        att = rng.uniform([-math.pi, -1.4, -math.pi], [math.pi, 1.4, math.pi])
        img = scan(p, att, centers, radii)
        ref = reference_scan(p, att, centers, radii)
        np.testing.assert_allclose(img, ref, rtol=0, atol=1e-6)
        hits += int(np.sum((img > 0) & (img < RANGE)))
    assert hits > 2000  # the comparison is about real hits, not empty images


@given(
    seed=st.integers(0, 2**32 - 1),
    m=st.integers(1, 8),
    att=st.tuples(st.floats(-math.pi, math.pi), st.floats(-1.5, 1.5), st.floats(-math.pi, math.pi)),
)
def test_matches_brute_force_property(seed, m, att):
    centers, radii = random_field(np.random.default_rng(seed), m)
    np.testing.assert_allclose(
        scan(ZERO, att, centers, radii), reference_scan(ZERO, att, centers, radii), atol=1e-6
    )


def test_matches_1mm_ray_marching():
    """Independent of the algebra: march every ray in 1 mm steps; the exact distance must lie
    within one step before the first point found inside a sphere."""
    rng = np.random.default_rng(7)
    centers, radii = random_field(rng, 5)
    centers[0] = [12.0, 1.0, -2.0]  # make sure something is ahead
    att = np.array([0.4, -0.2, 0.3])
    img = scan(ZERO, att, centers, radii)
    d_n = BODY_RAYS.reshape(-1, 3) @ Rzyx(*att).T
    t = np.arange(0.0, RANGE, 1e-3)
    n_hit = 0
    for k, d in enumerate(d_n):
        pts = t[:, None] * d  # (T, 3)
        inside = np.zeros(t.size, dtype=bool)
        for c, r in zip(centers, radii, strict=True):
            inside |= np.sum((pts - c) ** 2, axis=1) <= r * r
        exact = img.flat[k]
        if inside.any():
            n_hit += 1
            assert t[inside.argmax()] - 1e-3 - 1e-9 <= exact <= t[inside.argmax()] + 1e-9
        else:
            assert exact > RANGE - 1e-3
    assert n_hit >= 10


@pytest.mark.parametrize(
    "p, att",
    [
        ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),  # shell beyond range + radius: everything culled
        ([20.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
        ([30.0, 0.0, 0.0], [0.0, 0.0, 0.0]),  # at the shell's centre
        ([35.0, 4.0, -6.0], [0.5, -0.3, 0.8]),
        ([30.0, 0.0, 0.0], [0.0, 0.0, math.pi]),  # facing the open side
        ([45.0, -10.0, 5.0], [-1.0, 0.7, -2.0]),
    ],
)
def test_deadend_culling_matches_brute_force(p, att):
    centers, radii = deadend_shell()
    img = scan(p, att, centers, radii)
    np.testing.assert_allclose(img, reference_scan(p, att, centers, radii), atol=1e-9)
    if p[0] == 30.0 and att[2] == 0.0:
        # From the centre the nearest surface is 25 - 5.55 m away, and the shell is closed
        # (spec §8, updated): every one of the 225 rays within +-70 deg hits a sphere.
        assert img.min() == pytest.approx(25.0 - radii[0], abs=1e-9)
        assert np.sum(img < RANGE) == 225


# --------------------------------------------------------------------------------------------
# Closeness, pooling, sector weights
# --------------------------------------------------------------------------------------------


def test_closeness_values():
    assert closeness(0.0, 25.0) == 1.0
    assert closeness(25.0, 25.0) == 0.0
    assert closeness(40.0, 25.0) == 0.0
    np.testing.assert_allclose(closeness(np.array([5.0, 12.5, 20.0]), 25.0), [0.8, 0.5, 0.2])
    with pytest.raises(ValueError, match="range_m"):
        closeness(1.0, 0.0)


def test_pooled_closeness_hand_made():
    img = np.zeros((15, 15))
    img[0, 0], img[1, 1] = 0.3, 0.7  # block (0, 0) -> 0.7
    img[5, 8] = 0.6  # block (2, 4)
    img[13, 2] = 0.2  # block (6, 1): rows 12-13, columns 2-3
    img[14, 3] = 0.4  # block (7, 1): row 14 and a padded row
    img[14, 14] = 0.9  # block (7, 7): one real cell and three padded ones
    out = pooled_closeness(img)
    expected = np.zeros((8, 8))
    expected[0, 0], expected[2, 4], expected[6, 1], expected[7, 1], expected[7, 7] = (
        0.7, 0.6, 0.2, 0.4, 0.9,
    )  # fmt: skip
    np.testing.assert_array_equal(out, expected)
    # Zero padding is real padding: it wins over (impossible) negative values only at the edges.
    neg = -np.ones((15, 15))
    out = pooled_closeness(neg)
    assert np.all(out[:7, :7] == -1.0) and np.all(out[7, :] == 0.0) and np.all(out[:, 7] == 0.0)
    assert pooled_closeness(np.arange(16.0).reshape(4, 4), pool=4).tolist() == [[15.0]]
    with pytest.raises(ValueError, match="pool"):
        pooled_closeness(img, pool=0)
    with pytest.raises(ValueError, match="2-D"):
        pooled_closeness(np.zeros(15))


def test_pool_closeness_batch_equals_closeness_then_pool():
    rng = np.random.default_rng(3)
    N = 5
    dist = np.stack(
        [scan(ZERO, rng.uniform(-0.5, 0.5, 3), *random_field(rng, 6)) for _ in range(N)]
    )
    assert np.any(dist < RANGE)
    out = np.empty((N, 8, 8))
    pool_closeness_batch(dist, RANGE, 2, out)
    for n in range(N):
        np.testing.assert_array_equal(out[n], pooled_closeness(closeness(dist[n], RANGE)))


def test_sector_weights():
    beta = sector_weights(CFG)
    assert beta.shape == (15, 15)
    assert np.unravel_index(np.argmax(beta), beta.shape) == (CENTRE, CENTRE)
    assert beta[CENTRE, CENTRE] == pytest.approx(1.05)
    assert beta[CENTRE, CENTRE + 1] == pytest.approx((1 - 10 / 70) + 0.05)
    assert beta[3, 12] == pytest.approx((1 - 40 / 70) * (1 - 50 / 70) + 0.05)
    for corner in [beta[0, 0], beta[0, -1], beta[-1, 0], beta[-1, -1]]:
        assert corner == 0.05
    assert beta.min() == 0.05
    np.testing.assert_array_equal(beta, beta[::-1, :])
    np.testing.assert_array_equal(beta, beta[:, ::-1])
    np.testing.assert_array_equal(beta, beta.T)
    assert sector_weights(CFG, eps_oa=0.0)[0, 0] == 0.0


# --------------------------------------------------------------------------------------------
# Input checks
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "args, match",
    [
        (([0, 0], ZERO, [[10, 0, 0]], [1.0]), "p_n"),
        ((ZERO, [0, np.nan, 0], [[10, 0, 0]], [1.0]), "attitude"),
        ((ZERO, ZERO, [[10, 0]], [1.0]), "centers"),
        ((ZERO, ZERO, [[10, 0, 0]], [1.0, 2.0]), "radii"),
        ((ZERO, ZERO, [[10, np.inf, 0]], [1.0]), "centers"),
        ((ZERO, ZERO, [[10, 0, 0]], [np.nan]), "radii"),
        ((ZERO, ZERO, [[10, 0, 0], [5, 5, 5]], [1.0, -0.5]), "non-negative"),
    ],
)
def test_scan_rejects_bad_input(args, match):
    with pytest.raises(ValueError, match=match):
        scan(*args)


# --------------------------------------------------------------------------------------------
# Batched kernel
# --------------------------------------------------------------------------------------------


def test_scan_batch_equals_single_scans():
    rng = np.random.default_rng(11)
    N = 9
    fields = [random_field(rng, int(rng.integers(0, 10))) for _ in range(N)]
    fields[2] = deadend_shell()
    p = rng.uniform(-3, 3, (N, 3))
    p[2] = [30.0, 1.0, -2.0]
    att = rng.uniform([-math.pi, -1.4, -math.pi], [math.pi, 1.4, math.pi], (N, 3))
    ob = pad_obstacles(fields)
    # Poison the padding: a sphere around each vehicle, which would read 0 if it were used.
    for n in range(N):
        ob.sphere_center[n, ob.n_spheres[n] :] = p[n]
        ob.sphere_radius[n, ob.n_spheres[n] :] = 50.0
    mask = np.ones(N, dtype=bool)
    mask[[1, 5]] = False
    dirs = ray_directions(CFG)
    threads = numba.get_num_threads()
    try:
        for n_threads in sorted({1, threads}):
            numba.set_num_threads(n_threads)
            out = np.full((N, 15, 15), -1.0)
            scan_batch(ob, p, att, dirs, RANGE, mask, out)
            for n in range(N):
                if mask[n]:
                    single = scan(p[n], att[n], *fields[n])
                    np.testing.assert_array_equal(out[n], single)
                else:
                    assert np.all(out[n] == -1.0)  # not scanned, left untouched
    finally:
        numba.set_num_threads(threads)
    assert np.sum(out[mask] < RANGE) > 100


def test_pad_obstacles():
    ob = pad_obstacles([(np.ones((2, 3)), [1.0, 2.0]), ([], [])])
    assert ob.sphere_center.shape == (2, 2, 3) and ob.sphere_radius.shape == (2, 2)
    assert ob.n_spheres.tolist() == [2, 0]
    np.testing.assert_array_equal(ob.sphere_radius, [[1.0, 2.0], [0.0, 0.0]])
    assert pad_obstacles([([], [])], m_max=4).sphere_center.shape == (1, 4, 3)
    with pytest.raises(ValueError, match="m_max"):
        pad_obstacles([(np.ones((2, 3)), [1.0, 2.0])], m_max=1)
