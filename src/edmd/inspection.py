"""What an EDMD trajectory shows: physical clock, temperatures, collisions and MSD from its frames,
and the one-figure picture of a run (``hcs-tracer inspect TRAJ.h5md --plot FILE.png``).

Everything here reads only a trajectory file (:func:`edmd.io.read_frames`) and,
optionally, its collision log.  Units are the file's: sigma = m = 1, HCS time
and temperature in the units of the run's start (``T_ref``).  The dimension d
(3, or 2 for hard disks with z = 0) is the run's parameter ``dimension``; a
temperature is m<|v|^2>/d.

The rescaling factor of a frame.  Stored velocities are on the MD clock; the
physical (HCS) velocity is v / Lambda with Lambda = d(HCS time)/d(MD time), a
product of rescaling factors that changes only when the simulator rescales.  A
particle that does not collide between two frames moves on a straight line at
its physical velocity, rescalings or not, so its displacement is exactly its
physical velocity times the HCS time between the frames.  With its stored
speeds |v| at the two frames this gives Lambda at both frames:
Lambda = |v| dt_HCS / |dx|.  :func:`rescale_factors` takes the median over all
particles whose velocity direction and displacement are parallel between the
two frames (1 - cos < 1e-10: no collision, or one too grazing to matter).
"""

from __future__ import annotations

import math

import numpy as np

from .io import GAS, TRACER, Trajectory, read_collision_log, read_frames

__all__ = ["rescale_factors", "temperatures", "dimension", "direction_changes", "tracer_msd",
           "reduced_speeds", "fourth_cumulant", "speed_distribution", "plot_run"]

_PARALLEL = 1e-10   # 1 - cos(angle) below which two vectors count as parallel


