"""Smoothing tracked poses with filterpy: a Kalman filter with outlier gating and an RTS smoother.

Two motion models, both giving x, y (cm), yaw (rad), speed v (cm/s, signed along the heading)
and turn rate w (rad/s) with uncertainties:

- "cv" (default): constant velocity on x and y and constant turn rate on the (unwrapped)
  heading, each driven by white acceleration noise; linear, so filterpy's KalmanFilter and
  its RTS smoother run it exactly and cheaply. Speed is the velocity along the heading.
- "unicycle": the differential-drive kinematics in an unscented filter (state x, y, yaw, v,
  w); the motion constraint tightens the estimates at several times the cost.

Measurements are marker poses (x, y, yaw) at frame times.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter, MerweScaledSigmaPoints, UnscentedKalmanFilter, unscented_transform

GATE_CHI2 = 16.27  # chi-square, 3 dof, 99.9 %
RESET_AFTER = 15  # consecutive gated measurements after which the filter is re-initialised there


def _wrap(a: float | np.ndarray) -> float | np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def fx(x: np.ndarray, dt: float) -> np.ndarray:
    """Unicycle motion over dt with the heading at mid-step."""
    th = x[2] + x[4] * dt / 2
    return np.array([x[0] + x[3] * math.cos(th) * dt, x[1] + x[3] * math.sin(th) * dt, x[2] + x[4] * dt, x[3], x[4]])


def hx(x: np.ndarray) -> np.ndarray:
    return x[:3]


def residual_x(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    y = a - b
    y[2] = _wrap(y[2])
    return y


def residual_z(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    y = a - b
    y[2] = _wrap(y[2])
    return y


def _circular_mean(col: np.ndarray, w: np.ndarray) -> float:
    return math.atan2(float(np.dot(w, np.sin(col))), float(np.dot(w, np.cos(col))))


def x_mean(sigmas: np.ndarray, w: np.ndarray) -> np.ndarray:
    m = np.dot(w, sigmas)
    m[2] = _circular_mean(sigmas[:, 2], w)
    return m


def z_mean(sigmas: np.ndarray, w: np.ndarray) -> np.ndarray:
    m = np.dot(w, sigmas)
    m[2] = _circular_mean(sigmas[:, 2], w)
    return m


@dataclass(frozen=True, kw_only=True)
class FilterConfig:
    """Noise levels: measurement sd (cm, rad), acceleration sd (cm/s^2, rad/s^2)."""

    pos_sd_cm: float = 0.2
    yaw_sd_rad: float = 0.01
    accel_sd: float = 150.0
    turn_accel_sd: float = 15.0
    gate_chi2: float = GATE_CHI2
    model: str = "cv"
    max_speed_cm_s: float = 150.0  # faster than any LEGO-scale robot: the state is held to it
    max_turn_deg_s: float = 720.0
    burst_fraction: float = 0.3  # detections closer in time than this many median frame intervals


def process_noise(dt: float, cfg: FilterConfig) -> np.ndarray:
    """Discrete white-acceleration noise for (v, w) coupled into x, y, yaw (diagonal approximation)."""
    qa, qw = cfg.accel_sd**2, cfg.turn_accel_sd**2
    Q = np.zeros((5, 5))
    Q[0, 0] = Q[1, 1] = qa * dt**3 / 3 + 1e-4 * dt
    Q[2, 2] = qw * dt**3 / 3 + 1e-6 * dt
    Q[3, 3] = qa * dt
    Q[4, 4] = qw * dt
    return Q


@dataclass
class Smoothed:
    """Filter output at the measurement times: states (n, 5), covariances (n, 5, 5), which frames'
    measurements were used, and how many were gated out."""

    t: np.ndarray
    x: np.ndarray
    P: np.ndarray
    used: np.ndarray
    gated: int
    bursts: int = 0  # detections not used because the next came too soon after (timestamps in a burst)
    implausible: int = 0  # states that reached the speed or turn-rate limit and were held to it

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States (m, 5) and standard deviations (m, 5) interpolated at times t (NaN outside)."""
        t = np.asarray(t, dtype=float)
        out = np.full((len(t), 5), np.nan)
        sd = np.full((len(t), 5), np.nan)
        if len(self.t) == 0:
            return out, sd
        inside = (t >= self.t[0]) & (t <= self.t[-1])
        cols, sds = self._columns()
        for j in range(5):
            out[inside, j] = np.interp(t[inside], self.t, cols[:, j])
            sd[inside, j] = np.interp(t[inside], self.t, sds[:, j])
        out[:, 2] = _wrap(out[:, 2])
        return out, sd

    def _columns(self) -> tuple[np.ndarray, np.ndarray]:
        """The states with the heading unwrapped, and the standard deviations, made once (the fits
        ask for poses thousands of times); made again if the arrays were replaced."""
        key = (id(self.x), id(self.P), self.x.shape)
        cached = self.__dict__.get("_cols")
        if cached is None or cached[0] != key:
            cols = self.x.copy()
            yaw = cols[:, 2]
            known = np.isfinite(yaw)  # rows before the first detection are NaN: unwrap would spread them
            yaw[known] = np.unwrap(yaw[known])
            sds = np.sqrt(np.maximum(np.diagonal(self.P, axis1=1, axis2=2), 0))
            cached = self.__dict__["_cols"] = (key, cols, sds)
        return cached[1], cached[2]


