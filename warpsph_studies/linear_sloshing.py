"""Linear sloshing theory and its checks: the mode-1 period of a free standing wave, and the
wall-pressure amplitude under sway far from resonance (linear potential flow; docs/linear_sloshing.md).

The benchmark ``python -m benchmarks.linear_sloshing`` prints these checks and keeps a record; the
accuracy chart's free-wave case and the tests use the same functions.

Tank L = 0.4 m long, water h = 0.2 m deep (800 fluid particles at dx = 10 mm), open, laminar,
viscosity 1e-6 m^2/s, dt = 1 ms. For each spacing: the free standing wave (mode 1, a = 5 mm, the
default stretched start, and the lattice start for comparison) and the sway (A = 10 mm,
T = 2.2 T_1). Prints the measured and theoretical figures and writes a JSON record (time series
included). The tests (tests/test_linear_sloshing.py) run the same functions at dx = 10 mm.
"""

from __future__ import annotations

import math
import time

import numpy as np

G, RHO = 9.81, 1000.0
L_TANK, DEPTH = 0.4, 0.2  # [m]


# ----------------------------------------------------------------- theory (linear potential flow)
def natural_frequency(n: int, length: float = L_TANK, depth: float = DEPTH, g: float = G) -> float:
    """w_n [rad/s]: w_n^2 = g k_n tanh(k_n h), k_n = n pi / L."""
    k = n * math.pi / length
    return math.sqrt(g * k * math.tanh(k * depth))


def _odd_modes(length, depth, g, terms):
    for n in range(1, 2 * terms, 2):
        k = n * math.pi / length
        yield k, g * k * math.tanh(k * depth)


def wall_pressure_amplitude(z: float, s: float, amplitude: float, length: float = L_TANK, depth: float = DEPTH,
                            g: float = G, rho: float = RHO, terms: int = 200) -> float:
    """Steady dynamic pressure on the wall x = 0 at height z [m] above the bottom under x = A sin(s t)
    (method.md): p = -rho A s^2 [L/2 + sum_{n odd} 4/(L k_n^2) s^2/(w_n^2 - s^2) cosh(k_n z)/cosh(k_n h)]
    sin(s t). Returns rho A s^2 [...] [Pa], the coefficient of -sin(s t) (the wall x = L: of +sin);
    ``terms`` odd modes."""
    total = length / 2.0
    for k, w2 in _odd_modes(length, depth, g, terms):
        ratio = math.exp(k * (z - depth)) * (1.0 + math.exp(-2.0 * k * z)) / (1.0 + math.exp(-2.0 * k * depth))
        total += 4.0 / (length * k * k) * s * s / (w2 - s * s) * ratio  # ratio = cosh(k z) / cosh(k h)
    return rho * amplitude * s * s * total


def wall_elevation_amplitude(s: float, amplitude: float, length: float = L_TANK, depth: float = DEPTH,
                             g: float = G, terms: int = 200) -> float:
    """Steady wall elevation at x = 0 (method.md): eta = -(4 A s^2 / L) sum_{n odd} tanh(k_n h) /
    (k_n (w_n^2 - s^2)) sin(s t). Returns the coefficient of -sin(s t) [m]."""
    return 4.0 * amplitude * s * s / length * sum(
        math.tanh(k * depth) / (k * (w2 - s * s)) for k, w2 in _odd_modes(length, depth, g, terms))


def viscous_decay_rate(nu: float, length: float = L_TANK, depth: float = DEPTH, g: float = G) -> float:
    """Amplitude decay rate gamma [1/s] of the free mode-1 standing wave (a e^{-gamma t}) from viscosity:
    the laminar (Stokes) boundary layers on the bottom and the two end walls (no slip) plus the bulk,
    2 nu k^2. The layers dissipate rho/2 sqrt(nu w / 2) |U|^2 per unit area (U the potential flow's
    slip velocity on the wall); over the wave's energy rho g a^2 L / 4:
    gamma = sqrt(nu w/2) w^2 [L/2 + sinh(2kh)/(2k) - h] / (g L sinh^2(kh)) + 2 nu k^2.
    For the 0.4 m x 0.2 m tank and water: 5.3e-3 1/s, 0.4 % a period."""
    k = math.pi / length
    w = natural_frequency(1, length, depth, g)
    layers = math.sqrt(nu * w / 2.0) * w * w * (length / 2.0 + math.sinh(2 * k * depth) / (2 * k) - depth) / (
        g * length * math.sinh(k * depth) ** 2)
    return layers + 2.0 * nu * k * k


