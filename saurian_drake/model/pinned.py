"""The pinned model of eqs. (1), (7)-(8), compiled, over the kernels' terms.

`saurian_drake.model.kernels` gives the floating plant's quantities at one
configuration; these numba functions project them onto the stance-foot
constraint exactly as `dynamics.PinnedDynamics` does with plant queries (the
reference the tests hold them to): v = T v_s, D = TᵀMT, G = -Tᵀτ_g, and the
plastic impact of the swing foot. Here the stance leg is chosen by index, not
by relabelling a left-stance model, so nothing assumes a symmetric robot.

Every function takes station-order states (conventions note) and returns
role order q_s = [h_stance, h_swing, k_stance, k_swing, q_T] where it says so.
`stance` is 0 for the left leg, 1 for the right.
"""

import math

import numpy as np

from saurian_drake.model.jit import jit
from saurian_drake.model.kernels import CV, FOOT_AXIS, FOOT_J, FOOT_JDOT_V, FOOT_P, FOOT_W, TAU_G, M

# Station indices of q_s's roles, per stance leg.
ROLES = np.array([[3, 4, 5, 6, 2], [4, 3, 6, 5, 2]], dtype=np.int64)

_M0, _G0, _P0, _J0, _A0, _W0 = (
    M.start,
    TAU_G.start,
    FOOT_P.start,
    FOOT_J.start,
    FOOT_AXIS.start,
    FOOT_W.start,
)
_CV0, _JDV0 = CV.start, FOOT_JDOT_V.start


@jit
def mass_matrix(terms):
    return terms[_M0 : _M0 + 49].reshape(7, 7)


@jit
def foot_jacobian(terms, foot):
    """Translational Jacobian (2 x 7, rows x, z) of a foot."""
    return terms[_J0 + 14 * foot : _J0 + 14 * foot + 14].reshape(2, 7)


@jit
def foot_position(terms, foot):
    """A foot's [x, z] relative to the hip (m)."""
    return terms[_P0 + 2 * foot : _P0 + 2 * foot + 2]


@jit
def solve(A, b):
    """x with A x = b, by Gaussian elimination with partial pivoting.

    For the small systems of a tick: no allocation beyond copies of A and b,
    no LAPACK call.
    """
    x = b.copy()
    solve_in_place(A.copy(), x)
    return x


@jit
def solve_in_place(A, x):
    """`solve` without its copies: x holds b on entry and the solution on
    return; A is overwritten by its elimination."""
    n = x.shape[0]
    for k in range(n):
        pivot = k
        for i in range(k + 1, n):
            if abs(A[i, k]) > abs(A[pivot, k]):
                pivot = i
        if pivot != k:
            for j in range(n):
                A[k, j], A[pivot, j] = A[pivot, j], A[k, j]
            x[k], x[pivot] = x[pivot], x[k]
        for i in range(k + 1, n):
            f = A[i, k] / A[k, k]
            for j in range(k, n):
                A[i, j] -= f * A[k, j]
            x[i] -= f * x[k]
    for k in range(n - 1, -1, -1):
        s = x[k]
        for j in range(k + 1, n):
            s -= A[k, j] * x[j]
        x[k] = s / A[k, k]


@jit
def tangent(terms, stance):
    """T (7 x 5) with v = T v_s for the stance foot pinned."""
    J = foot_jacobian(terms, stance)
    roles = ROLES[stance]
    T = np.zeros((7, 5))
    for i in range(5):
        T[roles[i], i] = 1.0
        T[0, i] -= J[0, roles[i]]
        T[1, i] -= J[1, roles[i]]
    return T


@jit
def pinned_mass_gravity(terms, stance):
    """(D, G) of eq. (1) in role order: D = TᵀMT (5 x 5), G = -Tᵀτ_g (5)."""
    D = np.empty((5, 5))
    G = np.empty(5)
    pinned_mass_gravity_into(terms, stance, np.empty((7, 5)), D, G)
    return D, G


@jit
def pinned_mass_gravity_into(terms, stance, MT, D, G):
    """`pinned_mass_gravity` into D (5 x 5) and G (5), with MT (7 x 5) as scratch.

    T is the identity on the roles' rows less the stance foot's Jacobian in
    the hip's rows, which these loops use instead of forming it.
    """
    Mm = mass_matrix(terms)
    J = foot_jacobian(terms, stance)
    tau = terms[_G0 : _G0 + 7]
    roles = ROLES[stance]
    for j in range(5):
        c = roles[j]
        for r in range(7):
            MT[r, j] = Mm[r, c] - Mm[r, 0] * J[0, c] - Mm[r, 1] * J[1, c]
    for i in range(5):
        c = roles[i]
        for j in range(5):
            D[i, j] = MT[c, j] - J[0, c] * MT[0, j] - J[1, c] * MT[1, j]
        G[i] = -(tau[c] - J[0, c] * tau[0] - J[1, c] * tau[1])