MODELS = ("cv", "unicycle")


def burst_frames(t: np.ndarray, z: np.ndarray, fraction: float) -> np.ndarray:
    """Detections whose next detection's time is less than `fraction` of the median frame interval
    later: no camera delivers frames that fast, so these times were taken when a busy host read
    frames in a burst. Only the last of a burst is kept (its time is the nearest to the truth);
    using them all would turn real motion over compressed time into absurd speeds."""
    det = np.flatnonzero(np.isfinite(z).all(axis=1))
    out = np.zeros(len(t), bool)
    if len(det) < 3:
        return out
    d = np.diff(t[det])
    out[det[:-1][d < fraction * float(np.median(d))]] = True
    return out


def smooth(t: np.ndarray, z: np.ndarray, cfg: FilterConfig | None = None) -> Smoothed:
    """Filter and RTS-smooth poses z (n, 3; NaN rows = no detection) at times t (n,).

    A measurement whose Mahalanobis distance to the prediction exceeds the gate is not used
    (a misdetection); after RESET_AFTER gated ones in a row the filter restarts at the next.
    Detections in a timestamp burst (`burst_frames`) are not used; the constant-velocity
    filter's speed and turn rate are held to the configured physical limits.
    """
    cfg = cfg or FilterConfig()
    burst = burst_frames(np.asarray(t, float), z, cfg.burst_fraction)
    if burst.any():
        z = z.copy()
        z[burst] = np.nan
    if cfg.model == "cv":
        out = _smooth_cv(t, z, cfg)
        out.bursts = int(burst.sum())
        return out
    if cfg.model != "unicycle":
        raise ValueError(f"unknown motion model {cfg.model!r} (expected one of {', '.join(MODELS)})")
    n = len(t)
    X = np.zeros((n, 5))
    P = np.zeros((n, 5, 5))
    used = np.zeros(n, bool)
    if n == 0:
        return Smoothed(t, X, P, used, 0)
    points = MerweScaledSigmaPoints(5, alpha=1.0, beta=0.0, kappa=0.0, subtract=residual_x)
    ukf = UnscentedKalmanFilter(
        dim_x=5,
        dim_z=3,
        dt=1 / 30,
        hx=hx,
        fx=fx,
        points=points,
        x_mean_fn=x_mean,
        z_mean_fn=z_mean,
        residual_x=residual_x,
        residual_z=residual_z,
    )
    R = np.diag([cfg.pos_sd_cm**2, cfg.pos_sd_cm**2, cfg.yaw_sd_rad**2])
    ukf.R = R
    started = False
    gated = streak = implausible = 0
    vmax, wmax = cfg.max_speed_cm_s, math.radians(cfg.max_turn_deg_s)
    p0 = np.diag([cfg.pos_sd_cm**2, cfg.pos_sd_cm**2, cfg.yaw_sd_rad**2, 40.0**2, 4.0**2])
    for k in range(n):
        has = bool(np.isfinite(z[k]).all())
        if not started:
            if has:
                ukf.x = _start_state(z[k])
                ukf.P = p0.copy()
                started, used[k] = True, True
            X[k], P[k] = ukf.x, ukf.P
            continue
        dt = float(t[k] - t[k - 1])
        ukf.Q = process_noise(dt, cfg)
        ukf.predict(dt=dt)
        if has:
            y = residual_z(z[k].copy(), ukf.x[:3].copy())
            S = ukf.P[:3, :3] + R
            d2 = float(y @ np.linalg.solve(S, y))
            if d2 <= cfg.gate_chi2:
                _update(ukf, y, S, R)
                used[k] = True
                streak = 0
            else:
                gated += 1
                streak += 1
                if streak >= RESET_AFTER:
                    ukf.x = _start_state(z[k])
                    ukf.P = p0.copy()
                    used[k] = True
                    streak = 0
        ukf.P = (ukf.P + ukf.P.T) / 2
        implausible += _hold_unicycle(ukf.x, vmax, wmax)
        X[k], P[k] = ukf.x, ukf.P
    first = int(np.argmax(used)) if used.any() else n
    Xs, Ps = _rts(ukf, t, X, P, cfg, first)
    for row in Xs[first:]:
        _hold_unicycle(row, vmax, wmax)
    Xs[:first] = np.nan
    return Smoothed(t, Xs, Ps, used, gated, int(burst.sum()), implausible)