# ----------------------------------------------------------------- signal analysis
def fit_decay(t: np.ndarray, y: np.ndarray, w: float, span: float = 1.0) -> tuple[float, float]:
    """(gamma [1/s], a0): the damped cosine c + e^{-gamma t} (a cos(w t) + b sin(w t)) at the given w
    that fits y best, gamma within +- span (a grow is a negative gamma); a0 = hypot(a, b). A grid scan
    zoomed in three times."""
    def fit(gam):
        e = np.exp(-gam * t)
        m = np.stack([np.ones_like(t), e * np.cos(w * t), e * np.sin(w * t)], axis=1)
        coef, *_ = np.linalg.lstsq(m, y, rcond=None)
        return float(np.sum((m @ coef - y) ** 2)), coef

    gs = np.linspace(-span, span, 201)
    for _ in range(4):
        res = np.array([fit(g)[0] for g in gs])
        k = int(np.clip(np.argmin(res), 1, len(gs) - 2))
        gs = np.linspace(gs[k - 1], gs[k + 1], 41)
    k = int(np.argmin([fit(g)[0] for g in gs]))
    coef = fit(gs[k])[1]
    return float(gs[k]), float(math.hypot(coef[1], coef[2]))



def fit_sinusoids(t: np.ndarray, y: np.ndarray, freqs, trend: bool = False) -> tuple[np.ndarray, float]:
    """Least squares y ~ c [+ d (t - mean t)] + sum_k (a_k sin(w_k t) + b_k cos(w_k t)); returns
    ([c, (d,) a_1, b_1, ...], rms residual)."""
    cols = [np.ones_like(t)] + ([t - t.mean()] if trend else [])
    for w in freqs:
        cols += [np.sin(w * t), np.cos(w * t)]
    m = np.stack(cols, axis=1)
    coef, *_ = np.linalg.lstsq(m, y, rcond=None)
    return coef, float(np.sqrt(np.mean((m @ coef - y) ** 2)))


def fit_frequency(t: np.ndarray, y: np.ndarray, w_guess: float, fixed=(), trend: bool = False,
                  span: float = 0.2) -> float:
    """The frequency w [rad/s] within w_guess (1 +- span) whose cosine (free amplitude, phase and mean)
    fits y best; ``fixed``: frequencies fitted alongside as they are (a forcing), ``trend``: a linear
    drift too. A grid scan, zoomed in three times, then a parabola through the residual's minimum."""
    def residual(w):
        return fit_sinusoids(t, y, [*fixed, w], trend)[1]

    ws = np.linspace(w_guess * (1 - span), w_guess * (1 + span), 401)
    for _ in range(4):
        res = np.array([residual(w) for w in ws])
        k = int(np.clip(np.argmin(res), 1, len(ws) - 2))
        ws = np.linspace(ws[k - 1], ws[k + 1], 41)
    res = np.array([residual(w) for w in ws])
    k = int(np.clip(np.argmin(res), 1, len(ws) - 2))
    r0, r1, r2 = res[k - 1: k + 2]
    den = r0 - 2 * r1 + r2
    return float(ws[k] + (0.5 * (r0 - r2) / den if den > 0 else 0.0) * (ws[1] - ws[0]))


def zero_crossing_period(t: np.ndarray, y: np.ndarray, level: float) -> float:
    """Mean period [s] between the first and last crossings of ``level`` (up and down, linear
    interpolation between samples); NaN with fewer than three crossings."""
    d = y - level
    k = np.nonzero(np.sign(d[:-1]) * np.sign(d[1:]) < 0)[0]
    tc = t[k] - d[k] * (t[k + 1] - t[k]) / (d[k + 1] - d[k])
    if len(tc) < 3:
        return float("nan")
    return float(2.0 * (tc[-1] - tc[0]) / (len(tc) - 1))


