import numpy as np
import pytest

from hpm.plant.kinematics import inverse_kinematics
from hpm.plant.parameters import Rig
from hpm.systems.contour import ContourError, link_space_path, nearest_point
from hpm.systems.trajectories import PaperTrajectory


def circle(radius):
    def curve(s):
        s = np.asarray(s, float)
        c, sn, z = np.cos(s), np.sin(s), np.zeros_like(s)
        return (np.stack([radius * c, radius * sn, z], -1), np.stack([-radius * sn, radius * c, z], -1),
                np.stack([-radius * c, -radius * sn, z], -1))
    return curve


def helix(radius, pitch):
    def curve(s):
        s = np.asarray(s, float)
        c, sn, z = np.cos(s), np.sin(s), np.zeros_like(s)
        return (np.stack([radius * c, radius * sn, pitch * s], -1),
                np.stack([-radius * sn, radius * c, pitch + z], -1),
                np.stack([-radius * c, -radius * sn, z], -1))
    return curve


def line(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)

    def curve(s):
        s = np.asarray(s, float)[..., None]
        return a + s * b, b + 0 * s, 0 * s + 0 * b
    return curve


@pytest.mark.parametrize("phi, rho, h", [(0.3, 0.08, 0.01), (1.2, 0.12, -0.02), (2.0, 0.1, 0.0)])
def test_circle_distance(phi, rho, h):
    radius = 0.1
    point = np.array([rho * np.cos(phi), rho * np.sin(phi), h])
    s = nearest_point(circle(radius), point, phi + 0.2, phi - 1.0, phi + 1.0)
    assert s == pytest.approx(phi, abs=1e-10)
    dist = np.linalg.norm(circle(radius)(s)[0] - point)
    assert dist == pytest.approx(np.hypot(rho - radius, h), abs=1e-12)


@pytest.mark.parametrize("s0, d", [(0.5, 0.004), (3.0, 0.02), (7.0, 0.05)])
def test_helix_distance_along_principal_normal(s0, d):
    radius, pitch = 0.1, 0.0023  # turns 14.5 mm apart, like trajectory 2's link path
    curve = helix(radius, pitch)
    p = curve(s0)[0]
    normal = -np.array([np.cos(s0), np.sin(s0), 0.0])
    point = p + d * normal
    s = nearest_point(curve, point, s0 - 0.3, s0 - 1.5, s0 + 1.5)
    assert s == pytest.approx(s0, abs=1e-9)
    assert np.linalg.norm(curve(s)[0] - point) == pytest.approx(d, abs=1e-12)


def test_straight_line_distance():
    a, b = np.array([0.6, 0.6, 0.6]), np.array([0.01, 0.02, -0.005])
    point = np.array([0.63, 0.58, 0.61])
    s = nearest_point(line(a, b), point, 0.0, -10.0, 10.0)
    foot = a + b * ((point - a) @ b / (b @ b))
    np.testing.assert_allclose(line(a, b)(s)[0], foot, atol=1e-12)


def test_trajectory2_link_path_against_dense_search(rig):
    traj = PaperTrajectory(2)
    curve = link_space_path(traj, rig)
    rng = np.random.default_rng(5)
    window = 0.5
    worst = 0.0
    for t in rng.uniform(0.5, 9.5, 15):
        actual = curve(t)[0] + rng.normal(0, 0.006, 3)  # errors of a few mm
        s = nearest_point(curve, actual, t, t - window, t + window)
        grid = np.linspace(t - window, t + window, 100001)
        brute = np.min(np.linalg.norm(curve(grid)[0] - actual, axis=-1))
        mine = np.linalg.norm(curve(s)[0] - actual)
        assert mine <= brute + 1e-12
        worst = max(worst, brute - mine)
    assert worst < 1e-9


def test_contour_error_block_returns_vector_to_nearest_point(rig):
    traj = PaperTrajectory(2)
    block = ContourError(traj, rig, window=0.5, period=0.01, horizon=4.0)
    context = block.CreateDefaultContext()
    t = 3.21
    context.SetTime(t)
    actual = inverse_kinematics(traj.evaluate(t + 0.02)[0], rig) + np.array([0.003, -0.002, 0.001])
    block.get_input_port_measured_lengths().FixValue(context, actual)
    _, err = block.compute(context)
    # A direct feedthrough of the reading and the time: no state, no event.
    assert context.num_total_states() == 0 and block.HasDirectFeedthrough(0, 0)
    np.testing.assert_array_equal(block.get_output_port_contour_error().Eval(context), err)
    curve = link_space_path(traj, rig)
    s = nearest_point(curve, actual, t, t - 0.5, t + 0.5)
    np.testing.assert_allclose(err, curve(s)[0] - actual, atol=1e-12)
    # Perpendicular to the path at the nearest point, and shorter than the tracking error.
    assert abs(err @ curve(s)[1]) < 1e-9 * np.linalg.norm(curve(s)[1])
    assert np.linalg.norm(err) < np.linalg.norm(inverse_kinematics(traj.evaluate(t)[0], rig) - actual)


