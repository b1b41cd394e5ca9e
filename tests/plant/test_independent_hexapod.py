"""Self-checks of the independent hexapod reference (independent_hexapod.py).

Each test holds a number from the reference against a computation it does not
share: closed forms, finite differences, energy (its own expressions), virtual
work, Lagrange's equations from the energy alone, and every body's momentum
balance with the reactions the Newton-Euler solution returns.
"""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import independent_hexapod as hx

# Central first-derivative weights, 8th order: f' = sum_k w_k (f(t+kh) - f(t-kh)) / h.
FD8 = np.array([4 / 5, -1 / 5, 4 / 105, -1 / 280])


def d_dt(f, t, h):
    """8th-order central difference of f (scalar or array valued) at t."""
    return sum(w * (np.asarray(f(t + k * h)) - np.asarray(f(t - k * h)))
               for k, w in enumerate(FD8, start=1)) / h


def moved_rig(seed=20240607, shift=0.05, vary_inertia=False):
    """The reference layout with every joint moved by up to `shift` (random in a ball)."""
    rng = np.random.default_rng(seed)
    base, plat = hx.reference_geometry()

    def ball(k):
        d = rng.normal(size=(k, 3))
        d /= np.linalg.norm(d, axis=1)[:, None]
        return d * shift * rng.uniform(0, 1, (k, 1)) ** (1 / 3)

    extra = {}
    if vary_inertia:
        def vary(x, k=6):
            return x * rng.uniform(0.8, 1.2, k)
        A = rng.normal(size=(3, 3))
        extra = dict(barrel_mass=vary(12.0), barrel_length=vary(0.70), barrel_radius=vary(0.05),
                     barrel_com=vary(0.35), rod_mass=vary(6.0), rod_length=vary(0.70),
                     rod_radius=vary(0.02), rod_com=vary(0.35),
                     platform_com=np.array([0.02, -0.03, 0.10]),
                     platform_inertia=np.diag([20.0, 20.0, 35.0]) + 2.0 * (A + A.T) / 2)
    return hx.reference_rig(base_joints=base + ball(6), platform_joints=plat + ball(6), **extra)


def eight_leg_rig():
    """Eight legs (redundantly actuated), no symmetry."""
    rng = np.random.default_rng(8)
    b = np.radians(np.arange(8) * 45.0 + rng.uniform(-8, 8, 8))
    p = np.radians(np.arange(8) * 45.0 + 40.0 + rng.uniform(-8, 8, 8))
    base = np.column_stack([0.8 * np.cos(b), 0.8 * np.sin(b), rng.uniform(-0.03, 0.03, 8)])
    plat = np.column_stack([0.5 * np.cos(p), 0.5 * np.sin(p), rng.uniform(-0.03, 0.03, 8)])
    return hx.Rig(base_joints=base, platform_joints=plat)


RIGS = {
    "reference": hx.reference_rig(),
    "moved-6-6": moved_rig(),
    "moved-6-6-uneven-inertia": moved_rig(seed=7, vary_inertia=True),
}
SIX_LEG = list(RIGS)


@pytest.fixture(params=SIX_LEG)
def hexapod(request):
    return RIGS[request.param]


def smooth_motion(rig, seed=3, scale=1.0):
    """q(t) = home + two sines per coordinate; returns t -> (q, qd, qdd)."""
    rng = np.random.default_rng(seed)
    amp = scale * np.array([0.05, 0.05, 0.05, 0.08, 0.08, 0.10])[:, None] * np.array([0.6, 0.4])
    w = rng.uniform(4.0, 15.0, (6, 2))
    ph = rng.uniform(0.0, 2 * np.pi, (6, 2))

    def at(t):
        s, c = np.sin(w * t + ph), np.cos(w * t + ph)
        return (rig.home + (amp * s).sum(1), (amp * w * c).sum(1), -(amp * w**2 * s).sum(1))
    return at


def random_poses(rig, count, seed):
    """Seeded random poses near home with every leg inside the stroke."""
    rng = np.random.default_rng(seed)
    box = np.array([0.12, 0.12, 0.12, 0.2, 0.2, 0.3])
    out = []
    while len(out) < count:
        q = rig.home + rng.uniform(-1, 1, 6) * box
        l = hx.inverse_kinematics(q, rig)
        if l.min() >= rig.stroke[0] and l.max() <= rig.stroke[1]:
            out.append(q)
    return np.array(out)