@jit
def pinned_bias(terms, bias, stance):
    """C_v of eq. (1) in role order (5): Tᵀ(C v + M a_b), a_b = -J̇v in the hip's rows.

    `bias` is the kernels' `bias_terms` at the pinned velocity (the stance
    foot at rest), as `dynamics.PinnedDynamics` projects it.
    """
    Mm = mass_matrix(terms)
    J = foot_jacobian(terms, stance)
    jdv = bias[_JDV0 + 2 * stance : _JDV0 + 2 * stance + 2]
    h = np.empty(7)
    for r in range(7):
        h[r] = bias[_CV0 + r] - Mm[r, 0] * jdv[0] - Mm[r, 1] * jdv[1]
    roles = ROLES[stance]
    C = np.empty(5)
    for i in range(5):
        c = roles[i]
        C[i] = h[c] - J[0, c] * h[0] - J[1, c] * h[1]
    return C


@jit
def _hip_motion(terms, stance, v):
    """(x, z, ẋ, ż) of the hip relative to the pinned stance foot (m, m/s).

    Only the joints' part of v moves it: the hip is where the foot is not.
    """
    J = foot_jacobian(terms, stance)
    p = foot_position(terms, stance)
    xd = 0.0
    zd = 0.0
    for k in range(2, 7):
        xd -= J[0, k] * v[k]
        zd -= J[1, k] * v[k]
    return -p[0], -p[1], xd, zd


@jit
def theta_acceleration(terms, bias, stance, v):
    """(g (5), r) with Θ̈ = g · q̈_s + r for the stance foot pinned.

    Θ = atan2(z, x) of p = hip - stance foot; the foot at rest, p̈ is the
    hip's acceleration, -Σ J_c q̈_c - J̇v over the roles' columns c. `bias`
    is the kernels' at the station-order velocity `v` (7).
    """
    J = foot_jacobian(terms, stance)
    x, z, xd, zd = _hip_motion(terms, stance, v)
    rr = x * x + z * z
    theta_dot = (x * zd - z * xd) / rr
    roles = ROLES[stance]
    g = np.empty(5)
    for i in range(5):
        c = roles[i]
        g[i] = (z * J[0, c] - x * J[1, c]) / rr
    jdv = bias[_JDV0 + 2 * stance : _JDV0 + 2 * stance + 2]
    r = (z * jdv[0] - x * jdv[1]) / rr - 2.0 * (x * xd + z * zd) * theta_dot / rr
    return g, r


@jit
def theta_joint_acceleration(terms, bias, stance, v, D, G):
    """(w (4), r₀) with Θ̈ = w · q̈_b + r₀: q̈_T eliminated with the unactuated row
    of eq. (1), D₅ q̈_s + C₅ + G₅ = 0 (D, G of `pinned_mass_gravity`)."""
    w = np.empty(4)
    return w, theta_joint_acceleration_into(terms, bias, stance, v, D, G, w)


@jit
def theta_joint_acceleration_into(terms, bias, stance, v, D, G, w):
    """`theta_joint_acceleration`, w written into `w` (4); returns r₀.

    `theta_acceleration` and the q_T row of `pinned_bias`, inline: this runs
    in every control tick, so it allocates nothing.
    """
    J = foot_jacobian(terms, stance)
    Mm = mass_matrix(terms)
    x, z, xd, zd = _hip_motion(terms, stance, v)
    rr = x * x + z * z
    theta_dot = (x * zd - z * xd) / rr
    jdv_x, jdv_z = bias[_JDV0 + 2 * stance], bias[_JDV0 + 2 * stance + 1]
    r = (z * jdv_x - x * jdv_z) / rr - 2.0 * (x * xd + z * zd) * theta_dot / rr
    # C₅ = Tᵀ(C v + M a_b) on q_T's column of T (station index 2).
    h0 = bias[_CV0] - Mm[0, 0] * jdv_x - Mm[0, 1] * jdv_z
    h1 = bias[_CV0 + 1] - Mm[1, 0] * jdv_x - Mm[1, 1] * jdv_z
    h2 = bias[_CV0 + 2] - Mm[2, 0] * jdv_x - Mm[2, 1] * jdv_z
    c5 = h2 - J[0, 2] * h0 - J[1, 2] * h1
    g5 = (z * J[0, 2] - x * J[1, 2]) / rr  # ∂Θ/∂q_T
    roles = ROLES[stance]
    for i in range(4):
        c = roles[i]
        w[i] = (z * J[0, c] - x * J[1, c]) / rr - g5 * D[4, i] / D[4, 4]
    return r - g5 * (c5 + G[4]) / D[4, 4]