def test_quintic_path_point_queries_match_the_vectorised_ones():
    from hpm.systems.tables import QuinticPath

    curve = QuinticPath(lambda s: (np.stack([np.sin(s), np.cos(2 * s), s * s], -1),
                                   np.stack([np.cos(s), -2 * np.sin(2 * s), 2 * s], -1),
                                   np.stack([-np.sin(s), -4 * np.cos(2 * s), 2 + 0 * s], -1)),
                        3.0, 0.01)
    for s in (0.0, 0.0137, 1.5, 2.9999, 3.0, 3.4):  # the last one past the horizon
        for fast, slow in zip(curve.at(s), curve(np.float64(s))):
            np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-13)


def test_compiled_search_matches_the_python_arithmetic_to_the_bit(rig):
    """The compiled kernels (hpm.systems.path_search) against the same
    interpolant evaluated in Python: Newton by ``_newton_one`` on
    ``QuinticPath.at``, ``P`` and ``P''`` by ``at``, and the bounds between
    nodes by numpy on the node table, over 300 points off trajectory 2's
    link path (some lagging past the window)."""
    import math

    from hpm.systems import path_search
    from hpm.systems.contour import _is_nearest_by_bounds, _newton_one
    from hpm.systems.tables import QuinticPath

    path = QuinticPath(link_space_path(PaperTrajectory(2), rig), 6.0, 0.01)
    rng = np.random.default_rng(11)
    window = 0.5
    certificate = path.nearest_certificate(2 * window)
    proved = 0
    for _ in range(300):
        t = float(np.round(rng.uniform(0.6, 5.0) / 0.01) * 0.01)
        point = (path.at(t + rng.uniform(-0.6, 0.6))[0] + rng.normal(0.0, 3e-3, 3)).tolist()
        s, ok, value, _ = path.certified_newton(point, t, t - window, t + window, 1e-10,
                                                certificate)
        assert (s, ok) == _newton_one(path, point, t, t - window, t + window, 1e-10)
        p, _, second = path.at(s)
        assert value == p and tuple(path_search.second_derivative(path.rows, path.step, s)) == second
        d_s = sum((v - x) * (v - x) for v, x in zip(value, point))
        # The bounds of _is_nearest_by_bounds, in numpy.
        h, segments = path.step, len(path.local_bounds)
        j = min(int(s / h), segments - 1)
        low2, speed, acceleration, jerk = path.local_bounds[j]
        curving = sum((v - x) * f for v, x, f in zip(value, point, second))
        first, last = int((t - window) / h), min(math.ceil((t + window) / h), segments)
        squared = np.sum((path.nodes[first:last + 1] - point) ** 2, axis=1)
        bound = (squared - path.node_margin[first:last + 1]
                 - path.node_margin_per_m[first:last + 1] * np.sqrt(squared))
        outside = np.r_[bound[:max(j - first, 0)], bound[j + 2 - first:]]
        expected = bool(low2 + curving - 2 * h * (math.sqrt(d_s) * jerk + speed * acceleration) > 0
                        and np.all(outside > d_s * (1 + 1e-9) + 1e-20))
        got = _is_nearest_by_bounds(path, point, s, value, d_s, t - window, t + window)
        assert got == expected
        proved += got
    assert 100 < proved < 290  # both outcomes are exercised


def test_contour_error_of_the_first_reading_needs_no_event(rig):
    # With noisy sensors the first reading is off the path; the first command
    # must see its contour error, and it does with no event or state to set.
    traj = PaperTrajectory(1)
    block = ContourError(traj, rig, window=0.5, period=0.01, horizon=1.0, hold=True)
    context = block.CreateDefaultContext()
    reading = inverse_kinematics(traj.evaluate(0.0)[0], rig) + np.array([1e-4, -5e-5, 0.0])
    block.get_input_port_measured_lengths().FixValue(context, reading)
    curve = link_space_path(traj, rig)
    s = nearest_point(curve, reading, 0.0, 0.0, 0.5)
    error = block.get_output_port_contour_error().Eval(context)
    np.testing.assert_allclose(error, curve(s)[0] - reading, atol=1e-12)
    assert np.linalg.norm(error) > 1e-5
    # Held: the same window until the next sample instant, a new one at it.
    context.SetTime(0.0099)
    np.testing.assert_array_equal(block.get_output_port_contour_error().Eval(context), error)
    context.SetTime(0.6049)  # sample 60: the window is [0.1, 1.1], the start left behind
    s = nearest_point(curve, reading, None, 0.1, 1.1)
    moved = block.get_output_port_contour_error().Eval(context)
    np.testing.assert_allclose(moved, curve(s)[0] - reading, atol=1e-12)
    assert np.linalg.norm(moved) > 2 * np.linalg.norm(error)


