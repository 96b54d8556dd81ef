"""Numba kernels of the homogeneous DSMC (private; the public layer is ``dsmc.simulation``).

The state is a handful of arrays (see :class:`dsmc.simulation.DSMCState`); every
kernel here is a pure function of those arrays, so a run is fixed bit for bit
by its seed.  Units (set by the public layer): m = sigma = 1, lengths in units
of the Maxwell mean free path, the reference temperature T_ref = 1/2.

Every index-addressed array has named slots, the module-level constants below: the
scalar state ``fs`` (float64, ``F_*``) and ``ic`` (int64, ``I_*``), the physical
constants ``params`` (float64, ``P_*``) and the columns of the particle rows
(``GAS_*``, ``TRACER_*``).  :func:`advance_arguments` and :func:`rescale_arguments`
build the argument lists of the kernels from a state, by parameter name.

Why the scheme is exact (no time step, no majorant violation): the gas is a
Kac / Markov-jump process.  In d dimensions a pair with relative velocity g collides at
rate n sigma^(d-1) |g| B1, B1 = the integral of (s.g_hat) Theta(s.g_hat) over the unit
sphere (pi) or circle (2).  Candidate ordered gas pairs (i, j) arrive as a
Poisson stream of total rate ``N n B1 sigma^(d-1) vmax``; a candidate survives the
first test with probability |v_i|/vmax and the second with |g|/(|v_i|+|v_j|),
so each unordered pair collides at rate ``n B1 sigma^(d-1) |g| / (N-1)`` exactly
(the two orderings add |v_i| + |v_j|, which the second test divides out).
``vmax`` is a rigorous bound: raised whenever a post-collision speed exceeds
it, recomputed tightly at every rescale.  Tracer candidates (k, j), k among
the active (not yet frozen) tracers, arrive in the same merged stream at rate
``N_active n B1 sigma_bar^(d-1) (Vmax + vmax)`` with
tests (|V_k|+|v_j|)/(Vmax+vmax) and |g|/(|V_k|+|v_j|).  The two-stage test
costs two speed loads per rejected candidate instead of two velocity loads.
The dimension enters only through these rate constants (``P_GAS_RATE``,
``P_TRACER_RATE``) and the contact direction (:func:`_normal_part`); disks are
3-vectors with z = 0, which every rule keeps exactly 0.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from toolchain import jit

# ---- scalar state -----------------------------------------------------------
F_VMAX = 0        # bound on gas speeds (current units)
F_UMAX = 1        # bound on tracer speeds (epoch units: current = LAMBDA * epoch)
F_LAMBDA = 2      # current tracer velocity = LAMBDA * stored tracer velocity
F_W = 3           # tracer clock: epoch-unit physical time (positions += u dW)
F_TIME = 4        # thermostat-frame (scaled) time, units ell / v_th(T_ref)
F_E2 = 5          # sum of |v|^2 over the gas (current units), kept incrementally
F_E2REF = 6       # sum of |v|^2 the gas has at T_ref (3 N T_ref / m)
F_ACTIVE_TIME = 7  # integral of (active tracers) d(time): tracer exposure, for nu0
F_ACTIVE_SINCE = 8  # thermostat-frame time of the last change of the active count
N_F = 9

I_GAS = 0         # accepted gas-gas collisions
I_TR = 1          # accepted tracer-gas collisions
I_CAND_GAS = 2    # gas candidates (first stage)
I_CAND_TR = 3     # tracer candidates (first stage)
I_PAIR_GAS = 4    # gas candidates that reached the |g| test
I_PAIR_TR = 5     # tracer candidates that reached the |g| test
I_RESCALES = 6    # velocity rescalings of the gas
I_RENORM = 7      # tracer-unit renormalisations (LAMBDA reset)
I_NEXT_RESCALE = 8  # value of I_GAS at which the next rescale happens
I_VIOLATIONS = 9  # majorant violations (stays 0: the bounds are rigorous)
I_ACTIVE = 10     # tracers still collecting (the first I_ACTIVE entries of the active list)
I_QUOTA = 11      # collisions per tracer after which it is frozen (0: no quota)
N_I = 12

# ---- physical constants ``params`` (float64) ----------------------------------
P_GAS_RATE = 0      # n B1 sigma^(d-1): gas candidate rate per particle and unit speed bound
P_TRACER_RATE = 1   # n B1 sigma_bar^(d-1): tracer candidate rate (0: tracers never collide)
P_HALF_1PA = 2      # (1 + alpha)/2, gas-gas
P_MU_1PA0 = 3       # mu (1 + alpha0), mu = m/(m + m0), tracer-gas
P_RESCALE_EVERY = 4  # gas collisions between two velocity rescalings (an integer)
P_DIMENSION = 5     # 3 (hard spheres) or 2 (hard disks: every z component is 0)
N_P = 6

# ---- particle rows: one row per particle, so a candidate touches one cache line of each
GAS_VELOCITY = slice(0, 3)     # v (current units)
GAS_SPEED = 3                  # |v|
GAS_COLUMNS = 4
TRACER_VELOCITY = slice(0, 3)  # u (epoch units)
TRACER_SPEED = 3               # |u|
TRACER_POSITION = slice(4, 7)  # unwrapped position at the tracer's clock
TRACER_CLOCK = 7               # epoch-unit time of its last position update
TRACER_COLUMNS = 8

# The event loop and what it calls allocate nothing: compiled without the
# reference-counting runtime (on toolchain's fast path), so passing the state arrays to a
# called kernel costs no atomic increments.
_kernel = jit(refcounting=False)

_LAMBDA_RENORM = 1e100
_PROD_FLUSH = 1e-250


# ---- random numbers: splitmix64, one uint64 of state kept in a register ------
# (Steele, Lea & Flood 2014; passes BigCrush; period 2^64, far beyond a run.)
# Kernels load the state from ``rng[0]`` once, thread it through the inlined
# helpers below as a plain integer and store it back on return.
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


@jit()
def seed_rng(seed):
    """The uint64[1] generator state for an integer seed (mixed once)."""
    s = np.empty(1, dtype=np.uint64)
    x = np.uint64(seed) * _GOLDEN + np.uint64(1)
    x = (x ^ (x >> np.uint64(30))) * _M1
    x = (x ^ (x >> np.uint64(27))) * _M2
    s[0] = x ^ (x >> np.uint64(31))
    return s


@numba.njit(inline="always")
def _next(st):
    st = st + _GOLDEN
    z = st
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31)), st


@numba.njit(inline="always")
def _uniform(st):
    """Uniform in [0, 1)."""
    z, st = _next(st)
    return float(z >> np.uint64(11)) * 1.1102230246251565e-16, st


@numba.njit(inline="always")
def _uniform_pos(st):
    """Uniform in (0, 1] (safe for log)."""
    z, st = _next(st)
    return float((z >> np.uint64(11)) + np.uint64(1)) * 1.1102230246251565e-16, st


@numba.njit(inline="always")
def _randint(st, n):
    """Uniform integer in [0, n) (bias < n / 2^53)."""
    u, st = _uniform(st)
    return int(u * n), st


@numba.njit(inline="always")
def _unit_vector(st):
    """Isotropic unit vector (Marsaglia 1972, no trigonometry)."""
    while True:
        x, st = _uniform(st)
        y, st = _uniform(st)
        x = 2.0 * x - 1.0
        y = 2.0 * y - 1.0
        q = x * x + y * y
        if q < 1.0:
            break
    r = 2.0 * math.sqrt(1.0 - q)
    return x * r, y * r, 1.0 - 2.0 * q, st


@jit()
def maxwellian(rng, n, variance, dimension=3):
    """n x 3 velocities, Gaussian of the given per-component variance (Box-Muller) in the
    first ``dimension`` components, 0 in the others (disks: z = 0)."""
    st = rng[0]
    out = np.zeros((n, 3))
    sd = math.sqrt(variance)
    m = dimension * n
    for i in range(0, m, 2):
        u1, st = _uniform_pos(st)
        u2, st = _uniform(st)
        r = sd * math.sqrt(-2.0 * math.log(u1))
        out[i // dimension, i % dimension] = r * math.cos(2.0 * math.pi * u2)
        if i + 1 < m:
            out[(i + 1) // dimension, (i + 1) % dimension] = r * math.sin(2.0 * math.pi * u2)
    rng[0] = st
    return out


# ---- the collision rules (App. B) --------------------------------------------
# Both rules need a = 2 (g.sigma) sigma, with the contact direction sigma drawn with the
# weight (sigma.g) Theta(sigma.g) of the hard-particle collision rate.
# Spheres: that is the same as drawing the reflected relative velocity direction e
# isotropically: sigma = (g_hat - e)/|g_hat - e| has exactly that weight, and then
# a = g - |g| e.  No basis construction, no trigonometry.
# Disks: on the circle the weight is cos(phi) on |phi| < pi/2 (phi the angle from g_hat to
# sigma), so s = sin(phi) is uniform on (-1, 1) (the impact parameter is uniform); with
# c = cos(phi) = sqrt(1 - s^2) and g_perp = (-g_y, g_x), a = 2 (c^2 g + c s g_perp).  (An
# isotropic e would be wrong there: hard disks do not scatter isotropically.)  One uniform
# and one square root, no rejection.  The App. B rule is then applied literally.

@numba.njit(inline="always")
def _normal_part(gx, gy, gz, gn, disks, st):
    """(a_x, a_y, a_z, rng state): a = 2 (g.sigma) sigma, sigma drawn with the collision weight
    on the sphere, or on the circle if ``disks`` (then a_z = 0)."""
    if disks:
        u, st = _uniform(st)
        s = 2.0 * u - 1.0
        q = 1.0 - s * s
        p = s * math.sqrt(q)
        return 2.0 * (q * gx - p * gy), 2.0 * (q * gy + p * gx), 0.0, st
    ex, ey, ez, st = _unit_vector(st)
    return gx - gn * ex, gy - gn * ey, gz - gn * ez, st


@_kernel
def _gas_collide(gv, gs, i, j, gx, gy, gz, gn, half_1pa, st, disks=False):
    """v_i -> v_i - (1+alpha)/2 (g.s)s, v_j -> v_j + (1+alpha)/2 (g.s)s (s on the circle if
    ``disks``).

    Returns (change of sum |v|^2, larger new speed, rng state).
    """
    ax, ay, az, st = _normal_part(gx, gy, gz, gn, disks, st)
    c = 0.5 * half_1pa  # (1+alpha)/2 times the 1/2 of a = 2 (g.s)s
    dx = c * ax
    dy = c * ay
    dz = c * az
    old = gs[i] * gs[i] + gs[j] * gs[j]
    gv[i, 0] -= dx
    gv[i, 1] -= dy
    gv[i, 2] -= dz
    gv[j, 0] += dx
    gv[j, 1] += dy
    gv[j, 2] += dz
    si2 = gv[i, 0] ** 2 + gv[i, 1] ** 2 + gv[i, 2] ** 2
    sj2 = gv[j, 0] ** 2 + gv[j, 1] ** 2 + gv[j, 2] ** 2
    si = math.sqrt(si2)
    sj = math.sqrt(sj2)
    gs[i] = si
    gs[j] = sj
    return si2 + sj2 - old, max(si, sj), st


@numba.njit(inline="always")
def _gas_candidate(gv, gs, n_gas, vmax, st):
    """One gas candidate: (i, j, gx, gy, gz, |g|, st); i = -2 / -1 if the first / second test
    rejects."""
    i, st = _randint(st, n_gas)
    si = gs[i]
    u, st = _uniform(st)
    if u * vmax >= si:
        return -2, 0, 0.0, 0.0, 0.0, 0.0, st
    j, st = _randint(st, n_gas - 1)
    if j >= i:
        j += 1
    gx = gv[i, 0] - gv[j, 0]
    gy = gv[i, 1] - gv[j, 1]
    gz = gv[i, 2] - gv[j, 2]
    gn = math.sqrt(gx * gx + gy * gy + gz * gz)
    u, st = _uniform(st)
    if u * (si + gs[j]) >= gn:
        return -1, 0, 0.0, 0.0, 0.0, 0.0, st
    return i, j, gx, gy, gz, gn, st


@numba.njit(inline="always")
def _tracer_candidate(gv, gs, tu, ts, tact, n_gas, n_act, lam, bound, st):
    """One tracer candidate (k, j, gx, gy, gz, |g|, st), current units; k = -2 / -1 as for the gas.

    k is drawn uniformly among the n_act active tracers ``tact[:n_act]`` and
    returned as its slot in that list (the tracer is ``tact[slot]``);
    ``bound`` = LAMBDA * umax + vmax >= |V_k| + |v_j| >= |g|.
    """
    slot, st = _randint(st, n_act)
    k = tact[slot]
    j, st = _randint(st, n_gas)
    sk = lam * ts[k]
    sj = gs[j]
    u, st = _uniform(st)
    if u * bound >= sk + sj:
        return -2, 0, 0.0, 0.0, 0.0, 0.0, st
    gx = lam * tu[k, 0] - gv[j, 0]
    gy = lam * tu[k, 1] - gv[j, 1]
    gz = lam * tu[k, 2] - gv[j, 2]
    gn = math.sqrt(gx * gx + gy * gy + gz * gz)
    u, st = _uniform(st)
    if u * (sk + sj) >= gn:
        return -1, 0, 0.0, 0.0, 0.0, 0.0, st
    return slot, j, gx, gy, gz, gn, st


@_kernel
def _tracer_collide(k, gx, gy, gz, gn, tu, ts, tpos, tw, lam, w, time, mu_1pa0, st,
                    emit, n_ev, ev_tracer, ev_time, ev_pos, ev_vpre, ev_vpost, vfactor, ev_clock,
                    disks=False):
    """Move tracer k to the contact point (exact time), apply Eq. (a1) (s on the circle if
    ``disks``), record the event (with its physical time ``w``, epoch units, in ``ev_clock``).

    Returns (new stored speed, rng state).
    """
    dw = w - tw[k]
    tpos[k, 0] += tu[k, 0] * dw
    tpos[k, 1] += tu[k, 1] * dw
    tpos[k, 2] += tu[k, 2] * dw
    tw[k] = w
    ax, ay, az, st = _normal_part(gx, gy, gz, gn, disks, st)
    c = 0.5 * mu_1pa0
    vx = lam * tu[k, 0]
    vy = lam * tu[k, 1]
    vz = lam * tu[k, 2]
    nx = vx - c * ax
    ny = vy - c * ay
    nz = vz - c * az
    if emit:
        ev_tracer[n_ev] = k
        ev_time[n_ev] = time
        ev_clock[n_ev] = w
        ev_pos[n_ev, 0] = tpos[k, 0]
        ev_pos[n_ev, 1] = tpos[k, 1]
        ev_pos[n_ev, 2] = tpos[k, 2]
        ev_vpre[n_ev, 0] = vx * vfactor
        ev_vpre[n_ev, 1] = vy * vfactor
        ev_vpre[n_ev, 2] = vz * vfactor
        ev_vpost[n_ev, 0] = nx * vfactor
        ev_vpost[n_ev, 1] = ny * vfactor
        ev_vpost[n_ev, 2] = nz * vfactor
    inv = 1.0 / lam
    tu[k, 0] = nx * inv
    tu[k, 1] = ny * inv
    tu[k, 2] = nz * inv
    s = math.sqrt(nx * nx + ny * ny + nz * nz) * inv
    ts[k] = s
    return s, st


@numba.njit(inline="always")
def _freeze(k, slot, n_act, f, tu, tfrz, tact):
    """Tracer k, at ``slot`` of the active list, has its quota: keep its velocity in
    thermostat units (``f`` = LAMBDA / time_factor), from which it resumes, and swap it
    out of the first ``n_act`` entries of ``tact``; returns the new active count."""
    tfrz[k, 0] = tu[k, 0] * f
    tfrz[k, 1] = tu[k, 1] * f
    tfrz[k, 2] = tu[k, 2] * f
    n_act -= 1
    tact[slot] = tact[n_act]
    tact[n_act] = k
    return n_act


@_kernel
def rescale(gv, gs, tu, ts, tpos, tw, fs, ic, tact):
    """Global velocity rescaling of the gas back to T_ref (the thermostat), tight bounds.

    Multiplying every velocity by one factor changes only the clock of the gas, not
    its sequence of collisions (every collision rate is proportional to a relative
    speed |g|, the rule is linear in the velocities and its contact direction depends
    on g/|g| only), so this is exact.  Tracers are rescaled lazily through LAMBDA; when
    LAMBDA grows past 1e100 the tracer units are renormalised (every position brought up
    to the current tracer clock first, so no path is touched).
    """
    n = gs.shape[0]
    # Collisions conserve the gas momentum only up to roundoff, and the rescaling
    # would amplify that drift by LAMBDA (~e^(zeta t/2)): remove it first.  The
    # HCS has zero mean velocity; this moves each velocity by ~1e-16 v_th.
    mx = 0.0
    my = 0.0
    mz = 0.0
    for i in range(n):
        mx += gv[i, 0]
        my += gv[i, 1]
        mz += gv[i, 2]
    mx /= n
    my /= n
    mz /= n
    e2 = 0.0
    for i in range(n):
        gv[i, 0] -= mx
        gv[i, 1] -= my
        gv[i, 2] -= mz
        e2 += gv[i, 0] ** 2 + gv[i, 1] ** 2 + gv[i, 2] ** 2
    lam = math.sqrt(fs[F_E2REF] / e2)
    vmax = 0.0
    e2 = 0.0
    for i in range(n):
        gv[i, 0] *= lam
        gv[i, 1] *= lam
        gv[i, 2] *= lam
        s2 = gv[i, 0] ** 2 + gv[i, 1] ** 2 + gv[i, 2] ** 2
        e2 += s2
        s = math.sqrt(s2)
        gs[i] = s
        if s > vmax:
            vmax = s
    fs[F_E2] = e2
    fs[F_VMAX] = vmax
    fs[F_LAMBDA] *= lam
    ic[I_RESCALES] += 1
    if fs[F_LAMBDA] > _LAMBDA_RENORM:
        big = fs[F_LAMBDA]
        w = fs[F_W]
        for k in range(ts.shape[0]):
            dw = w - tw[k]
            for c in range(3):
                tpos[k, c] += tu[k, c] * dw
                tu[k, c] *= big
            ts[k] *= big
            tw[k] = 0.0
        fs[F_W] = 0.0
        fs[F_LAMBDA] = 1.0
        ic[I_RENORM] += 1
    # The bound covers the active tracers only: a frozen tracer keeps its
    # physical velocity while the gas cools, so against the rescaled gas it
    # heats up by LAMBDA without end; counted in the bound it would drive the
    # acceptance of every tracer candidate to zero (the run would stall).
    umax = 0.0
    for a in range(ic[I_ACTIVE]):
        k = tact[a]
        if ts[k] > umax:
            umax = ts[k]
    fs[F_UMAX] = umax


@_kernel
def advance(gv, gs, tu, ts, tpos, tw, fs, ic, rng, params, tact, tcnt, tfrz,
            max_events, max_gas, emit, ev_tracer, ev_time, ev_pos, ev_vpre, ev_vpost, ev_clock):
    """Exact merged-stream simulation until ``max_events`` tracer collisions, ``max_gas``
    gas ones, or no active tracer is left.

    Tracers: only the ``ic[I_ACTIVE]`` tracers ``tact[:ic[I_ACTIVE]]`` collide.
    With a quota Q = ``ic[I_QUOTA]`` > 0, a tracer is frozen (swap-removed from
    the active list) once ``tcnt`` reaches Q, so each tracer's sequence is
    selected by count, not by a common stopping time (which would favour a
    running, hence long, last flight and bias completed flights short).
    Test particles never act on the gas and share one majorant, so a uniform
    choice among the active ones at candidate rate N_active Gamma_max is exact.
    A frozen tracer's post-collision velocity in thermostat-frame (scaled)
    units goes to ``tfrz``, from which it can resume (see
    ``DSMCState.set_quota``): the gas is stationary in those units.

    ``params``: the ``P_*`` slots.  Returns the number of tracer collisions done
    (= events written when ``emit``).

    Time: the waiting time of n candidates of a Poisson stream of rate R is
    -ln(U_1 ... U_n)/R, so the uniforms are multiplied and turned into time
    (one log) only at accepted collisions and before every change of R.
    """
    n_gas = gs.shape[0]
    n_act = ic[I_ACTIVE]
    quota = ic[I_QUOTA]
    rate_g_coef = n_gas * params[P_GAS_RATE]
    rate_t_coef = n_act * params[P_TRACER_RATE]
    half_1pa = params[P_HALF_1PA]
    mu_1pa0 = params[P_MU_1PA0]
    rescale_every = np.int64(params[P_RESCALE_EVERY])
    disks = params[P_DIMENSION] == 2.0
    inelastic = half_1pa < 1.0
    e2ref = fs[F_E2REF]
    st = rng[0]

    n_gas_coll = ic[I_GAS]
    gas_stop = n_gas_coll + max_gas
    next_rescale = ic[I_NEXT_RESCALE]
    n_ev = 0
    lam = fs[F_LAMBDA]
    vmax = fs[F_VMAX]
    umax = fs[F_UMAX]
    e2 = fs[F_E2]
    w = fs[F_W]
    time = fs[F_TIME]
    r_gas = rate_g_coef * vmax
    bound = lam * umax + vmax
    rate = r_gas + rate_t_coef * bound
    p_gas = r_gas / rate
    time_factor = math.sqrt(e2 / e2ref)
    prod = 1.0
    n_cand_g = 0
    n_cand_t = 0
    n_pair_g = 0
    n_pair_t = 0
    active_time = fs[F_ACTIVE_TIME]
    active_since = fs[F_ACTIVE_SINCE]
    while n_ev < max_events and n_gas_coll < gas_stop and n_act > 0:
        if n_gas_coll >= next_rescale:
            next_rescale = n_gas_coll + rescale_every
            fs[F_UMAX] = umax
            fs[F_W] = w
            ic[I_ACTIVE] = n_act  # the new bound covers the tracers active now
            rescale(gv, gs, tu, ts, tpos, tw, fs, ic, tact)
            lam = fs[F_LAMBDA]
            vmax = fs[F_VMAX]
            umax = fs[F_UMAX]
            e2 = fs[F_E2]
            w = fs[F_W]
            time_factor = math.sqrt(e2 / e2ref)
            r_gas = rate_g_coef * vmax
            bound = lam * umax + vmax
            rate = r_gas + rate_t_coef * bound
            p_gas = r_gas / rate
        stop_gas = min(next_rescale, gas_stop)
        # hot loop: only the rejection path is inline; collisions are calls
        while n_ev < max_events and n_gas_coll < stop_gas and n_act > 0:
            if prod < _PROD_FLUSH:  # before it can underflow (rejections `continue`)
                dt = -math.log(prod) / rate
                w += dt * lam
                time += dt * time_factor
                prod = 1.0
            u, st = _uniform_pos(st)
            if u <= p_gas:
                # u / p_gas is again uniform on (0, 1], independent of the choice
                prod *= u / p_gas
                n_cand_g += 1
                i, j, gx, gy, gz, gn, st = _gas_candidate(gv, gs, n_gas, vmax, st)
                if i < 0:
                    n_pair_g += i + 2  # -1: reached the |g| test
                    continue
                n_pair_g += 1
                dt = -math.log(prod) / rate
                w += dt * lam
                time += dt * time_factor
                prod = 1.0
                de2, smax, st = _gas_collide(gv, gs, i, j, gx, gy, gz, gn, half_1pa, st, disks)
                n_gas_coll += 1
                if inelastic:
                    e2 += de2
                    time_factor = math.sqrt(e2 / e2ref)
                if smax > vmax:
                    vmax = smax
                    r_gas = rate_g_coef * vmax
                    bound = lam * umax + vmax
                    rate = r_gas + rate_t_coef * bound
                    p_gas = r_gas / rate
            else:
                prod *= (u - p_gas) / (1.0 - p_gas)
                n_cand_t += 1
                slot, j, gx, gy, gz, gn, st = _tracer_candidate(gv, gs, tu, ts, tact, n_gas, n_act,
                                                                lam, bound, st)
                if slot < 0:
                    n_pair_t += slot + 2
                    continue
                n_pair_t += 1
                dt = -math.log(prod) / rate
                w += dt * lam
                time += dt * time_factor
                prod = 1.0
                k = tact[slot]
                s, st = _tracer_collide(k, gx, gy, gz, gn, tu, ts, tpos, tw, lam, w, time,
                                        mu_1pa0, st, emit, n_ev, ev_tracer, ev_time, ev_pos,
                                        ev_vpre, ev_vpost, 1.0 / time_factor, ev_clock, disks)
                n_ev += 1
                changed = s > umax
                if changed:
                    umax = s
                tcnt[k] += 1
                if quota > 0 and tcnt[k] >= quota:
                    active_time += n_act * (time - active_since)
                    active_since = time
                    n_act = _freeze(k, slot, n_act, lam / time_factor, tu, tfrz, tact)
                    rate_t_coef = n_act * params[P_TRACER_RATE]
                    changed = True
                if changed:
                    bound = lam * umax + vmax
                    rate = r_gas + rate_t_coef * bound
                    p_gas = r_gas / rate
    # The candidates after the last collision are dropped: by memorylessness
    # the next call's stream starts afresh at the last collision time.
    active_time += n_act * (time - active_since)
    fs[F_ACTIVE_TIME] = active_time
    fs[F_ACTIVE_SINCE] = time
    ic[I_ACTIVE] = n_act
    rng[0] = st
    fs[F_LAMBDA] = lam
    fs[F_VMAX] = vmax
    fs[F_UMAX] = umax
    fs[F_E2] = e2
    fs[F_W] = w
    fs[F_TIME] = time
    ic[I_GAS] = n_gas_coll
    ic[I_TR] += n_ev
    ic[I_NEXT_RESCALE] = next_rescale
    ic[I_CAND_GAS] += n_cand_g
    ic[I_CAND_TR] += n_cand_t
    ic[I_PAIR_GAS] += n_pair_g
    ic[I_PAIR_TR] += n_pair_t
    return n_ev


@_kernel
def advance_blocked(gv, gs, tu, ts, tpos, tw, fs, ic, rng, params, tact, tcnt, tfrz, step,
                    max_events, max_gas, emit, ev_tracer, ev_time, ev_pos, ev_vpre, ev_vpost,
                    ev_clock):
    """Time-stepped variant (for the convergence study only): steps of ``step`` (current units).

    In each step the gas candidates of the step are applied as a block first;
    then the tracers see that frozen end-of-step gas over the same interval,
    with exact event times inside the step.  Stops at a step boundary once
    ``max_events`` or ``max_gas`` is reached, or when the buffers are full
    (the rest of that step's tracer stream is then cut short, which by
    memorylessness only shortens the step for the tracers); returns the
    number of events written.  Active tracers and the quota as in :func:`advance`.
    """
    n_gas = gs.shape[0]
    rate_g_coef = n_gas * params[P_GAS_RATE]
    half_1pa = params[P_HALF_1PA]
    mu_1pa0 = params[P_MU_1PA0]
    rescale_every = np.int64(params[P_RESCALE_EVERY])
    disks = params[P_DIMENSION] == 2.0
    inelastic = half_1pa < 1.0
    e2ref = fs[F_E2REF]
    gas_stop = ic[I_GAS] + max_gas
    cap = ev_tracer.shape[0]
    st = rng[0]
    n_ev = 0
    quota = ic[I_QUOTA]
    while n_ev < max_events and ic[I_GAS] < gas_stop and ic[I_ACTIVE] > 0:
        lam = fs[F_LAMBDA]
        time0 = fs[F_TIME]
        w0 = fs[F_W]
        vmax = fs[F_VMAX]
        rate = rate_g_coef * vmax
        time_factor = math.sqrt(fs[F_E2] / e2ref)
        elapsed = 0.0
        scaled = 0.0
        while True:  # gas block
            u, st = _uniform_pos(st)
            dt = -math.log(u) / rate
            if elapsed + dt >= step:
                scaled += (step - elapsed) * time_factor
                break
            elapsed += dt
            scaled += dt * time_factor
            ic[I_CAND_GAS] += 1
            i, j, gx, gy, gz, gn, st = _gas_candidate(gv, gs, n_gas, vmax, st)
            if i < 0:
                ic[I_PAIR_GAS] += i + 2
                continue
            ic[I_PAIR_GAS] += 1
            de2, smax, st = _gas_collide(gv, gs, i, j, gx, gy, gz, gn, half_1pa, st, disks)
            ic[I_GAS] += 1
            if inelastic:
                fs[F_E2] += de2
                time_factor = math.sqrt(fs[F_E2] / e2ref)
            if smax > vmax:
                vmax = smax
                rate = rate_g_coef * vmax
        fs[F_VMAX] = vmax
        vfactor = math.sqrt(e2ref / fs[F_E2])
        umax = fs[F_UMAX]
        bound = lam * umax + vmax
        n_act = ic[I_ACTIVE]
        rate_t_coef = n_act * params[P_TRACER_RATE]
        rate = rate_t_coef * bound
        elapsed = 0.0
        while n_ev < cap and rate > 0.0:  # tracer block against the frozen gas
            u, st = _uniform_pos(st)
            dt = -math.log(u) / rate
            if elapsed + dt >= step:
                break
            elapsed += dt
            ic[I_CAND_TR] += 1
            slot, j, gx, gy, gz, gn, st = _tracer_candidate(gv, gs, tu, ts, tact, n_gas, n_act,
                                                            lam, bound, st)
            if slot < 0:
                ic[I_PAIR_TR] += slot + 2
                continue
            ic[I_PAIR_TR] += 1
            k = tact[slot]
            t_ev = time0 + elapsed / step * scaled
            s, st = _tracer_collide(k, gx, gy, gz, gn, tu, ts, tpos, tw, lam, w0 + elapsed * lam,
                                    t_ev, mu_1pa0, st,
                                    emit, n_ev, ev_tracer, ev_time, ev_pos, ev_vpre, ev_vpost,
                                    vfactor, ev_clock, disks)
            n_ev += 1
            ic[I_TR] += 1
            if s > umax:
                umax = s
            tcnt[k] += 1
            if quota > 0 and tcnt[k] >= quota:
                fs[F_ACTIVE_TIME] += n_act * (t_ev - fs[F_ACTIVE_SINCE])
                fs[F_ACTIVE_SINCE] = t_ev
                n_act = _freeze(k, slot, n_act, lam * vfactor, tu, tfrz, tact)
                rate_t_coef = n_act * params[P_TRACER_RATE]
            bound = lam * umax + vmax
            rate = rate_t_coef * bound
        fs[F_UMAX] = umax
        fs[F_W] = w0 + step * lam
        fs[F_TIME] = time0 + scaled
        fs[F_ACTIVE_TIME] += n_act * (fs[F_TIME] - fs[F_ACTIVE_SINCE])
        fs[F_ACTIVE_SINCE] = fs[F_TIME]
        ic[I_ACTIVE] = n_act
        if ic[I_GAS] >= ic[I_NEXT_RESCALE]:
            ic[I_NEXT_RESCALE] = ic[I_GAS] + rescale_every
            rescale(gv, gs, tu, ts, tpos, tw, fs, ic, tact)
    rng[0] = st
    return n_ev


@jit()
def moments(gv, tu, lam, tact, n_act):
    """(sum |v|^2, sum |v|^4) of the gas and sum |V|^2 of the active tracers ``tact[:n_act]``
    (current units; frozen tracers keep their physical velocity while the gas cools)."""
    s2 = 0.0
    s4 = 0.0
    for i in range(gv.shape[0]):
        q = gv[i, 0] ** 2 + gv[i, 1] ** 2 + gv[i, 2] ** 2
        s2 += q
        s4 += q * q
    t2 = 0.0
    for a in range(n_act):
        k = tact[a]
        t2 += tu[k, 0] ** 2 + tu[k, 1] ** 2 + tu[k, 2] ** 2
    return s2, s4, t2 * lam * lam


# ---- argument lists -------------------------------------------------------------------
def _state_arguments(state) -> dict:
    return dict(gv=state.gas_velocity, gs=state.gas_speed, tu=state.tracer_velocity,
                ts=state.tracer_speed, tpos=state.tracer_position, tw=state.tracer_clock,
                fs=state.fs, ic=state.ic, rng=state.rng, params=state.params,
                tact=state.tracer_active, tcnt=state.tracer_count,
                tfrz=state.tracer_frozen_velocity)


def advance_arguments(state, events, max_events, max_gas, emit, step=None, clock=None) -> dict:
    """The arguments of :func:`advance` (``step`` None) or :func:`advance_blocked` (``step``:
    its time step, in kernel time units) by parameter name, in the kernel's order: call
    ``kernel(*args.values())``.  ``state`` is a :class:`dsmc.simulation.DSMCState`,
    ``events`` the :class:`analysis.CollisionEvents` buffer the kernel writes, ``clock`` the
    buffer of the events' physical times (epoch units, as ``F_W``)."""
    args = _state_arguments(state)
    if step is not None:
        args["step"] = step
    args.update(max_events=max_events, max_gas=max_gas, emit=emit, ev_tracer=events.tracer,
                ev_time=events.time, ev_pos=events.position, ev_vpre=events.v_pre,
                ev_vpost=events.v_post, ev_clock=clock)
    return args


def rescale_arguments(state) -> dict:
    """The arguments of :func:`rescale` by parameter name, in its order."""
    args = _state_arguments(state)
    return {name: args[name] for name in ("gv", "gs", "tu", "ts", "tpos", "tw", "fs", "ic",
                                          "tact")}