def _unit(a):
    norm = np.linalg.norm(a, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return a / norm[..., None], norm


def _parallel(a, b):
    return np.einsum("...i,...i->...", a, b) > 1.0 - _PARALLEL


def rescale_factors(traj: Trajectory) -> np.ndarray:
    """(F,) Lambda = d(HCS time)/d(MD time) at each frame, from free flights (module docstring).

    NaN at a frame whose neighbouring intervals hold no particle in free flight
    (frames many mean free times apart) and for a single frame.
    """
    f = traj.n_frames
    lam = np.full(f, np.nan)
    if f < 2:
        return lam
    r = traj.unwrapped_positions
    u0, s0 = _unit(traj.velocities[:-1])
    u1, s1 = _unit(traj.velocities[1:])
    ud, sd = _unit(r[1:] - r[:-1])
    dphys = np.diff(traj.physical_time)
    free = _parallel(u0, u1) & _parallel(u0, ud) & (sd > 0) & (dphys[:, None] > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = dphys[:, None] / sd          # 1 / physical speed
        left, right = s0 * scale, s1 * scale  # Lambda at the interval's first and last frame
    for k in range(f):
        estimates = []
        if k < f - 1:
            estimates.append(left[k][free[k]])
        if k > 0:
            estimates.append(right[k - 1][free[k - 1]])
        est = np.concatenate(estimates)
        if est.size:
            lam[k] = float(np.median(est))
    return lam


def dimension(traj: Trajectory) -> int:
    """d of the run: its parameter ``dimension`` (a file without it holds spheres)."""
    return int(traj.parameters.get("dimension", 3))


def _groups(traj: Trajectory):
    """(gas, tracers) boolean masks; when every particle is a tracer (the tracer is a gas
    particle), the gas is every particle as well."""
    tracers = traj.species == TRACER
    gas = traj.species == GAS
    return (gas if gas.any() else tracers), tracers


def temperatures(traj: Trajectory, lam=None) -> dict:
    """Physical kinetic temperatures m<|v|^2>/d / Lambda^2 per frame: ``{"gas": (F,),
    "tracer": (F,)}`` (NaN where Lambda is); ``lam`` defaults to :func:`rescale_factors`."""
    lam = rescale_factors(traj) if lam is None else np.asarray(lam)
    d = float(dimension(traj))
    e2 = traj.masses[None, :] * np.einsum("fni,fni->fn", traj.velocities, traj.velocities)
    out = {}
    for name, sel in zip(("gas", "tracer"), _groups(traj)):
        out[name] = (e2[:, sel].mean(axis=1) / d / lam ** 2 if sel.any()
                     else np.full(traj.n_frames, np.nan))
    return out


def direction_changes(traj: Trajectory) -> np.ndarray:
    """(F-1, N) bool: the particle's velocity direction changed between frames k and k+1, i.e.
    it collided at least once in between (a rescaling changes speeds, not directions)."""
    u0, _ = _unit(traj.velocities[:-1])
    u1, _ = _unit(traj.velocities[1:])
    return ~_parallel(u0, u1)


def tracer_msd(traj: Trajectory):
    """(t, MSD, SE): mean square displacement of the tracers since the first frame against the
    HCS time since it, t = physical_time - physical_time[0]; SE = std over tracers / sqrt(n)."""
    _, sel = _groups(traj)
    r = traj.unwrapped_positions[:, sel]
    d2 = np.sum((r - r[:1]) ** 2, axis=-1)
    n = d2.shape[1]
    se = d2.std(axis=1, ddof=1) / math.sqrt(n) if n > 1 else np.full(d2.shape[0], np.nan)
    return traj.physical_time - traj.physical_time[0], d2.mean(axis=1), se


def reduced_speeds(traj: Trajectory, sel) -> np.ndarray:
    """Speeds c = |v| / sqrt(2 T_k / m) of the particles ``sel`` over all frames, T_k the frame's
    gas temperature times the run's T_sel/T_gas (pooled over frames, so that a few tracers do
    not set their own scale frame by frame)."""
    gas, _ = _groups(traj)
    v2 = np.einsum("fni,fni->fn", traj.velocities, traj.velocities)
    m = traj.masses[None, :]
    d = float(dimension(traj))
    t_gas = (m * v2)[:, gas].mean(axis=1) / d
    ratio = (m * v2)[:, sel].mean() / d / t_gas.mean()
    t = t_gas * ratio
    return np.sqrt(v2[:, sel] * traj.masses[sel][None, :] / (2.0 * t[:, None])).ravel()


def fourth_cumulant(c, dimension: int = 3) -> float:
    """a2 = d/(d+2) <c^4>/<c^2>^2 - 1 of a sample of speeds (0 for a Maxwellian)."""
    c2 = np.asarray(c, dtype=float) ** 2
    k = 0.6 if dimension == 3 else dimension / (dimension + 2.0)
    return float(k * np.mean(c2 ** 2) / np.mean(c2) ** 2 - 1.0)


def speed_distribution(c, a2=0.0, dimension: int = 3):
    """Maxwell speed density of c = v/v_th with the first Sonine correction a2 S2(c^2):
    d = 3, 4 c^2 exp(-c^2) / sqrt(pi), S2(x) = x^2/2 - 5x/2 + 15/8; d = 2, 2 c exp(-c^2),
    S2(x) = x^2/2 - 2x + 1."""
    c = np.asarray(c, dtype=float)
    x = c * c
    if dimension == 2:
        return 2.0 * c * np.exp(-x) * (1.0 + a2 * (0.5 * x * x - 2.0 * x + 1.0))
    return 4.0 / math.sqrt(math.pi) * x * np.exp(-x) * (1.0 + a2 * (0.5 * x * x - 2.5 * x + 1.875))


def _haff(traj: Trajectory, t, t0_gas):
    """Haff's law T(t)/T(0) = 1/(1 + zeta(0) t/2)^2 (Eq. HaffLaw) with zeta(0) = zeta/nu nu(0),
    zeta/nu = ((1-alpha^2)/d)(1 + 3 a2/16) (theory.cooling_rate_sonine, a2 of van Noije & Ernst)
    and the Enskog collision frequency nu(0) of Eq. (nut) (4 sqrt(pi) n sigma^2 chi sqrt(T(0)/m)
    for spheres, 2 sqrt(pi) n sigma chi sqrt(T(0)/m) for disks), chi the Carnahan-Starling
    (Henderson) contact value at the packing fraction of the file's spheres (disks)."""
    import theory

    from .parameters import contact_value

    p = traj.parameters
    d = dimension(traj)
    if d == 3:
        phi = math.pi / 6.0 * float(np.sum((2.0 * traj.radii) ** 3)) / float(np.prod(traj.box[0]))
    else:  # the square's area, the first two edges
        phi = math.pi / 4.0 * float(np.sum((2.0 * traj.radii) ** 2)) / float(np.prod(
            traj.box[0][:2]))
    chi = float(contact_value(phi, d))
    nu0 = float(theory.collision_frequency(p["density"], t0_gas, chi=chi, dimension=d))
    zeta = float(theory.cooling_rate_sonine(p["alpha"], dimension=d)) * nu0
    return 1.0 / (1.0 + 0.5 * zeta * t) ** 2, zeta, chi


def _tracer_particles(traj: Trajectory) -> np.ndarray:
    """Particle index of tracer k (the k-th particle marked tracer), k = 0, 1, ..."""
    return np.flatnonzero(traj.species == TRACER)


def plot_run(path, output=None, *, tracers: int = 4, collision_log=None, dpi: int = 90):
    """The picture of one run from its trajectory; returns the matplotlib Figure (saved to
    ``output`` when given, format from its suffix).

    Panels: (a, b) the unwrapped paths of the first ``tracers`` tracers in the x-y and x-z
    projections with their collisions marked: the logged collision points when
    ``collision_log`` (the run's ``--collision-log`` file) is given, otherwise the frames at
    which the velocity direction changed since the previous frame (a collision in between);
    (c) the gas and tracer speed distributions over all frames against the Maxwellian and its
    first Sonine correction with the measured a2 (:func:`fourth_cumulant`); (d) the gas and
    tracer temperatures (:func:`temperatures`) against HCS time with Haff's law (:func:`_haff`)
    and, inset, their ratio; (e) the tracer MSD since the first frame against HCS time, with
    the ballistic limit 3 T0(0) t^2 / m0; (f) what the run was.  Every particle counts as gas
    when every particle is a tracer (the tracer is a gas particle).  Agg canvas: no display,
    no global pyplot state.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    import theory

    traj = read_frames(path)
    if traj.n_frames < 2:
        raise ValueError(f"{path} holds {traj.n_frames} frame(s): a picture needs at least 2")
    tracer_ids = _tracer_particles(traj)
    if tracer_ids.size == 0:
        raise ValueError(f"{path} marks no particle as a tracer (species 1)")
    shown = tracer_ids[:max(1, int(tracers))]
    log = None
    if collision_log is not None:
        events, log_phys = read_collision_log(collision_log, physical_time=True)
        log = (events, log_phys)

    fig = Figure(figsize=(13.0, 8.0))
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 3)
    p = traj.parameters
    r = traj.unwrapped_positions
    colors = [f"C{k}" for k in range(10)]

    # (a, b) paths
    changed = direction_changes(traj)
    for ax, (i, j), name in ((axes[0, 0], (0, 1), "xy"), (axes[0, 1], (0, 2), "xz")):
        for n, pid in enumerate(shown):
            col = colors[n % 10]
            path_r = r[:, pid]
            if log is not None:
                k = int(np.flatnonzero(tracer_ids == pid)[0])
                rows = log[0].tracer == k
                t_rows = log[0].time[rows]
                inside = (t_rows >= traj.time[0]) & (t_rows <= traj.time[-1])
                pts = log[0].position[rows][inside]
                order = np.argsort(np.concatenate([traj.time, t_rows[inside]]), kind="stable")
                line = np.concatenate([path_r, pts])[order]
                ax.plot(line[:, i], line[:, j], "-", color=col, lw=0.8)
                ax.plot(pts[:, i], pts[:, j], "o", ms=2.5, color=col, mec="none")
            else:
                hit = np.concatenate([[False], changed[:, pid]])
                ax.plot(path_r[:, i], path_r[:, j], "-", color=col, lw=0.8)
                ax.plot(path_r[hit, i], path_r[hit, j], "o", ms=2.5, color=col, mec="none")
            ax.plot(path_r[0, i], path_r[0, j], "k^", ms=5)
        ax.set_xlabel(f"{'xyz'[i]} (σ, unwrapped)")
        ax.set_ylabel(f"{'xyz'[j]} (σ, unwrapped)")
        ax.set_aspect("equal", adjustable="datalim")
    how = ("dots: counted collisions (collision log)" if log is not None else
           "dots: frames after a collision (velocity direction changed)")
    axes[0, 0].set_title(f"(a) {len(shown)} tracer paths, x-y; ▲ first frame", fontsize=10)
    axes[0, 1].set_title(f"(b) x-z; {how}", fontsize=10)

    # (c) speed distributions
    ax = axes[0, 2]
    gas, trc = _groups(traj)
    d = dimension(traj)
    a2_theory = (float(theory.hcs_fourth_cumulant(p["alpha"], dimension=d)) if "alpha" in p
                 else float("nan"))
    edges = np.linspace(0.0, 3.6, 37)
    mid = 0.5 * (edges[1:] + edges[:-1])
    cc = np.linspace(0.0, 3.6, 200)
    same = bool(np.array_equal(gas, trc))
    sets = [("gas" if not same else "gas (= tracers)", gas, "C0", "o")]
    if not same:
        sets.append(("tracers", trc, "C3", "s"))
    for name, sel, col, marker in sets:
        c = reduced_speeds(traj, sel)
        a2 = fourth_cumulant(c, d)
        hist, _ = np.histogram(c, bins=edges, density=True)
        ok = hist > 0
        extra = f", theory {a2_theory:+.3f}" if name.startswith("gas") else ""
        ax.plot(mid[ok], hist[ok], marker, color=col, ms=3.5, mfc="none",
                label=f"{name}: measured a2 = {a2:+.3f}{extra}")
        ax.plot(cc, speed_distribution(cc, a2, d), "-", color=col, lw=1)
    ax.plot(cc, speed_distribution(cc, dimension=d), "k--", lw=1, label="Maxwellian")
    ax.plot([], [], "k-", lw=1, label="Maxwellian × (1 + a2 S2), measured a2")
    ax.set_yscale("log")
    ax.set_ylim(1e-4, 1.5)
    ax.set_xlabel(r"reduced speed $c = v/\sqrt{2T/m}$")
    ax.set_ylabel("probability density")
    ax.set_title("(c) speed distributions, all frames", fontsize=10)
    ax.legend(fontsize=7.5, loc="lower center")

    # (d) temperature against Haff's law
    ax = axes[1, 0]
    lam = rescale_factors(traj)
    temp = temperatures(traj, lam)
    known = np.flatnonzero(np.isfinite(temp["gas"]))
    first = int(known[0]) if known.size else None
    t0_ratio = float(np.nanmean(temp["tracer"] / temp["gas"]))   # T0/T over the run
    if first is not None and "alpha" in p and "density" in p:
        t0g = float(temp["gas"][first])
        tt = traj.physical_time - traj.physical_time[first]
        haff, zeta, chi = _haff(traj, tt, t0g)
        keep = tt > 0
        ax.plot(tt[keep], temp["gas"][keep] / t0g, "o", ms=2.5, mfc="none", color="C0",
                label="gas")
        ax.plot(tt[keep], haff[keep], "k-", lw=1,
                label=f"Haff's law, ζ(0) = {zeta:.3g}, χ = {chi:.3f}")
        if not same:
            ax.plot(tt[keep], temp["tracer"][keep] / t0g, ".", ms=2, color="C3",
                    label=f"tracers (T0/T = {t0_ratio:.3f})")
            gamma = float(theory.temperature_ratio(p["alpha"], p["alpha0"], p["mass_ratio"],
                                                   p["size_ratio"]))
            ax.plot(tt[keep], gamma * haff[keep], "k:", lw=1,
                    label=f"Haff × theory T0/T = {gamma:.3f}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.legend(fontsize=7.5, loc="upper right")
        inset = ax.inset_axes([0.1, 0.1, 0.42, 0.3])
        inset.plot(tt[keep], temp["gas"][keep] / t0g / haff[keep], ".", ms=1.5, color="C0")
        inset.axhline(1.0, color="k", lw=0.8)
        inset.set_xscale("log")
        inset.set_ylabel("gas T / Haff", fontsize=7)
        inset.tick_params(labelsize=6)
    ax.set_xlabel("HCS time since the first frame (σ√(m/T_ref))")
    ax.set_ylabel("T(t) / T_gas(0)")
    ax.set_title("(d) temperature, HCS clock", fontsize=10)

    # (e) tracer MSD
    ax = axes[1, 1]
    tm, msd, se = tracer_msd(traj)
    keep = tm > 0
    ax.plot(tm[keep], msd[keep], "-", color="C3", lw=1.2,
            label=f"tracers ({int(trc.sum())}), from frames")
    ax.fill_between(tm[keep], (msd - se)[keep], (msd + se)[keep], color="C3", alpha=0.25, lw=0,
                    label="± 1 SE over tracers")
    if np.isfinite(temp["gas"][0]):
        m0 = float(np.mean(traj.masses[trc]))
        tb = tm[keep]
        ballistic = 3.0 * t0_ratio * float(temp["gas"][0]) / m0 * tb ** 2
        lim = ballistic <= 3.0 * msd[keep].max()
        ax.plot(tb[lim], ballistic[lim], "k--", lw=1, label=r"ballistic $3T_0(0)t^2/m_0$")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("HCS time since the first frame (σ√(m/T_ref))")
    ax.set_ylabel(r"$\langle |r(t) - r(0)|^2 \rangle$ (σ²)")
    ax.set_title("(e) tracer mean square displacement", fontsize=10)
    ax.legend(fontsize=7.5)

    # (f) what the run was
    ax = axes[1, 2]
    ax.axis("off")
    lc = None
    try:
        lc = float(theory.critical_length(p["alpha"])) * float(theory.mean_free_path(p["density"]))
    except (KeyError, TypeError, ValueError):
        pass
    lines = [
        "(f) the run",
        f"α = {p.get('alpha')}, α0 = {p.get('alpha0')}",
        f"m0/m = {p.get('mass_ratio')}, σ0/σ = {p.get('size_ratio')}",
        f"N = {traj.species.size} ({int(trc.sum())} tracers), nσ³ = {p.get('density')}",
        f"L = {traj.box[0, 0]:.1f} σ" + (f" = {traj.box[0, 0] / lc:.2f} L_c" if lc else ""),
        f"{traj.n_frames} frames, MD time {traj.time[0]:.4g} … {traj.time[-1]:.4g}",
        f"HCS time {traj.physical_time[0]:.4g} … {traj.physical_time[-1]:.4g}",
        f"file {'complete' if traj.complete else 'cut short: ' + traj.status}",
        f"replica seed {traj.seed}",
        f"hcs-tracer {traj.package_version}",
    ]
    ax.text(0.02, 0.98, "\n".join(lines), va="top", ha="left", family="monospace", fontsize=9,
            transform=ax.transAxes)
    fig.suptitle(f"{path}", fontsize=10)
    fig.tight_layout()
    if output is not None:
        import os

        fmt = os.path.splitext(str(output))[1][1:].lower() or "png"
        extra = {"pil_kwargs": {"optimize": True}} if fmt == "png" else {}
        fig.savefig(output, dpi=dpi, format=fmt, **extra)
    return fig