@jit
def role_values(x, stance):
    """q_s or v_s (5, role order) from a station-order q or v (7)."""
    out = np.empty(5)
    role_values_into(x, stance, out)
    return out


@jit
def role_values_into(x, stance, out):
    """`role_values` into `out`: its first len(out) (at most 5) roles."""
    roles = ROLES[stance]
    for i in range(out.shape[0]):
        out[i] = x[roles[i]]


@jit
def theta_rate(terms, stance, v):
    """(Θ, Θ̇) with the stance foot pinned, from station-order v (7)."""
    x, z, xd, zd = _hip_motion(terms, stance, v)
    return math.atan2(z, x), (x * zd - z * xd) / (x * x + z * z)


@jit
def feet(terms, y):
    """World [x, z] positions (2 x 2) and velocities (2 x 2) of the feet.

    From the station-order state y (14), the hip free (no foot pinned).
    """
    p = np.empty((2, 2))
    pd = np.empty((2, 2))
    for foot in range(2):
        p[foot, 0], p[foot, 1], pd[foot, 0], pd[foot, 1] = foot_motion(terms, y, foot)
    return p, pd


@jit
def foot_motion(terms, y, foot):
    """(x, z, ẋ, ż) of one foot in the world (m, m/s), as `feet` gives them."""
    J = foot_jacobian(terms, foot)
    rel = foot_position(terms, foot)
    xd = 0.0
    zd = 0.0
    for k in range(7):
        xd += J[0, k] * y[7 + k]
    for k in range(7):
        zd += J[1, k] * y[7 + k]
    return y[0] + rel[0], y[1] + rel[1], xd, zd


@jit
def pinned_velocity(terms, stance, v):
    """Station-order v (7) rebuilt from the joints' rates with the foot pinned."""
    T = tangent(terms, stance)
    v_s = role_values(v, stance)
    out = np.zeros(7)
    for r in range(7):
        for i in range(5):
            out[r] += T[r, i] * v_s[i]
    return out


@jit
def impact_map(terms, stance, v):
    """Δ of eq. (8) at a configuration whose swing foot touches down.

    `v` is the station-order velocity before the impact (only the joints' and
    the torso's rates are used: the hip's follow from the pinned stance foot).
    Returns (v⁺ station order (7), v_s⁺ in the *new* stance's role order (5),
    the impulse on the new stance foot [horizontal, vertical] N·s).
    """
    v_minus = pinned_velocity(terms, stance, v)
    Mm = mass_matrix(terms)
    J = foot_jacobian(terms, 1 - stance)
    K = np.zeros((9, 9))
    rhs = np.zeros(9)
    for r in range(7):
        for c in range(7):
            K[r, c] = Mm[r, c]
            rhs[r] += Mm[r, c] * v_minus[c]
        for k in range(2):
            K[r, 7 + k] = -J[k, r]
            K[7 + k, r] = J[k, r]
    sol = solve(K, rhs)
    v_plus = sol[:7].copy()
    return v_plus, role_values(v_plus, 1 - stance), sol[7:].copy()


@jit
def station_values(x_s, stance):
    """Station-order joints and torso (7, the hip's two left 0) from role-order x_s (5)."""
    out = np.zeros(7)
    roles = ROLES[stance]
    for i in range(5):
        out[roles[i]] = x_s[i]
    return out


@jit
def pinned_acceleration(terms, bias, stance, u, hip_force):
    """q̈_s of eq. (1) (5, role order) under role-order torques u (4, N·m) and a
    force [F_x, F_z] on the hip (N); B = [I; 0] in role order."""
    D, G = pinned_mass_gravity(terms, stance)
    C = pinned_bias(terms, bias, stance)
    T = tangent(terms, stance)
    rhs = np.empty(5)
    for i in range(5):
        rhs[i] = T[0, i] * hip_force[0] + T[1, i] * hip_force[1] - C[i] - G[i]
    for i in range(4):
        rhs[i] += u[i]
    return solve(D, rhs)