# ----------------------------------------------------------------- cases and runs
def base_case(spacing: float, end: float, output_interval: float, dt_max: float = 1e-3) -> dict:
    """The tank of this check (open, 1.5 h high), water to h, as a case dict."""
    return {
        "name": "linear_sloshing",
        "time": {"end": end, "output_interval": output_interval, "dt_max": dt_max},
        "particles": {"spacing": spacing},
        "tank": {"length": L_TANK, "height": 1.5 * DEPTH},
        "fluid": [{"min": [0.0, 0.0], "max": [L_TANK, DEPTH]}],
        "output": {"snapshots": False},
    }


def _record(sim, t_out, names) -> tuple[dict, str]:
    """Probe columns at the times t_out, up to the end or a guard stop (then its diagnosis)."""
    from warpsph.simulation import Unstable

    rows, stop = [], ""
    try:
        for t in t_out:
            sim.advance(float(t))
            v = sim.probe_values()
            rows.append([v[k] for k in names])
    except Unstable as err:
        stop = str(err)
    a = np.array(rows).reshape(len(rows), len(names))
    return {"t": np.asarray(t_out[: len(rows)], dtype=float), **{k: a[:, i] for i, k in enumerate(names)}}, stop


def free_wave(spacing: float = 0.01, amplitude: float = 0.005, periods: float = 2.2, seeding: str = "stretched",
              device: str = "cpu", dt_max: float = 1e-3) -> dict:
    """A mode-1 standing wave released from rest ([initial_surface]); a wave gauge 3 spacings from
    the left wall (outside the wall's kernel support), sampled every 10 ms for ``periods`` T_1.

    period_fit: the cosine c + a cos(w t) + b sin(w t) fitted with w free; period_zero_crossings:
    between the first and last crossings of the fitted mean c."""
    from warpsph.config import case_from_dict
    from warpsph.simulation import Simulation

    w1 = natural_frequency(1)
    end, out = periods * 2 * math.pi / w1, 0.01
    d = base_case(spacing, end, out, dt_max)
    d["initial_surface"] = {"mode": 1, "amplitude": amplitude, "seeding": seeding}
    d["probes"] = [{"name": "eta", "kind": "wave_gauge", "x": 3 * spacing}]
    sim = Simulation(case_from_dict(d), device)
    t0 = time.perf_counter()
    rec, stop = _record(sim, np.arange(out, end + 1e-9, out), ["eta"])
    r = {"spacing": spacing, "amplitude": amplitude, "seeding": seeding, "gauge_x": 3 * spacing,
         "fluid": sim.model.n_fluid, "steps": sim.state.step, "wall_s": time.perf_counter() - t0,
         "stopped": stop, "period_theory": 2 * math.pi / w1,
         # the same formula with the tank dx longer (the walls' particles half a spacing behind each face)
         "period_theory_length_plus_dx": 2 * math.pi / natural_frequency(1, L_TANK + spacing),
         "t": rec["t"].tolist(), "eta": rec["eta"].tolist()}
    t, eta = rec["t"], rec["eta"]
    if stop or len(t) < 20:
        return r
    w = fit_frequency(t, eta, w1)
    c, res = fit_sinusoids(t, eta, [w])
    gamma, _ = fit_decay(t, eta, w)
    period = 2 * math.pi / w
    r.update(period_fit=period, fitted_amplitude=float(math.hypot(c[1], c[2])), fit_rms=res,
             period_zero_crossings=zero_crossing_period(t, eta, c[0]),
             # the amplitude's loss a period: measured (a damped cosine at w) and from viscosity alone
             decay_per_period=1.0 - math.exp(-gamma * period),
             decay_per_period_viscous=1.0 - math.exp(-viscous_decay_rate(sim.case.fluid_properties.viscosity) * period))
    return r