def _dense_nearest(curve, points, lows, highs, step=2e-3):
    """Independent reference, all points at once: the exact path scanned every
    ``step`` over each window, the best cell refined by golden-section
    minimisation of the distance (to 1e-13 s)."""
    n = int(np.ceil(np.max(highs - lows) / step)) + 1
    grid = lows[:, None] + (highs - lows)[:, None] * np.linspace(0.0, 1.0, n)[None, :]
    d = np.linalg.norm(curve(grid)[0] - points[:, None, :], axis=-1)
    k = np.argmin(d, axis=1)
    rows = np.arange(len(points))
    a, b = grid[rows, np.maximum(k - 1, 0)], grid[rows, np.minimum(k + 1, n - 1)]

    def dist(s):
        return np.linalg.norm(curve(s)[0] - points, axis=-1)

    ratio = (np.sqrt(5.0) - 1.0) / 2.0
    c, e = b - ratio * (b - a), a + ratio * (b - a)
    fc, fe = dist(c), dist(e)
    for _ in range(80):
        left = fc < fe
        b, a = np.where(left, e, b), np.where(left, a, c)
        c, e = np.where(left, b - ratio * (b - a), e), np.where(left, c, a + ratio * (b - a))
        fc, fe = np.where(left, dist(c), fe), np.where(left, fc, dist(e))
    return np.minimum(np.minimum(fc, fe), d[rows, k])


def _waypoint_path():
    from hpm.systems.trajectories import WaypointTrajectory

    return WaypointTrajectory([0.0, 1.5, 3.0, 4.5, 6.0],
                              [[0.60, 0.0, 0.0], [0.68, 0.08, -0.05], [0.62, -0.06, 0.07],
                               [0.70, 0.05, 0.05], [0.64, 0.0, 0.0]])


def _path_of(which, rig):
    """(trajectory, rig, duration): the paper's paths, a waypoint path, and the
    hexapod's roll-and-yaw motion on its six-dimensional length path."""
    if which == "hexapod":
        from hpm.plant.scenario import load_scenario
        from hpm.systems.motions import resolve_path

        hexapod = load_scenario("hexapod")
        return resolve_path("roll_yaw", hexapod), hexapod.rig, 6.0
    if which == "waypoints":
        return _waypoint_path(), rig, 6.0
    return PaperTrajectory(int(which)), rig, 10.0


@pytest.mark.parametrize("which", ["1", "2", "waypoints", "hexapod"])
def test_contour_search_finds_the_nearest_point_in_its_window(rig, which):
    """3000 points up to 20 mm off the path and lagging or leading it by up to
    0.6 s: the block and contour_errors give the in-window distance of a
    dense scan refined by local minimisation, to 1e-9 m."""
    from hpm.systems.contour import contour_errors

    traj, rig, duration = _path_of(which, rig)
    window, period = 0.5, 0.01
    curve = link_space_path(traj, rig)
    rng = np.random.default_rng(11)
    n = 3000
    times = np.round(rng.uniform(0.0, duration, n) / period) * period
    lag = rng.uniform(-0.6, 0.6, n)
    offsets = rng.normal(size=(n, len(curve(np.zeros(1))[0][0])))
    offsets *= (rng.uniform(0.0, 0.02, n) / np.linalg.norm(offsets, axis=1))[:, None]
    points = curve(np.clip(times + lag, 0.0, duration))[0] + offsets
    errors = contour_errors(traj, rig, times, points, window)
    block = ContourError(traj, rig, window=window, period=period, horizon=duration, hold=True)
    context = block.CreateDefaultContext()
    reference = np.concatenate([
        _dense_nearest(curve, points[i:i + 500], np.maximum(times[i:i + 500] - window, 0.0),
                       times[i:i + 500] + window) for i in range(0, n, 500)])
    worst_vectorised = np.max(np.linalg.norm(errors, axis=1) - reference)
    worst_block = 0.0
    for k in range(n):
        t = times[k]
        context.SetTime(t)
        block.get_input_port_measured_lengths().FixValue(context, points[k])
        worst_block = max(worst_block, np.linalg.norm(block.compute(context)[1]) - reference[k])
    assert worst_vectorised < 1e-9
    assert worst_block < 1e-9