def body_points(q, rig):
    """World points of each body, computed here from the conventions."""
    R = Rotation.from_euler("ZYX", [q[5], q[4], q[3]]).as_matrix()
    P = q[:3] + rig.platform_joints @ R.T
    L = P - rig.base_joints
    l = np.linalg.norm(L, axis=1)
    n = L / l[:, None]
    cb = rig.base_joints + rig.barrel_com[:, None] * n
    cr = rig.base_joints + (l - rig.rod_com)[:, None] * n
    cp = q[:3] + R @ rig.platform_com
    return dict(R=R, P=P, n=n, l=l, cb=cb, cr=cr, cp=cp)


def body_loads(q, rig, re):
    """Net force and net moment (about each body's centre of mass) on every body.

    Returns (forces, moments), each a list: barrel_i, rod_i for every leg, then the platform.
    """
    pts = body_points(q, rig)
    g = np.array([0.0, 0.0, -rig.gravity])
    F, M = [], []
    B = rig.base_joints
    for i in range(rig.n_legs):
        cb, cr, P, pp = pts["cb"][i], pts["cr"][i], pts["P"][i], re.prismatic_point[i]
        F.append(re.base_force[i] - re.prismatic_force[i] + rig.barrel_mass[i] * g)
        M.append(np.cross(B[i] - cb, re.base_force[i]) + re.base_torque[i]
                 - np.cross(pp - cb, re.prismatic_force[i]) - re.prismatic_torque[i])
        F.append(re.prismatic_force[i] + re.ball_force[i] + rig.rod_mass[i] * g)
        M.append(np.cross(pp - cr, re.prismatic_force[i]) + re.prismatic_torque[i]
                 + np.cross(P - cr, re.ball_force[i]))
    F.append(-re.ball_force.sum(0) + rig.platform_mass * g)
    M.append(-np.cross(pts["P"] - pts["cp"], re.ball_force).sum(0))
    return np.array(F), np.array(M)


def momenta(q, qd, rig):
    """Linear momentum and angular momentum about the centre of mass of every body,
    in the order of body_loads, from the energy's velocity expressions."""
    bv = hx.body_velocities(q, qd, rig)
    R = Rotation.from_euler("ZYX", [q[5], q[4], q[3]]).as_matrix()
    Ib_t, Ib_a = rig.barrel_inertia
    Ir_t, Ir_a = rig.rod_inertia
    p, H = [], []
    for i in range(rig.n_legs):
        Rb, wb = bv.barrel_rotation[i], bv.leg_omega_body[i]
        p.append(rig.barrel_mass[i] * bv.barrel_com_vel[i])
        H.append(Rb @ (np.array([Ib_t[i], Ib_t[i], Ib_a[i]]) * wb))
        p.append(rig.rod_mass[i] * bv.rod_com_vel[i])
        H.append(Rb @ (np.array([Ir_t[i], Ir_t[i], Ir_a[i]]) * wb))
    p.append(rig.platform_mass * bv.platform_com_vel)
    H.append(R @ rig.platform_inertia @ bv.platform_omega_body)
    return np.array(p), np.array(H)


# ---------------------------------------------------------------------------
# Conventions and kinematics
# ---------------------------------------------------------------------------

def test_home_leg_length():
    rig = RIGS["reference"]
    l = hx.inverse_kinematics(rig.home, rig)
    exact = math.sqrt(1.89 - 0.8 * math.cos(math.radians(35.0)))
    print(f"home leg length: {exact:.10f} m")
    assert np.max(np.abs(l - exact)) < 1e-14
    assert abs(exact - 1.1112) < 1e-4
    assert abs(hx.reference_home_length() - exact) < 1e-15


def test_rotation_convention():
    rng = np.random.default_rng(1)
    for _ in range(20):
        r, p, y = rng.uniform(-1, 1, 3)
        R_scipy = Rotation.from_euler("ZYX", [y, p, r]).as_matrix()  # intrinsic z-y'-x''
        assert np.max(np.abs(hx.rotation(r, p, y) - R_scipy)) < 1e-15


def test_joint_frames(hexapod):
    rig = hexapod
    pts = body_points(rig.home, rig)
    for i in range(rig.n_legs):
        RF = rig.joint_frames[i]
        assert np.max(np.abs(RF.T @ RF - np.eye(3))) < 1e-14
        assert abs(np.linalg.det(RF) - 1) < 1e-14
        a1 = np.cross([0, 0, 1], pts["n"][i])
        assert np.max(np.abs(RF[:, 0] - a1 / np.linalg.norm(a1))) < 1e-14
        assert np.max(np.abs(RF[:, 2] - pts["n"][i])) < 1e-14
    # at home every joint angle is zero and the barrel frame is the joint frame
    assert np.max(np.abs(hx.barrel_rotation(rig.home, rig) - rig.joint_frames)) < 1e-14