def _hold_unicycle(x5: np.ndarray, vmax: float, wmax: float) -> int:
    """Hold a (x, y, yaw, v, w) state's speed and turn rate to the limits; 1 if it had to."""
    over = int(abs(x5[3]) > vmax or abs(x5[4]) > wmax)
    x5[3] = float(np.clip(x5[3], -vmax, vmax))
    x5[4] = float(np.clip(x5[4], -wmax, wmax))
    return over


_H = np.eye(3, 5)


def _start_state(zk: np.ndarray) -> np.ndarray:
    """A unicycle state at rest on a measurement (its yaw wrapped, like every other state)."""
    return np.array([zk[0], zk[1], _wrap(zk[2]), 0.0, 0.0])


def _update(ukf: UnscentedKalmanFilter, y: np.ndarray, S: np.ndarray, R: np.ndarray) -> None:
    """Measurement update. The measurement (x, y, yaw) is linear in the state, so the exact
    Kalman update is used, in Joseph form to keep the covariance positive definite."""
    K = np.linalg.solve(S, _H @ ukf.P).T
    ukf.x = ukf.x + K @ y
    ukf.x[2] = _wrap(ukf.x[2])
    A = np.eye(5) - K @ _H
    ukf.P = A @ ukf.P @ A.T + K @ R @ K.T


def _rts(
    ukf: UnscentedKalmanFilter, t: np.ndarray, X: np.ndarray, P: np.ndarray, cfg: FilterConfig, first: int
) -> tuple[np.ndarray, np.ndarray]:
    """Unscented RTS smoother with the process noise of each step's own dt (from `first` on)."""
    xs, ps = X.copy(), P.copy()
    ns = ukf._num_sigmas
    sig_f = np.zeros((ns, 5))
    for k in range(len(t) - 2, first - 1, -1):
        dt = float(t[k + 1] - t[k])
        sig = ukf.points_fn.sigma_points(X[k], P[k])
        for i in range(ns):
            sig_f[i] = fx(sig[i], dt)
        xb, Pb = unscented_transform(sig_f, ukf.Wm, ukf.Wc, process_noise(dt, cfg), x_mean, residual_x)
        Pxb = np.zeros((5, 5))
        for i in range(ns):
            Pxb += ukf.Wc[i] * np.outer(residual_x(sig[i].copy(), X[k]), residual_x(sig_f[i].copy(), xb))
        K = Pxb @ np.linalg.inv(Pb)
        xs[k] = X[k] + K @ residual_x(xs[k + 1].copy(), xb)
        xs[k, 2] = _wrap(xs[k, 2])
        ps[k] = P[k] + K @ (ps[k + 1] - Pb) @ K.T
    return xs, ps


# --- the constant-velocity model ------------------------------------------------------------------
_H6 = np.zeros((3, 6))
_H6[0, 0] = _H6[1, 2] = _H6[2, 4] = 1.0