def test_segment_bounds_hold_between_the_nodes():
    """The per-segment bounds on |P'|, |P''| and |P'''| of the quintic hold
    at 200 points inside every segment, and are within 10 % of what they see."""
    from hpm.systems.tables import QuinticPath

    path = QuinticPath(link_space_path(PaperTrajectory(1), Rig()), 3.0, 0.01)
    h, c = path.step, path._coeffs
    u = np.linspace(0.0, 1.0, 201)[:, None, None]
    c1, c2, c3, c4, c5 = (c[None, :, k] for k in range(1, 6))
    first = np.linalg.norm(c1 + 2 * c2 * u + 3 * c3 * u**2 + 4 * c4 * u**3 + 5 * c5 * u**4, axis=-1) / h
    second = np.linalg.norm(2 * c2 + 6 * c3 * u + 12 * c4 * u**2 + 20 * c5 * u**3, axis=-1) / h**2
    third = np.linalg.norm(6 * c3 + 24 * c4 * u + 60 * c5 * u**2, axis=-1) / h**3
    assert np.all(path.low_speed <= first.min(axis=0))
    assert np.all(path.high_speed >= first.max(axis=0))
    assert np.all(path.high_acceleration >= second.max(axis=0))
    assert np.all(path.high_jerk >= third.max(axis=0))
    np.testing.assert_allclose(path.low_speed, first.min(axis=0), rtol=0.1)
    np.testing.assert_allclose(path.high_speed, first.max(axis=0), rtol=0.1)


@pytest.mark.parametrize("which", ["1", "coil"])
def test_certificates_accept_only_the_nearest_point(rig, which):
    """Points up to 10 mm off a path, lagging or leading it, some beyond the
    window: wherever either certificate accepts Newton's point (inside the
    window, or at an end where the distance rises into it), a dense scan of
    the window finds none nearer (to 1e-12 m). On trajectory 1 (slow turns) they accept nearly every
    sample; on a coil whose turns lie 6 mm apart some points are nearer the
    next turn, and neither accepts those."""
    from hpm.systems.tables import QuinticPath

    def rises_into_window(s, value, point, low, high):
        """At an end of the window, the distance rising into it (P' by ``at``)."""
        if s != low and s != high:
            return False
        slope = sum((v - x) * d for v, x, d in zip(value, point, path.at(s)[1]))
        return (s != low or slope >= 0.0) and (s != high or slope <= 0.0)

    window = 0.5
    if which == "1":
        exact = link_space_path(PaperTrajectory(1), rig)
    else:
        # 0.1 m radius, one turn per 0.5 s, 6 mm pitch: the next turn is in the window.
        w, pitch = 4 * np.pi, 0.006 / (4 * np.pi)
        exact = lambda s: (np.stack([0.1 * np.cos(w * s), 0.1 * np.sin(w * s), pitch * w * s], -1),
                           np.stack([-0.1 * w * np.sin(w * s), 0.1 * w * np.cos(w * s),
                                     pitch * w + 0 * s], -1),
                           np.stack([-0.1 * w * w * np.cos(w * s), -0.1 * w * w * np.sin(w * s),
                                     0 * s], -1))
    path = QuinticPath(exact, 6.0, 0.01)
    rng = np.random.default_rng(3)
    n = 600
    times = np.round(rng.uniform(0.6, 5.0, n) / 0.01) * 0.01
    offsets = rng.normal(size=(n, 3))
    offsets *= (rng.uniform(0.0, 0.01, n) / np.linalg.norm(offsets, axis=1))[:, None]
    points = path(times + rng.uniform(-0.7, 0.7, n))[0] + offsets
    reference = _dense_nearest(path, points, times - window, times + window, step=1e-3)
    certificate = path.nearest_certificate(2 * window)
    accepted = converged = wrong = 0
    for t, point, best in zip(times, points.tolist(), reference):
        s, ok, value, proof = path.certified_newton(point, t, t - window, t + window, 1e-10,
                                                    certificate)
        if not (ok and (t - window < s < t + window
                        or rises_into_window(s, value, point, t - window, t + window))):
            assert not proof  # the kernel proves only such points
            continue
        converged += 1
        if proof:
            accepted += 1
            d_s = sum((v - x) ** 2 for v, x in zip(value, point))
            wrong += np.sqrt(d_s) > best + 1e-12
    assert wrong == 0
    if which == "1":
        assert accepted >= 0.95 * converged
    else:
        assert 0.1 * converged < accepted < converged

