"""Compiled (numba) kernels of one mapping cycle: the objective and the optimizers that minimize it.

A whole cycle runs inside one compiled call (`map_frame`), so the online path pays the Python call
overhead once. Each finger's problem is one packed row F (77,) (see `pack_problem`):
  F[PF:PF+16]   robot finger parameters (HandModel.params row) [m]
  F[SR:SR+15]   robot normalization scale (5, 3);  F[OR:OR+15] robot normalization offset (5, 3)
  F[HH:HH+15]   normalized human points of this cycle (5, 3)   (written by map_frame)
  F[TH:TH+4]    human angles of this cycle [rad]                (written by map_frame)
  F[OFS:OFS+4]  offsets b [rad];  F[LIM:LIM+8] robot limits lo0, hi0, lo1, hi1, ... [rad]

Numba's on-disk cache (cache=True) is keyed on this file's contents only, yet it holds the callees
from golden.py and kinematics.py compiled in: after editing those, change this file (or delete
app/mapping/__pycache__/kernels.*) or the old callees keep running.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from app.hands.kinematics import finger_points_into
from app.mapping.golden import STATE_SIZE, golden_begin, golden_result, golden_tell

PF, SR, OR, HH, TH, OFS, LIM, ROW = 0, 16, 31, 46, 61, 65, 69, 77

FIXED, GOLDEN, REFINED, NELDER_MEAD, EXHAUSTIVE = 0, 1, 2, 3, 4
METHODS = {"fixed": FIXED, "golden": GOLDEN, "refined": REFINED, "nelder_mead": NELDER_MEAD, "exhaustive": EXHAUSTIVE}

EXHAUSTIVE_GRID = 11  # points per coefficient of the exhaustive 4-D grid
EXHAUSTIVE_STARTS = 8  # Nelder-Mead refinements from the best grid points (and from golden's result)
REFINED_GRID = 3  # points per coefficient of refined's coarse grid (0.5, 1, 1.5 for the default bounds)
REFINED_STEP = 0.05  # refined's initial simplex edge, as a fraction of the bound width
NM_XTOL = 1e-3  # real-time Nelder-Mead stops when the simplex spans less than this in every k ...
NM_XTOL_EXHAUSTIVE = 1e-6  # ... the reference's refinement when it spans less than this ...
NM_MAX_EVALS = 2000  # ... or after this many evaluations


def pack_problem(robot_params, scale_r, offset_r, offsets, robot_limits) -> np.ndarray:
    """The constant part of the five finger rows: (5, 16), (26, 3), (26, 3), (20,), (20, 2) -> (5, 77)."""
    P = np.zeros((5, ROW))
    for f in range(5):
        pts = slice(1 + 5 * f, 6 + 5 * f)
        P[f, PF : PF + 16] = robot_params[f]
        P[f, SR : SR + 15] = scale_r[pts].ravel()
        P[f, OR : OR + 15] = offset_r[pts].ravel()
        P[f, OFS : OFS + 4] = offsets[4 * f : 4 * f + 4]
        P[f, LIM : LIM + 8] = robot_limits[4 * f : 4 * f + 4].ravel()
    return P


@njit(cache=True, nogil=True)
def mapped_cost(k4, F, work, th_r4) -> float:
    """Squared normalized distance of one finger's 5 points for coefficients k4 (4,), clipping included.

    work (5, 3) scratch; th_r4 (4,) receives the robot angles theta_r = clip(k theta_h + b) [rad].
    """
    for i in range(4):
        th_r4[i] = min(max(k4[i] * F[TH + i] + F[OFS + i], F[LIM + 2 * i]), F[LIM + 2 * i + 1])
    finger_points_into(F[PF : PF + 16], th_r4, work)
    s = 0.0
    for i in range(5):
        for c in range(3):
            d = work[i, c] * F[SR + 3 * i + c] + F[OR + 3 * i + c] - F[HH + 3 * i + c]
            s += d * d
    return s


@njit(cache=True, nogil=True)
def golden_sweeps(k4, kb4, eps: float, sweeps: int, F, work, th_r4) -> tuple[int, int]:
    """The seed's method on one finger: coordinate-wise golden section, abd, mcp, pip, dip, `sweeps` times.

    k4 (4,) is the start (warm start) and receives k*. Returns (iterations, evaluations).
    """
    st = np.empty(STATE_SIZE)
    iters, evals = 0, 0
    for _ in range(sweeps):
        for j in range(4):
            x = golden_begin(st, kb4[j, 0], kb4[j, 1])
            while not np.isnan(x):
                k4[j] = x
                x = golden_tell(st, mapped_cost(k4, F, work, th_r4), eps)
            k4[j] = golden_result(st)
            iters += int(st[7])
            evals += int(st[8])
    return iters, evals


@njit(cache=True, nogil=True)
def _clip_box(x, kb4) -> None:
    for i in range(4):
        x[i] = min(max(x[i], kb4[i, 0]), kb4[i, 1])


@njit(cache=True, nogil=True)
def _sort_simplex(simplex, fs) -> None:
    """Insertion sort of the 5 vertices by cost, in place."""
    row = np.empty(4)
    for v in range(1, 5):
        f = fs[v]
        row[:] = simplex[v]
        u = v - 1
        while u >= 0 and fs[u] > f:
            fs[u + 1] = fs[u]
            simplex[u + 1] = simplex[u]
            u -= 1
        fs[u + 1] = f
        simplex[u + 1] = row


@njit(cache=True, nogil=True)
def nelder_mead(k4, kb4, step: float, xtol: float, F, work, th_r4) -> tuple[float, int, int]:
    """Nelder-Mead over the 4-D box kb4 (vertices projected into it), from k4 (receives the best).

    step: initial simplex edge as a fraction of each coefficient's bound width; stops when every
    vertex is within xtol of the best in every coefficient. Returns (best cost, iterations, evaluations).
    """
    simplex = np.empty((5, 4))
    fs = np.empty(5)
    for v in range(5):
        simplex[v] = k4
        if v > 0:
            i = v - 1
            width = step * (kb4[i, 1] - kb4[i, 0])
            simplex[v, i] += width if k4[i] + width <= kb4[i, 1] else -width
        _clip_box(simplex[v], kb4)
        fs[v] = mapped_cost(simplex[v], F, work, th_r4)
    evals, iters = 5, 0
    centroid, xr, xe, xc = np.empty(4), np.empty(4), np.empty(4), np.empty(4)
    while evals < NM_MAX_EVALS:
        _sort_simplex(simplex, fs)
        size = 0.0
        for v in range(1, 5):
            for i in range(4):
                size = max(size, abs(simplex[v, i] - simplex[0, i]))
        if size < xtol:
            break
        iters += 1
        for i in range(4):
            centroid[i] = 0.25 * (simplex[0, i] + simplex[1, i] + simplex[2, i] + simplex[3, i])
            xr[i] = 2.0 * centroid[i] - simplex[4, i]
        _clip_box(xr, kb4)
        fr = mapped_cost(xr, F, work, th_r4)
        evals += 1
        if fr < fs[0]:
            for i in range(4):
                xe[i] = 3.0 * centroid[i] - 2.0 * simplex[4, i]
            _clip_box(xe, kb4)
            fe = mapped_cost(xe, F, work, th_r4)
            evals += 1
            if fe < fr:
                simplex[4], fs[4] = xe, fe
            else:
                simplex[4], fs[4] = xr, fr
        elif fr < fs[3]:
            simplex[4], fs[4] = xr, fr
        else:
            outside = fr < fs[4]
            for i in range(4):
                toward = xr[i] if outside else simplex[4, i]
                xc[i] = centroid[i] + 0.5 * (toward - centroid[i])
            fc = mapped_cost(xc, F, work, th_r4)
            evals += 1
            if fc < min(fr, fs[4]):
                simplex[4], fs[4] = xc, fc
            else:
                for v in range(1, 5):
                    for i in range(4):
                        simplex[v, i] = 0.5 * (simplex[0, i] + simplex[v, i])
                    fs[v] = mapped_cost(simplex[v], F, work, th_r4)
                evals += 4
    best = np.argmin(fs)
    k4[:] = simplex[best]
    return fs[best], iters, evals


@njit(cache=True, nogil=True)
def grid_search(k4, kb4, per_axis: int, best_k, best_f, F, work, th_r4) -> int:
    """Evaluate the per_axis^4 grid over the box; best_k (M, 4) / best_f (M,) receive the M lowest.

    k4 (4,) is scratch. Returns the number of evaluations.
    """
    M = best_f.shape[0]
    best_f[:] = np.inf
    total = per_axis**4
    for g in range(total):
        r = g
        for i in range(4):
            k4[i] = min(kb4[i, 0] + (kb4[i, 1] - kb4[i, 0]) * (r % per_axis) / (per_axis - 1), kb4[i, 1])
            r //= per_axis
        f = mapped_cost(k4, F, work, th_r4)
        if f < best_f[M - 1]:
            pos = M - 1
            while pos > 0 and best_f[pos - 1] > f:
                best_f[pos] = best_f[pos - 1]
                best_k[pos] = best_k[pos - 1]
                pos -= 1
            best_f[pos] = f
            best_k[pos] = k4
    return total


@njit(cache=True, nogil=True)
def polish_best(k4, kb4, starts, start_f, step: float, xtol: float, F, work, th_r4) -> tuple[int, int]:
    """Nelder-Mead from each row of starts (M, 4) with cost start_f (M,); k4 receives the best point seen."""
    best = np.argmin(start_f)
    best_f = start_f[best]
    k4[:] = starts[best]
    iters, evals = 0, 0
    trial = np.empty(4)
    for m in range(starts.shape[0]):
        trial[:] = starts[m]
        f, it, ev = nelder_mead(trial, kb4, step, xtol, F, work, th_r4)
        iters += it
        evals += ev
        if f < best_f:
            best_f = f
            k4[:] = trial
    return iters, evals


@njit(cache=True, nogil=True)
def optimize_finger(method: int, k4, kb4, eps: float, sweeps: int, F, work, th_r4) -> tuple[int, int]:
    """Run `method` on one finger; k4 (4,) holds the start and receives k*. (iterations, evaluations)."""
    if method == FIXED:
        k4[:] = 1.0
        return 0, 0
    if method == GOLDEN:
        return golden_sweeps(k4, kb4, eps, sweeps, F, work, th_r4)
    if method == NELDER_MEAD:
        _clip_box(k4, kb4)
        _, it, ev = nelder_mead(k4, kb4, 0.1, NM_XTOL, F, work, th_r4)
        return it, ev
    if method == REFINED:  # golden from the warm start or the best coarse grid point, then Nelder-Mead
        it0, ev0 = golden_sweeps(k4, kb4, eps, sweeps, F, work, th_r4)
        grid_k, grid_f = np.empty((1, 4)), np.empty(1)
        ev0 += grid_search(np.empty(4), kb4, REFINED_GRID, grid_k, grid_f, F, work, th_r4)
        if grid_f[0] < mapped_cost(k4, F, work, th_r4):
            k4[:] = grid_k[0]
        _, it, ev = nelder_mead(k4, kb4, REFINED_STEP, NM_XTOL, F, work, th_r4)
        return it0 + it, ev0 + 1 + ev
    # exhaustive: the best grid points and the seed's own result, each refined by Nelder-Mead
    starts, start_f = np.empty((EXHAUSTIVE_STARTS + 1, 4)), np.empty(EXHAUSTIVE_STARTS + 1)
    it0, ev0 = golden_sweeps(k4, kb4, eps, sweeps, F, work, th_r4)
    starts[-1] = k4
    start_f[-1] = mapped_cost(k4, F, work, th_r4)
    ev0 += 1 + grid_search(k4, kb4, EXHAUSTIVE_GRID, starts[:-1], start_f[:-1], F, work, th_r4)
    step = 1.0 / (EXHAUSTIVE_GRID - 1)
    it, ev = polish_best(k4, kb4, starts, start_f, step, NM_XTOL_EXHAUSTIVE, F, work, th_r4)
    return it0 + it, ev0 + ev


@njit(cache=True, nogil=True)
def map_frame(th_h, hp, sh, oh, rom, P, palm, kb, eps, sweeps, method, k, th_r, stats) -> int:
    """One mapping cycle of the whole hand.

    th_h (20,) human angles [rad], clipped to rom (20, 2) in place; hp (5, 16) human parameters;
    sh, oh (26, 3) human normalization; P (5, 77) finger rows (pack_problem), their per-cycle part
    is written here; palm: the constant squared distance of the palm origin; kb (20, 2) bounds of k;
    k (20,) start, receives k*; th_r (20,) receives the robot angles [rad]; stats (4,) receives
    D, D_k1, iterations, evaluations. Returns how many human angles were clipped.
    """
    clipped = 0
    for i in range(20):
        v = min(max(th_h[i], rom[i, 0]), rom[i, 1])
        if v != th_h[i]:
            clipped += 1
            th_h[i] = v
    work = np.empty((5, 3))
    ones = np.ones(4)
    th_r4 = np.empty(4)
    cost, cost_k1, iters, evals = palm, palm, 0, 0
    for f in range(5):
        F = P[f]
        finger_points_into(hp[f], th_h[4 * f : 4 * f + 4], work)
        for i in range(5):
            for c in range(3):
                F[HH + 3 * i + c] = work[i, c] * sh[1 + 5 * f + i, c] + oh[1 + 5 * f + i, c]
        F[TH : TH + 4] = th_h[4 * f : 4 * f + 4]
        k4 = k[4 * f : 4 * f + 4]
        it, ev = optimize_finger(method, k4, kb[4 * f : 4 * f + 4], eps, sweeps, F, work, th_r4)
        iters += it
        evals += ev
        cost_k1 += mapped_cost(ones, F, work, th_r4)
        cost += mapped_cost(k4, F, work, th_r4)
        th_r[4 * f : 4 * f + 4] = th_r4
    stats[0] = np.sqrt(cost / 26.0)
    stats[1] = np.sqrt(cost_k1 / 26.0)
    stats[2] = iters
    stats[3] = evals
    return clipped


@njit(cache=True, nogil=True)
def map_frames(th_h, hp, sh, oh, rom, P, palm, kb, eps, sweeps, method, warm, k0, k, th_r, stats) -> int:
    """map_frame over a trajectory th_h (T, 20) in order; k (T, 20), th_r (T, 20), stats (T, 4) outputs.

    Frame 0 starts from k0 (20,); with warm, frame t starts from frame t-1's k*, else from k0.
    Returns how many human angles were clipped in all.
    """
    clipped = 0
    for t in range(th_h.shape[0]):
        k[t] = k[t - 1] if warm and t > 0 else k0
        clipped += map_frame(th_h[t], hp, sh, oh, rom, P, palm, kb, eps, sweeps, method, k[t], th_r[t], stats[t])
    return clipped