def test_ik_fk_round_trip(hexapod):
    rig = hexapod
    worst = 0.0
    for q in random_poses(rig, 100, seed=11):
        q_fk = hx.forward_kinematics(hx.inverse_kinematics(q, rig), rig)
        worst = max(worst, np.max(np.abs(q_fk - q)))
    print(f"IK/FK round trip worst |dq| = {worst:.2e}")
    assert worst < 1e-10


def test_jacobian_against_finite_differences(hexapod):
    rig = hexapod
    h = 1e-3
    worst = 0.0
    for q in random_poses(rig, 20, seed=12):
        J = hx.jacobian(q, rig)
        J_fd = np.column_stack([d_dt(lambda s: hx.inverse_kinematics(q + s * e, rig), 0.0, h)
                                for e in np.eye(6)])
        worst = max(worst, np.max(np.abs(J - J_fd)) / np.max(np.abs(J)))
    print(f"Jacobian vs FD worst relative = {worst:.2e}")
    assert worst < 1e-7


# ---------------------------------------------------------------------------
# The universal joint's spin
# ---------------------------------------------------------------------------

def test_joint_driven_spin(hexapod):
    """Away from home the barrel turns about its own axis; the joint's kinematics
    give omega, alpha; finite differences of R_barrel(t) and omega(t) agree."""
    rig = hexapod
    q0 = rig.home + np.array([0.08, -0.06, 0.05, 0.12, -0.10, 0.20])
    v0 = np.array([0.3, 0.2, -0.25, 0.6, -0.5, 0.8])
    a0 = np.array([1.0, -2.0, 1.5, 3.0, 2.0, -4.0])

    def state(t):
        return q0 + v0 * t + 0.5 * a0 * t**2, v0 + a0 * t, a0

    lm = hx.leg_motion(*state(0.0), rig)
    h = 1e-3
    Rd = d_dt(lambda t: hx.barrel_rotation(state(t)[0], rig), 0.0, h)
    Rb = hx.barrel_rotation(q0, rig)
    omega_fd = np.array([hx.vee(Rd[i] @ Rb[i].T) for i in range(rig.n_legs)])
    alpha_fd = d_dt(lambda t: hx.leg_motion(*state(t), rig).omega, 0.0, h)
    err_w = np.max(np.abs(omega_fd - lm.omega))
    err_a = np.max(np.abs(alpha_fd - lm.alpha))
    spin = np.einsum("ij,ij->i", lm.omega, lm.axis)
    spin_fd = np.einsum("ij,ij->i", omega_fd, lm.axis)
    print(f"spin along n [rad/s]: {np.array2string(spin, precision=4)}; "
          f"|omega - FD| = {err_w:.2e}, |alpha - FD| = {err_a:.2e}")
    assert err_w < 1e-7 * max(1.0, np.max(np.abs(lm.omega)))
    assert err_a < 1e-7 * max(1.0, np.max(np.abs(lm.alpha)))
    assert np.max(np.abs(spin - spin_fd)) < 1e-7
    # the spin is real (not the minimal n x n_dot) and is theta0_dot sin(theta1)
    assert np.max(np.abs(spin)) > 1e-2
    assert np.max(np.abs(spin - lm.theta_rate[:, 0] * np.sin(lm.theta[:, 1]))) < 1e-12
    no_spin = np.cross(lm.axis, lm.axis_rate)
    assert np.max(np.abs(omega_fd - no_spin)) > 1e-3
    # the velocities the energy uses give the same omega
    bv = hx.body_velocities(*state(0.0)[:2], rig)
    omega_e = np.einsum("nij,nj->ni", bv.barrel_rotation, bv.leg_omega_body)
    assert np.max(np.abs(omega_e - lm.omega)) < 1e-12


# ---------------------------------------------------------------------------
# Dynamics
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("gravity", [9.81, 0.0])
def test_power_balance(hexapod, gravity):
    """sum F_i l_dot_i = d/dt (T + V) along a smooth motion in all six coordinates."""
    rig = hx.Rig(**{**_fields(hexapod), "gravity": gravity})
    motion = smooth_motion(rig)
    h = 1e-3
    worst, spin_share = 0.0, 0.0
    for t in np.linspace(0.0, 2.0, 11):
        q, qd, qdd = motion(t)
        l = hx.inverse_kinematics(q, rig)
        assert rig.stroke[0] <= l.min() and l.max() <= rig.stroke[1]
        F = hx.inverse_dynamics(q, qd, qdd, rig)
        ld = hx.jacobian(q, rig) @ qd
        dE = d_dt(lambda s: sum(hx.energy(*motion(s)[:2], rig)), t, h)
        worst = max(worst, abs(F @ ld - dE) / np.sum(np.abs(F * ld)))
        # the joint-driven spin's own share of dT/dt, sum I_axial s ds/dt with s = omega . n:
        # the tolerance must be small enough to see it
        lm = hx.leg_motion(q, qd, qdd, rig)
        Ia = rig.barrel_inertia[1] + rig.rod_inertia[1]
        s = np.einsum("ij,ij->i", lm.omega, lm.axis)
        s_dot = np.einsum("ij,ij->i", lm.alpha, lm.axis)
        spin_share = max(spin_share, abs(np.sum(Ia * s * s_dot)) / np.sum(np.abs(F * ld)))
    print(f"power balance worst relative = {worst:.2e} (spin term up to {spin_share:.1e})")
    assert worst < 1e-9
    assert spin_share > 10 * 1e-9


