"""Compiled (numba) inner loops of the contest engine: beam geometry, readings, drive set-points.

Each function does, for every robot due at an event, the arithmetic that would otherwise
cost dozens of small numpy calls; MuJoCo calls and the controllers stay outside. Compiled
on first use and cached next to this file.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim.beams import _ray_box, _ray_cylinder_y, _ray_sphere


@njit(cache=True)
def beams(e, s, r, hist, l_ir, l_br, org, vec, n_ir, arena, wall_h, radius, ray_len, scale,
          p_world, v_world, d_walls, cos_walls, p_other, v_other, cand, local):  # pragma: no cover - compiled
    """Rays of robots (s[i], r[i]) for their update at physics step e.

    Each ray starts from the robot's pose at the step its reading is from (e minus the IR
    sensor's latency l_ir[s, r, sensor] or the brush latency l_br[s, r], at least 0).
    Fills, per robot i and ray j (metres, world frame):
    p_world/v_world: the ray; d_walls: distance to the arena walls' inner faces times scale
    (inf: none); cos_walls: the cosine of the angle between the ray and that wall's normal (1: none);
    cand[i, j]: the ray passes within the other robot's radius (radius[s, other], m) then,
    ahead of its origin and within ray_len[s, r, j] (m), so it may meet it;
    p_other/v_other: the ray carried through the other robot's frame at that step into its
    frame at step e (for casting against it now), or with `local` the ray in the other
    robot's own frame at that step.
    """
    m = s.shape[0]
    nrays = org.shape[2]
    for i in range(m):
        si, ri = s[i], r[i]
        for j in range(nrays):
            tau = e - (l_ir[si, ri, j * 4 // n_ir] if j < n_ir else l_br[si, ri])
            if tau < 0:
                tau = 0
            x, y, th = hist[si, tau, ri, 0], hist[si, tau, ri, 1], hist[si, tau, ri, 2]
            c, sn = math.cos(th), math.sin(th)
            ox, oy, oz = org[si, ri, j, 0], org[si, ri, j, 1], org[si, ri, j, 2]
            vx, vy, vz = vec[si, ri, j, 0], vec[si, ri, j, 1], vec[si, ri, j, 2]
            px, py = x + c * ox - sn * oy, y + sn * ox + c * oy
            dx, dy = c * vx - sn * vy, sn * vx + c * vy
            p_world[i, j, 0], p_world[i, j, 1], p_world[i, j, 2] = px, py, oz
            v_world[i, j, 0], v_world[i, j, 1], v_world[i, j, 2] = dx, dy, vz
            w, h = arena[si, 0], arena[si, 1]
            t, cw = np.inf, 1.0
            if dx > 0:
                t, cw = (w - px) / dx, dx
            elif dx < 0:
                t, cw = -px / dx, -dx
            if dy > 0 and (h - py) / dy < t:
                t, cw = (h - py) / dy, dy
            elif dy < 0 and -py / dy < t:
                t, cw = -py / dy, -dy
            cos_walls[i, j] = cw
            zh = oz + vz * t
            inside = px > 0 and py > 0 and px < w and py < h
            d_walls[i, j] = t * scale if (inside and t < np.inf and zh >= 0 and zh <= wall_h) else np.inf
            # the other robot: then and now
            qx, qy, qth = hist[si, tau, 1 - ri, 0], hist[si, tau, 1 - ri, 1], hist[si, tau, 1 - ri, 2]
            rho = radius[si, 1 - ri]
            hh = dx * dx + dy * dy  # squared horizontal part of the unit direction
            ex, ey = qx - px, qy - py
            if hh < 1e-12:
                cand[i, j] = ex * ex + ey * ey < rho * rho
            else:
                tc = (ex * dx + ey * dy) / hh  # distance along the ray of the closest approach
                gx, gy = ex - tc * dx, ey - tc * dy
                g2 = gx * gx + gy * gy
                if g2 >= rho * rho:
                    cand[i, j] = False
                else:
                    half = math.sqrt((rho * rho - g2) / hh)
                    cand[i, j] = tc + half >= 0 and tc - half <= ray_len[si, ri, j]
            if local:
                nx, ny, nth = 0.0, 0.0, 0.0
            else:
                nx, ny, nth = hist[si, e, 1 - ri, 0], hist[si, e, 1 - ri, 1], hist[si, e, 1 - ri, 2]
            cc, ss = math.cos(nth - qth), math.sin(nth - qth)
            rx, ry = px - qx, py - qy
            p_other[i, j, 0], p_other[i, j, 1], p_other[i, j, 2] = nx + cc * rx - ss * ry, ny + ss * rx + cc * ry, oz
            v_other[i, j, 0], v_other[i, j, 1], v_other[i, j, 2] = cc * dx - ss * dy, ss * dx + cc * dy, vz


@njit(cache=True)
def readings(e, s, r, c, dist, robot_near, robot_factor, nr, brush_len, noise_ir, noise_idx, noise_br, resp_x,
             resp_lo, resp_hi, resp_n, max_range, rresp_x, rresp_lo, rresp_hi, rresp_n, robot_range, present, p_miss,
             p_false, hist, hall_window, hall_thr, raw, raw_log, ir_log, done, incidence, wall_d, cos_walls, resp_est,
             edge):  # pragma: no cover - compiled
    """Raw channel values (0..255 IR, 0/1 brushes and Hall) for robots (s[i], r[i]) at update c[i].

    dist (m, R): beam distances in cm (inf = nothing), IR cone rays first (4 x nr), then the
    4 brushes. IR: the nearest of a beam's rays; uniform between the envelope response's low
    and high at that distance (linear between rows, flat beyond them), times robot_factor[s, r]
    when that nearest ray's surface is the other robot (robot_near, (m, R) bool), rounded half
    to even, 0 beyond the drawn range; where robot r has the other robot's own table (rresp_n[r] > 0,
    envelope extension) a reading of the other robot is between that table's low and high instead,
    0 beyond robot_range[s, r]; the uniform is noise_ir[s, r, c] or, where noise_idx[s, r, k] >= 0
    (sample-and-hold), noise_ir[s, r, noise_idx] so a held sample keeps its noisy value.
    Where incidence[s, r] > 0 (envelope extension) and the nearest ray met the arena wall (its
    distance is wall_d, the walls' alone), the reading is cos_walls ** incidence times the
    response's, and 0 where the response's estimate (resp_est) at the distance times that factor
    is below edge[s, r], the estimate at the drawn range.
    Brush: a touch within brush_len is missed with p_miss, a false touch appears with p_false.
    Hall: 1 when the robot moved less than hall_thr (m) over the last hall_window physics steps.
    Writes raw (m, 9), and logs raw_log[s, r, c] = raw,
    ir_log[s, r, c] = the IR beam distances, done[s, r] = c + 1.
    """
    m = s.shape[0]
    for i in range(m):
        si, ri, ci = s[i], r[i], c[i]
        n = resp_n[ri]
        for k in range(4):
            d = np.inf
            robot = False
            near = k * nr
            for q in range(nr):
                if dist[i, k * nr + q] < d:
                    d = dist[i, k * nr + q]
                    robot = robot_near[i, k * nr + q]
                    near = k * nr + q
            ir_log[si, ri, ci, k] = d
            value = 0.0
            table = robot and rresp_n[ri] > 0
            reach = robot_range[si, ri] if table else max_range[si, ri]
            if d < np.inf and d <= reach and present[si, ri, k]:
                j = noise_idx[si, ri, k]
                u = noise_ir[si, ri, ci if j < 0 else j, k]
                if table:
                    nn = rresp_n[ri]
                    lo = np.interp(d, rresp_x[ri, :nn], rresp_lo[ri, :nn])
                    hi = np.interp(d, rresp_x[ri, :nn], rresp_hi[ri, :nn])
                    value = lo + u * (hi - lo)
                else:
                    lo = np.interp(d, resp_x[ri, :n], resp_lo[ri, :n])
                    hi = np.interp(d, resp_x[ri, :n], resp_hi[ri, :n])
                    value = lo + u * (hi - lo)
                    if robot:
                        value *= robot_factor[si, ri]
                    elif incidence[si, ri] > 0 and abs(d - wall_d[i, near]) <= 1e-6 * (1.0 + d):
                        f = cos_walls[i, near] ** incidence[si, ri]
                        if f < 1.0:
                            value *= f
                            if np.interp(d, resp_x[ri, :n], resp_est[ri, :n]) * f < edge[si, ri]:
                                value = 0.0
                value = np.rint(value)
                value = min(max(value, 0.0), 255.0)
            raw[i, k] = int(value)
        for k in range(4):
            touching = dist[i, 4 * nr + k] <= brush_len and present[si, ri, 4 + k]
            u = noise_br[si, ri, ci, k]
            raw[i, 4 + k] = 1 if ((touching and u >= p_miss[si, ri]) or (not touching and u < p_false[si, ri])) else 0
        back = max(e - hall_window, 0)
        mx = hist[si, e, ri, 0] - hist[si, back, ri, 0]
        my = hist[si, e, ri, 1] - hist[si, back, ri, 1]
        raw[i, 8] = 1 if mx * mx + my * my < hall_thr * hall_thr else 0
        for k in range(9):
            raw_log[si, ri, ci, k] = raw[i, k]
        done[si, ri] = ci + 1


@njit(cache=True)
def drive_setpoints(ids, n0, n1, l_act, period, cmd, fwd, turn, code0, stop, out):  # pragma: no cover
    """Drive set-points (forward m/s, 0, yaw rad/s per robot) of contests ids for steps n0..n1-1.

    The command in force at step n is the one chosen at update (n - l_act) // period (stop
    before the first one arrives). out: (len(ids), n1 - n0, 6).
    """
    for a in range(ids.shape[0]):
        si = ids[a]
        for t in range(n1 - n0):
            n = n0 + t
            for ri in range(2):
                k = n - l_act[si, ri]
                if k < 0:
                    cl, cr = stop - code0, stop - code0
                else:
                    u = k // period[si, ri]
                    cl, cr = cmd[si, ri, u, 0] - code0, cmd[si, ri, u, 1] - code0
                out[a, t, 3 * ri] = fwd[si, ri, cl, cr]
                out[a, t, 3 * ri + 1] = 0.0
                out[a, t, 3 * ri + 2] = turn[si, ri, cl, cr]


@njit(cache=True)
def lag_setpoints(ids, out, state, decay, mean):  # pragma: no cover - compiled
    """A first-order lag (time constant tau) of the drive set-points, exact for piecewise-constant
    commands: over a physics step of dt with commanded value u, the lagged value goes from y to
    u + (y - u) * decay (decay = exp(-dt / tau)) and the step is given its mean over the step,
    u + (y - u) * mean (mean = tau / dt * (1 - decay)), so distance is not lost to the step
    size. decay = mean = 0: no lag. state (K, 6) carries y between segments; out
    (len(ids), steps, 6) is filtered in place."""
    for a in range(ids.shape[0]):
        si = ids[a]
        for t in range(out.shape[1]):
            for ri in range(2):
                dk, mn = decay[si, ri], mean[si, ri]
                for q in range(3 * ri, 3 * ri + 3):
                    u = out[a, t, q]
                    y = state[si, q]
                    out[a, t, q] = u + (y - u) * mn
                    state[si, q] = u + (y - u) * dk


@njit(cache=True)
def limited_setpoints(ids, out, state, decay, mean, dv_max, half_base_cm, cm):  # pragma: no cover - compiled
    """The drive set-points through the wheels' lag (as lag_setpoints; decay = mean = 0: none) and
    then an acceleration limit per wheel: over a physics step neither wheel's speed changes by more
    than dv_max (cm/s; inf: no limit). Set-points are (forward m/s, lateral, yaw rad/s); a wheel's
    speed is forward / cm -/+ yaw * half_base_cm. A limited wheel moves linearly over the step, so
    the step is given the mean of its two ends. Without a lag, a wheel that reaches its set-point
    within the step (the ramp's last step) ramps for the part gap / dv_max of it and holds the
    set-point after, and the step is given that mean (not the set-point's: a ramp's last step
    would gain or lose half of its area); with a lag, the lag's own mean. state (K, 6)
    carries the set-points between segments; out (len(ids), steps, 6) is filtered in place."""
    for a in range(ids.shape[0]):
        si = ids[a]
        for t in range(out.shape[1]):
            for ri in range(2):
                dk, mn, lim = decay[si, ri], mean[si, ri], dv_max[si, ri]
                q = 3 * ri
                yf, yy, yt = state[si, q], state[si, q + 1], state[si, q + 2]
                uf, uy, ut = out[a, t, q], out[a, t, q + 1], out[a, t, q + 2]
                nf, nt = uf + (yf - uf) * dk, ut + (yt - ut) * dk
                mf, mt = uf + (yf - uf) * mn, ut + (yt - ut) * mn
                out[a, t, q + 1] = uy + (yy - uy) * mn
                state[si, q + 1] = uy + (yy - uy) * dk
                yl, yr = yf / cm - yt * half_base_cm, yf / cm + yt * half_base_cm
                nl, nr = nf / cm - nt * half_base_cm, nf / cm + nt * half_base_cm
                ml, mr = mf / cm - mt * half_base_cm, mf / cm + mt * half_base_cm
                if nl - yl > lim:
                    nl, ml = yl + lim, yl + 0.5 * lim
                elif yl - nl > lim:
                    nl, ml = yl - lim, yl - 0.5 * lim
                elif dk == 0.0 and lim > 0.0:  # reached within the step: the ramp's part, then held
                    ml = nl + 0.5 * (yl - nl) * abs(yl - nl) / lim
                if nr - yr > lim:
                    nr, mr = yr + lim, yr + 0.5 * lim
                elif yr - nr > lim:
                    nr, mr = yr - lim, yr - 0.5 * lim
                elif dk == 0.0 and lim > 0.0:
                    mr = nr + 0.5 * (yr - nr) * abs(yr - nr) / lim
                state[si, q] = (nl + nr) * 0.5 * cm
                state[si, q + 2] = (nr - nl) / (2.0 * half_base_cm)
                out[a, t, q] = (ml + mr) * 0.5 * cm
                out[a, t, q + 2] = (mr - ml) / (2.0 * half_base_cm)


@njit(cache=True)
def networks(raw, net, w_in, thr, w_out, lower, upper, h_mask, integer, three_level, lo_band, hi_band,
             mul, cmd):  # pragma: no cover - compiled
    """Motor commands (left, right) of networks net[i] for raw channels raw[i], as sim.controller.evaluate.

    integer: the CPL arithmetic (inputs scaled to 0..mul, hidden sums truncated toward zero when
    divided by mul; w_in etc. are the quantised int64 arrays); else floats on inputs in [0, 1].
    Writes cmd (m, 2): -1 slowreverse, 0 stop, 2 fastforward.
    """
    m, nc = raw.shape
    nh = w_in.shape[1]
    x = np.zeros(nc, w_in.dtype)
    hidden = np.zeros(nh, w_in.dtype)
    for i in range(m):
        b = net[i]
        for k in range(nc):
            v = raw[i, k]
            if k >= 4:
                x[k] = (mul if integer else 1) if v != 0 else 0
            elif three_level:
                if v < lo_band:
                    x[k] = 0
                elif v < hi_band:
                    x[k] = mul // 2 if integer else 0.5
                else:
                    x[k] = mul if integer else 1
            else:
                x[k] = v * mul // 255 if integer else v / 255.0
        for j in range(nh):
            total = x[0] * 0
            for k in range(nc):
                total += w_in[b, j, k] * x[k]
            if integer:
                q = abs(total) // mul
                total = q if total >= 0 else -q
            hidden[j] = 1 if (h_mask[b, j] and total >= thr[b, j]) else 0
        for o in range(2):
            s = hidden[0] * 0
            for j in range(nh):
                s += w_out[b, o, j] * hidden[j]
            cmd[i, o] = -1 if s < lower[b, o] else (2 if s > upper[b, o] else 0)


@njit(cache=True)
def unpack_min(dist, rows, col, valid, d, scale):  # pragma: no cover - compiled
    """dist[rows[q], col[q, k]] = min(itself, d[q, k] * scale) for real entries that hit (d >= 0)."""
    for q in range(rows.shape[0]):
        for k in range(col.shape[1]):
            if valid[q, k] and d[q, k] >= 0:
                i, j = rows[q], col[q, k]
                dist[i, j] = min(dist[i, j], d[q, k] * scale)


@njit(cache=True)
def plan(cand, r, p, v, rows, cols, valid, pnt, vec, info):  # pragma: no cover - compiled
    """Pack, per sensing role, the rows with candidate rays and their rays for one cast each.

    For role q (0 predator, 1 prey): rows[q, :n] are the row indices, and pnt/vec[q, :n, :w]
    their candidate rays (each row's first, padded with repeats of its first), cols the ray
    indices, valid whether an entry is real; info[q] = (n, w).
    """
    m, nrays = cand.shape
    for q in range(2):
        n, w = 0, 0
        for i in range(m):
            if r[i] != q:
                continue
            cnt = 0
            for j in range(nrays):
                if cand[i, j]:
                    cnt += 1
            if cnt:
                rows[q, n] = i
                n += 1
                w = max(w, cnt)
        info[q, 0], info[q, 1] = n, w
        for a in range(n):
            i = rows[q, a]
            k = 0
            for j in range(nrays):
                if cand[i, j]:
                    for t in range(3):
                        pnt[q, a, k, t] = p[i, j, t]
                        vec[q, a, k, t] = v[i, j, t]
                    cols[q, a, k] = j
                    valid[q, a, k] = True
                    k += 1
            for kk in range(k, w):
                for t in range(3):
                    pnt[q, a, kk, t] = pnt[q, a, 0, t]
                    vec[q, a, kk, t] = vec[q, a, 0, t]
                cols[q, a, kk] = cols[q, a, 0]
                valid[q, a, kk] = False


@njit(cache=True)
def decide(e, s, r, c, dist, robot_near, robot_factor, nr, brush_len, noise_ir, noise_idx, noise_br, resp_x, resp_lo,
           resp_hi, resp_n, max_range, rresp_x, rresp_lo, rresp_hi, rresp_n, robot_range, present, p_miss, p_false,
           hist, hall_window, hall_thr, raw_log, ir_log, done, k,
           w_in, thr, w_out, lower, upper, h_mask, integer, three_level, lo_band, hi_band, mul,
           cmd_log, incidence, wall_d, cos_walls, resp_est, edge):  # pragma: no cover - compiled
    """readings() then networks() for the due robots, logging raw readings and commands."""
    m = s.shape[0]
    raw = np.empty((m, 9), np.int64)
    readings(e, s, r, c, dist, robot_near, robot_factor, nr, brush_len, noise_ir, noise_idx, noise_br, resp_x,
             resp_lo, resp_hi, resp_n, max_range, rresp_x, rresp_lo, rresp_hi, rresp_n, robot_range, present, p_miss,
             p_false, hist, hall_window, hall_thr, raw, raw_log, ir_log, done, incidence, wall_d, cos_walls, resp_est,
             edge)
    net = r * k + s
    cmd = np.empty((m, 2), np.int64)
    networks(raw, net, w_in, thr, w_out, lower, upper, h_mask, integer, three_level, lo_band, hi_band, mul, cmd)
    for i in range(m):
        cmd_log[s[i], r[i], c[i], 0] = cmd[i, 0]
        cmd_log[s[i], r[i], c[i], 1] = cmd[i, 1]


@njit(cache=True)
def absorb(ids, cur, q, sd, touch_adr, hist, end, caught, active):  # pragma: no cover - compiled
    """Store a rollout's poses (q: (n, L, 6), the states after each step) in hist and end the
    contests whose touch sensor fired (sd: the sensors before each step); returns how many ended."""
    ended = 0
    for a in range(ids.shape[0]):
        k = ids[a]
        for j in range(q.shape[1]):
            for t in range(6):
                hist[k, cur + 1 + j, t // 3, t % 3] = q[a, j, t]
        for j in range(sd.shape[1]):
            if sd[a, j, touch_adr] > 0:
                end[k] = cur + j
                caught[k] = True
                active[k] = False
                ended += 1
                break
    return ended


@njit(cache=True)
def cast_parts(cand, s, r, p_local, v_local, boxes, nboxes, cyl, sph, dist, scale):  # pragma: no cover - compiled
    """For candidate rays, the nearest part of the other robot (rays given in its own frame, m):
    dist[i, j] = min(dist[i, j], distance * scale). boxes (K, 2, B, 6) with nboxes[k, role] in use,
    cyl (K, 2, C, 5) cylinders along y (centre, radius, half length), sph (K, 2, S, 4) spheres."""
    m, nrays = cand.shape
    for i in range(m):
        k, o = s[i], 1 - r[i]
        for j in range(nrays):
            if not cand[i, j]:
                continue
            ox, oy, oz = p_local[i, j, 0], p_local[i, j, 1], p_local[i, j, 2]
            dx, dy, dz = v_local[i, j, 0], v_local[i, j, 1], v_local[i, j, 2]
            best = np.inf
            for q in range(nboxes[k, o]):
                best = min(best, _ray_box(ox, oy, oz, dx, dy, dz, boxes[k, o, q]))
            for q in range(cyl.shape[2]):
                c = cyl[k, o, q]
                best = min(best, _ray_cylinder_y(ox, oy, oz, dx, dy, dz, c[0], c[1], c[2], c[3], c[4]))
            for q in range(sph.shape[2]):
                c = sph[k, o, q]
                best = min(best, _ray_sphere(ox, oy, oz, dx, dy, dz, c[0], c[1], c[2], c[3]))
            if best < np.inf:
                dist[i, j] = min(dist[i, j], best * scale)