def sway(spacing: float = 0.01, amplitude: float = 0.01, period_ratio: float = 2.2, ramp_periods: float = 1.0,
         window_periods: float = 2.0, z: float = 0.5 * DEPTH, device: str = "cpu", dt_max: float = 1e-3) -> dict:
    """Sway x = r(t) A sin(s t), T = period_ratio T_1, r a C2 ramp over ramp_periods forcing periods;
    pressure probes on both walls at height z and a wave gauge at mid-tank (a node of the odd
    modes: the mean level), sampled 40 times a forcing period.

    The amplitude is a least-squares fit over window_periods after the ramp of
    c + d t + a sin(s t) + b cos(s t) + e sin(w t) + f cos(w t): the free mode 1 that the start
    leaves (w fitted to the record near w_1) and a slow drift of the mean pressure are fitted with
    it ("amplitude"); the plain fit c + a sin + b cos ("amplitude_plain") and the one with the drift
    but no free mode ("amplitude_trend") are reported beside it."""
    from warpsph.config import case_from_dict
    from warpsph.simulation import Simulation

    w1 = natural_frequency(1)
    period = period_ratio * 2 * math.pi / w1
    s = 2 * math.pi / period
    ramp = ramp_periods * period
    end, out = ramp + window_periods * period, period / 40
    d = base_case(spacing, end, out, dt_max)
    d["motion"] = {"kind": "sine", "amplitude": amplitude, "period": period, "ramp": ramp}
    d["probes"] = [{"name": "p_left", "kind": "pressure", "position": [0.0, z]},
                   {"name": "p_right", "kind": "pressure", "position": [L_TANK, z]},
                   {"name": "eta_mid", "kind": "wave_gauge", "x": L_TANK / 2}]
    sim = Simulation(case_from_dict(d), device)
    t0 = time.perf_counter()
    rec, stop = _record(sim, np.arange(out, end + 1e-9, out), ["p_left", "p_right", "eta_mid"])
    theory = wall_pressure_amplitude(z, s, amplitude)
    t = rec["t"]
    result = {"spacing": spacing, "amplitude": amplitude, "period": period, "s": s, "ramp": ramp, "z": z,
              "fluid": sim.model.n_fluid, "steps": sim.state.step, "wall_s": time.perf_counter() - t0,
              "stopped": stop, "theory_amplitude": theory,
              "theory_wall_elevation": wall_elevation_amplitude(s, amplitude), "t": t.tolist(),
              "eta_mid": rec["eta_mid"].tolist(), "p_left_series": rec["p_left"].tolist(),
              "p_right_series": rec["p_right"].tolist()}
    # after a guard stop: the whole forcing periods before it (a shorter window), if there is one
    n_win = window_periods if not stop else math.floor((t[-1] - ramp) / period - 0.25) if len(t) else 0
    win = (t >= ramp - 1e-9) & (t <= ramp + n_win * period + 1e-9)
    result["window_periods_fitted"] = n_win
    if n_win < 1:
        return result
    tw = t[win]
    result["eta_mid_drift"] = float(fit_sinusoids(tw, rec["eta_mid"][win], [], trend=True)[0][1])  # [m/s]
    for name, sign in (("p_left", -1.0), ("p_right", 1.0)):
        y = rec[name][win]
        w_free = fit_frequency(tw, y, w1, fixed=[s], trend=True)
        c, res = fit_sinusoids(tw, y, [s, w_free], trend=True)
        c0, _ = fit_sinusoids(tw, y, [s])
        c1, _ = fit_sinusoids(tw, y, [s], trend=True)
        result[name] = {
            "amplitude": float(math.hypot(c[2], c[3])),
            "sin_coefficient": float(c[2]),
            "theory_sin_coefficient": sign * theory,  # left wall -theory sin(s t), right wall +theory sin(s t)
            "cos_coefficient": float(c[3]),
            "free_mode_amplitude": float(math.hypot(c[4], c[5])),
            "free_mode_period": 2 * math.pi / w_free,
            "drift": float(c[1]),  # [Pa/s]
            "fit_rms": res,
            "amplitude_plain": float(math.hypot(c0[1], c0[2])),
            "amplitude_trend": float(math.hypot(c1[2], c1[3])),
        }
    return result