@jit
def stance_reaction(terms, bias, stance, a_s, hip_force):
    """The ground's force [F_x, F_z] on the pinned stance foot (N), at the
    pinned acceleration a_s (5): the hip's rows of M v̇ + C v - τ_g - F_hip."""
    Mm = mass_matrix(terms)
    T = tangent(terms, stance)
    jdv = bias[_JDV0 + 2 * stance : _JDV0 + 2 * stance + 2]
    a = np.zeros(7)
    for r in range(7):
        for i in range(5):
            a[r] += T[r, i] * a_s[i]
    a[0] -= jdv[0]
    a[1] -= jdv[1]
    f = np.empty(2)
    for r in range(2):
        s = bias[_CV0 + r] - terms[_G0 + r] - hip_force[r]
        for k in range(7):
            s += Mm[r, k] * a[k]
        f[r] = s
    return f


@jit
def angular_momentum(terms, stance, v):
    """η₁ = D[q_T] · v_s, the angular momentum about the stance foot."""
    D, _ = pinned_mass_gravity(terms, stance)
    v_s = role_values(v, stance)
    eta = 0.0
    for i in range(5):
        eta += D[4, i] * v_s[i]
    return eta


@jit
def _segment(segments, x):
    """The index of the segment under x (the first or last beyond the ends)."""
    lo, hi = 0, segments.shape[0] - 1
    while lo < hi:  # the last segment starting at or before x
        mid = (lo + hi + 1) // 2
        if segments[mid, 0] <= x:
            lo = mid
        else:
            hi = mid - 1
    return lo


@jit
def terrain_height(segments, x):
    """Ground height (m) of a terrain profile's segments [x0, z0, x1, z1]."""
    x0, z0, x1, z1 = segments[_segment(segments, x)]
    return z0 + (z1 - z0) * (x - x0) / (x1 - x0)


@jit
def foot_forces(terms, hip, tau_c, radius, center, segments):
    """Ground forces [F_x, F_z] on each foot (4: left, then right; N), as
    `foot_forces_into` gives them."""
    f = np.empty(4)
    foot_forces_into(terms, hip, tau_c, radius, center, segments, np.empty((7, 4)),
                     np.empty((4, 4)), f)  # fmt: skip
    return f


@jit
def foot_forces_into(terms, hip, tau_c, radius, center, segments, A, N, f):
    """Ground forces [F_x, F_z] on each foot, into f (4: left, then right;
    N); A (7 x 4) and N (4 x 4) are scratch.

    Solves Σ J_Cᵀ f = τ_c for the two feet, J_C the Jacobian of each foot's
    contact point, with the terms of the configuration at which the forces
    acted and `hip` the hip's [x, z] there. A foot is a sphere of `radius`
    whose centre is `center` above the foot frame along its +z axis (a point
    foot has both 0); its contact point is midway through its penetration of
    the terrain's plane below it (Drake's point contact); a point foot's is
    the foot frame's origin. Exact while only the feet touch the ground.
    Two splits, on purpose: this one is the control tick's (compiled, from
    the 7 generalized forces the plant gives for free), the station's
    `FootContact` sorts Drake's contact results by body (every contact, in
    Python, for a look), and the rigid model's feet need neither (its stance
    foot's force is `stance_reaction`).
    """
    for foot in range(2):
        J = foot_jacobian(terms, foot)
        rel = foot_position(terms, foot)
        axis = terms[_A0 + 2 * foot : _A0 + 2 * foot + 2]
        w = terms[_W0 + 7 * foot : _W0 + 7 * foot + 7]
        sx = hip[0] + rel[0] + center * axis[0]
        sz = hip[1] + rel[1] + center * axis[1]
        x0, z0, x1, z1 = segments[_segment(segments, sx)]
        length = math.hypot(x1 - x0, z1 - z0)
        nx, nz = -(z1 - z0) / length, (x1 - x0) / length
        d = (sx - x0) * nx + (sz - z0) * nz  # the centre's height over the plane
        reach = 0.5 * (radius + d) if 0.0 < radius and d < radius else radius
        # C - F, with F the foot frame's origin.
        rx = center * axis[0] - reach * nx
        rz = center * axis[1] - reach * nz
        for k in range(7):
            A[k, 2 * foot] = J[0, k] + rz * w[k]
            A[k, 2 * foot + 1] = J[1, k] - rx * w[k]
    for i in range(4):
        f[i] = 0.0
        for j in range(4):
            N[i, j] = 0.0
    for i in range(4):
        for k in range(7):
            f[i] += A[k, i] * tau_c[k]
            for j in range(4):
                N[i, j] += A[k, i] * A[k, j]
    solve_in_place(N, f)