def test_lagrange_equations(hexapod):
    """J^T F = d/dt(dT/dqd) - dT/dq, with T from energy() alone, gravity off
    (gravity's part is linear and separate: test_statics_virtual_work)."""
    rig = hx.Rig(**{**_fields(hexapod), "gravity": 0.0})
    motion = smooth_motion(rig, seed=5)
    E6 = np.eye(6)

    def T(q, qd):
        return hx.energy(q, qd, rig)[0]

    def momentum(t):  # T is quadratic in qd: the central difference with step 1 is exact
        q, qd, _ = motion(t)
        return np.array([0.5 * (T(q, qd + e) - T(q, qd - e)) for e in E6])

    h = 1e-3
    worst = 0.0
    for t in np.linspace(0.1, 1.9, 4):
        q, qd, qdd = motion(t)
        dp = d_dt(momentum, t, h)
        dTdq = np.array([d_dt(lambda s: T(q + s * e, qd), 0.0, h) for e in E6])
        Q = dp - dTdq
        JtF = hx.jacobian(q, rig).T @ hx.inverse_dynamics(q, qd, qdd, rig)
        worst = max(worst, np.max(np.abs(JtF - Q)) / np.max(np.abs(Q)))
    print(f"Lagrange vs Newton-Euler worst relative = {worst:.2e}")
    assert worst < 1e-9


def test_eliminated_equals_assembled(hexapod):
    """The leg-by-leg elimination and the one assembled system give the same reactions."""
    rig = hexapod
    motion = smooth_motion(rig, seed=4)
    worst = 0.0
    for t in np.linspace(0.0, 2.0, 5):
        a = hx.newton_euler(*motion(t), rig)
        b = hx.newton_euler(*motion(t), rig, method="assembled")
        scale = np.max(np.abs(a.ball_force))
        for name in a.__dataclass_fields__:
            worst = max(worst, np.max(np.abs(getattr(a, name) - getattr(b, name))) / scale)
    print(f"eliminated vs assembled worst relative = {worst:.2e}")
    assert worst < 1e-11


def test_every_body_momentum_balance(hexapod):
    """Each body: d(m v)/dt = net force, dH_c/dt = net moment about its centre of mass,
    with the reactions of the Newton-Euler solution and momenta from the energy's velocities."""
    rig = hexapod
    motion = smooth_motion(rig, seed=9)
    h = 1e-3
    worst_f = worst_m = 0.0
    for t in np.linspace(0.0, 2.0, 7):
        q, qd, qdd = motion(t)
        re = hx.newton_euler(q, qd, qdd, rig)
        F, M = body_loads(q, rig, re)
        dp = d_dt(lambda s: momenta(*motion(s)[:2], rig)[0], t, h)
        dH = d_dt(lambda s: momenta(*motion(s)[:2], rig)[1], t, h)
        fs = np.max(np.abs(re.ball_force))
        worst_f = max(worst_f, np.max(np.abs(F - dp)) / fs)
        worst_m = max(worst_m, np.max(np.abs(M - dH)) / fs)   # moments per 1 m lever
    print(f"body momentum balance worst relative: force {worst_f:.2e}, moment {worst_m:.2e}")
    assert worst_f < 1e-8 and worst_m < 1e-8