def _cv_FQ(
    dt: float, cfg: FilterConfig, cache: dict[float, tuple[np.ndarray, np.ndarray]] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Transition and process noise over dt (cached per 0.1 ms of dt: frame intervals repeat)."""
    if cache is not None:
        key = round(dt, 4)
        if key not in cache:
            cache[key] = _cv_FQ(key, cfg)
        return cache[key]
    F = np.eye(6)
    F[0, 1] = F[2, 3] = F[4, 5] = dt
    block = np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    Q = np.zeros((6, 6))
    for i, q in ((0, cfg.accel_sd**2), (2, cfg.accel_sd**2), (4, cfg.turn_accel_sd**2)):
        Q[i : i + 2, i : i + 2] = q * block
    return F, Q


def _smooth_cv(t: np.ndarray, z: np.ndarray, cfg: FilterConfig) -> Smoothed:
    n = len(t)
    used = np.zeros(n, bool)
    X6 = np.zeros((n, 6))
    P6 = np.zeros((n, 6, 6))
    Fs = np.zeros((n, 6, 6))
    Qs = np.zeros((n, 6, 6))
    kf = KalmanFilter(dim_x=6, dim_z=3)
    kf.x = np.zeros(6)
    kf.H = _H6
    kf.R = np.diag([cfg.pos_sd_cm**2, cfg.pos_sd_cm**2, cfg.yaw_sd_rad**2])
    p0 = np.diag([cfg.pos_sd_cm**2, 40.0**2, cfg.pos_sd_cm**2, 40.0**2, cfg.yaw_sd_rad**2, 4.0**2])
    started = False
    gated = streak = implausible = 0
    vmax, wmax = cfg.max_speed_cm_s, math.radians(cfg.max_turn_deg_s)
    cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
    finite = np.isfinite(z).all(axis=1)
    for k in range(n):
        zk = z[k]
        has = bool(finite[k])
        if k > 0:
            F, Q = _cv_FQ(float(t[k] - t[k - 1]), cfg, cache)
        else:
            F, Q = np.eye(6), np.zeros((6, 6))
        Fs[k], Qs[k] = F, Q
        if not started:
            if has:
                kf.x = np.array([zk[0], 0.0, zk[1], 0.0, zk[2], 0.0])
                kf.P = p0.copy()
                started, used[k] = True, True
            X6[k], P6[k] = kf.x, kf.P
            continue
        kf.predict(F=F, Q=Q)
        if has:
            # the heading state is continuous (unwrapped): bring the measurement next to it
            meas = np.array([zk[0], zk[1], kf.x[4] + _wrap(zk[2] - kf.x[4])])
            P = kf.P
            y = meas - kf.x[0:6:2]
            S = P[0:6:2, 0:6:2] + kf.R
            d2 = float(y @ np.linalg.solve(S, y))
            if d2 <= cfg.gate_chi2:
                kf.update(meas)
                used[k] = True
                streak = 0
            else:
                gated += 1
                streak += 1
                if streak >= RESET_AFTER:
                    kf.x = np.array([zk[0], 0.0, zk[1], 0.0, meas[2], 0.0])
                    kf.P = p0.copy()
                    used[k] = True
                    streak = 0
            implausible += _hold_to_limits(kf.x, vmax, wmax)
        X6[k], P6[k] = kf.x, kf.P
    first = int(np.argmax(used)) if used.any() else n
    X6[:first] = np.nan  # nothing is known before the first detection
    if first < n - 1:
        # filterpy's smoother takes Fs[k + 1] as the step k -> k + 1: exactly how they are stored
        xs, ps, _, _ = kf.rts_smoother(X6[first:], P6[first:], Fs=Fs[first:], Qs=Qs[first:])
        for row in xs:
            _hold_to_limits(row, vmax, wmax)
        X6[first:], P6[first:] = xs, ps
    return Smoothed(t, *_to_pose_state(X6, P6), used, gated, implausible=implausible)


def _hold_to_limits(x6: np.ndarray, vmax: float, wmax: float) -> int:
    """Hold a (x, vx, y, vy, yaw, w) state's speed and turn rate to the limits; 1 if it had to."""
    v = math.hypot(x6[1], x6[3])
    over = 0
    if v > vmax:
        x6[1] *= vmax / v
        x6[3] *= vmax / v
        over = 1
    if abs(x6[5]) > wmax:
        x6[5] = math.copysign(wmax, x6[5])
        over = 1
    return over


def _to_pose_state(X6: np.ndarray, P6: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(x, vx, y, vy, yaw, w) -> (x, y, yaw, v, w) with v along the heading; covariance by the
    Jacobian of that map."""
    th = X6[:, 4]
    c, s = np.cos(th), np.sin(th)
    vx, vy = X6[:, 1], X6[:, 3]
    X = np.stack([X6[:, 0], X6[:, 2], _wrap(th), vx * c + vy * s, X6[:, 5]], axis=1)
    J = np.zeros((len(X6), 5, 6))
    J[:, 0, 0] = J[:, 1, 2] = J[:, 2, 4] = J[:, 4, 5] = 1.0
    J[:, 3, 1], J[:, 3, 3], J[:, 3, 4] = c, s, -vx * s + vy * c
    return X, J @ P6 @ np.transpose(J, (0, 2, 1))