def test_statics_equilibrium(hexapod):
    """At rest every body's forces and moments (about the world origin) sum to zero,
    the joints carry only what they can, and statics = inverse_dynamics(q, 0, 0)."""
    rig = hexapod
    weight = rig.gravity * (rig.platform_mass + np.sum(rig.barrel_mass + rig.rod_mass))
    z = np.zeros(6)
    worst = 0.0
    for q in random_poses(rig, 10, seed=13):
        re = hx.static_reactions(q, rig)
        pts = body_points(q, rig)
        F, M = body_loads(q, rig, re)
        centres = np.vstack([np.column_stack([pts["cb"], pts["cr"]]).reshape(-1, 3), pts["cp"]])
        M_origin = M + np.cross(centres, F)         # moments moved to the world origin
        worst = max(worst, np.max(np.abs(F)) / weight, np.max(np.abs(M_origin)) / weight)
        lm = hx.leg_motion(q, z, z, rig)
        assert np.max(np.abs(np.einsum("ij,ij->i", re.base_torque, lm.a1))) < 1e-12 * weight
        assert np.max(np.abs(np.einsum("ij,ij->i", re.base_torque, lm.a2))) < 1e-12 * weight
        assert np.max(np.abs(np.einsum("ij,ij->i", re.prismatic_force, pts["n"])
                             - re.leg_forces)) < 1e-12 * weight
        assert np.max(np.abs(hx.statics(q, rig) - hx.inverse_dynamics(q, z, z, rig))) < 1e-12 * weight
    print(f"statics worst residual / weight = {worst:.2e}")
    assert worst < 1e-9


def test_statics_virtual_work(hexapod):
    """J^T F = dV/dq at rest."""
    rig = hexapod
    worst = 0.0
    for q in random_poses(rig, 5, seed=14):
        F = hx.statics(q, rig)
        dV = np.array([d_dt(lambda s: hx.energy(q + s * e, np.zeros(6), rig)[1], 0.0, 1e-3)
                       for e in np.eye(6)])
        worst = max(worst, np.max(np.abs(hx.jacobian(q, rig).T @ F - dV)) / np.max(np.abs(dV)))
    print(f"statics vs virtual work worst relative = {worst:.2e}")
    assert worst < 1e-9


def test_reference_statics_at_home_closed_form():
    """By symmetry all six forces are equal at home; the z row of virtual work gives them:
    F = g l / (6 z) [m_p + 6 (m_b d_b h^2 / l^3 + m_r (1 - d_r h^2 / l^3))], h^2 = l^2 - z^2."""
    rig = RIGS["reference"]
    l, z = hx.reference_home_length(), 1.0
    k = (l**2 - z**2) / l**3
    F_exact = 9.81 * l / (6 * z) * (250.0 + 6 * (12.0 * 0.35 * k + 6.0 * (1 - 0.35 * k)))
    F = hx.statics(rig.home, rig)
    print(f"home static leg force {F_exact:.6f} N")
    assert np.max(np.abs(F - F_exact)) < 1e-9 * F_exact


# ---------------------------------------------------------------------------
# More legs than six
# ---------------------------------------------------------------------------

def test_eight_legs_least_force_solution():
    """N = 8: the forces satisfy every body's balance and Lagrange's z, and they are the
    least-norm set (orthogonal to the self-stressed sets, the null space of J^T)."""
    rig = eight_leg_rig()
    motion = smooth_motion(rig, seed=21, scale=0.5)
    h = 1e-3
    worst_p = worst_b = worst_null = 0.0
    for t in np.linspace(0.0, 1.0, 4):
        q, qd, qdd = motion(t)
        re = hx.newton_euler(q, qd, qdd, rig)
        J = hx.jacobian(q, rig)
        ld = J @ qd
        dE = d_dt(lambda s: sum(hx.energy(*motion(s)[:2], rig)), t, h)
        worst_p = max(worst_p, abs(re.leg_forces @ ld - dE) / np.sum(np.abs(re.leg_forces * ld)))
        F, M = body_loads(q, rig, re)
        dp = d_dt(lambda s: momenta(*motion(s)[:2], rig)[0], t, h)
        dH = d_dt(lambda s: momenta(*motion(s)[:2], rig)[1], t, h)
        fs = np.max(np.abs(re.ball_force))
        worst_b = max(worst_b, np.max(np.abs(F - dp)) / fs, np.max(np.abs(M - dH)) / fs)
        U = np.linalg.svd(J)[0]
        worst_null = max(worst_null, np.max(np.abs(U[:, 6:].T @ re.leg_forces))
                         / np.linalg.norm(re.leg_forces))
    print(f"8 legs: power {worst_p:.2e}, body balance {worst_b:.2e}, null-space part {worst_null:.2e}")
    assert worst_p < 1e-9 and worst_b < 1e-8 and worst_null < 1e-10


def _fields(rig):
    return {k: getattr(rig, k) for k in (
        "base_joints", "platform_joints", "home", "barrel_mass", "barrel_length",
        "barrel_radius", "barrel_com", "rod_mass", "rod_length", "rod_radius", "rod_com",
        "platform_mass", "platform_com", "platform_inertia", "gravity", "stroke")}
