"""Why the dam-break front runs ahead of Koshizuka & Oka: the runs and analyses behind
docs/dam_break_front_causes.md and the "why the front is ahead" section of docs/dam_break.md.

    python -m benchmarks.dam_front_causes run OUT.npz [--set KEY=VALUE ...] [--case PATH] [--T-end 3.05]
    python -m benchmarks.dam_front_causes analyse RUN.npz [RUN2.npz ...]   # four front definitions
    python -m benchmarks.dam_front_causes speed RUN.npz [...]              # front and tip speed
    python -m benchmarks.dam_front_causes delay RUN.npz [...]              # the best pure time delay
    python -m benchmarks.dam_front_causes plot RUN.npz OUT.png             # the tip at four times

``run`` keeps the fluid's positions and velocities at every 5 ms output of ``cases/dam_break.toml``
(with overrides) so that several front definitions can be read afterwards. The definitions (x of
particle centres, tank frame):
  probe   max x over the fluid + dx/2 (warpsph's front probe)
  body    max x + dx/2 over the largest connected cluster (pairs nearer than 1.5 dx)
  bottom  max x + dx/2 over particles of that cluster in the first two rows (y < 2 dx)
  kernel  largest x at y = dx/2 where the fluid kernel sum, with the fluid mirrored in the bottom
          (1 in the bulk, 1/2 at an edge), crosses 1/2 going downstream
K&O's points: data/koshizuka-oka-1996-front.csv. ``analyse`` needs scipy (not a dependency of
warpsph: ``pip install scipy``); ``plot`` needs matplotlib.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
A, G = 0.146, 9.81  # [m] the column's width, [m/s^2]
T_REP = [0.769, 1.537, 2.323, 2.719]  # the times of the tip plots [-]
KO = np.loadtxt(os.path.join(ROOT, "data", "koshizuka-oka-1996-front.csv"), delimiter=",", skiprows=2)


def _scipy():
    try:
        import scipy.sparse as sp
        from scipy.sparse.csgraph import connected_components
        from scipy.spatial import cKDTree
    except ImportError:
        raise SystemExit("dam_front_causes analyse: needs scipy (pip install scipy)") from None
    return cKDTree, sp, connected_components


def run(args):
    """Run the case on the CPU, keeping the fluid at every 5 ms output (npz)."""
    import warp as wp
    wp.config.log_level = wp.LOG_ERROR
    wp.config.quiet = True
    from warpsph.config import load_case
    from warpsph.simulation import Simulation, Unstable

    case = load_case(args.case, ["output.snapshots=false", *args.set])
    sim = Simulation(case, "cpu")
    nf = sim.model.n_fluid
    t_end = args.T_end / np.sqrt(2 * G / A)
    ts, xs, vs, fronts = [], [], [], []
    status = "completed"
    t0 = time.time()
    try:
        for t in np.arange(0.0, t_end + 1e-9, 0.005):
            sim.advance(float(t))
            d = sim.particles()
            ts.append(sim.state.t)
            xs.append(d["x"][:nf].astype(np.float32))
            vs.append(d["v"][:nf].astype(np.float32))
            fronts.append(sim.probe_values()["front"])
    except Unstable as err:
        status = f"unstable: {err}"
    np.savez_compressed(args.out, t=np.array(ts), x=np.array(xs), v=np.array(vs), front=np.array(fronts),
                        dx=sim.model.dx, h=sim.model.h, sets=np.array(args.set), status=status,
                        steps=sim.state.step, wall_s=time.time() - t0)
    print(f"{args.out}: {status}, {sim.state.step} steps, {time.time() - t0:.0f} s, {nf} fluid")


def wendland(r, h):
    q = np.clip(r / h, 0, 1)
    return 7 / (np.pi * h * h) * (1 - q) ** 4 * (4 * q + 1)


def fronts(x, dx, h):
    """The four front definitions [m] of one frame x (fluid centres, shape (n, 2)) and the count of
    particles ahead of the kernel front."""
    cKDTree, sp, connected_components = _scipy()
    out = {"probe": x[:, 0].max() + 0.5 * dx}
    tree = cKDTree(x)
    pairs = tree.query_pairs(1.5 * dx, output_type="ndarray")
    n = len(x)
    g = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, lab = connected_components(g, directed=False)
    big = lab == np.bincount(lab).argmax()
    out["body"] = x[big, 0].max() + 0.5 * dx
    low = big & (x[:, 1] < 2 * dx)
    out["bottom"] = x[low, 0].max() + 0.5 * dx if low.any() else np.nan
    xm = np.concatenate([x, x * [1, -1]])
    xs = np.arange(0, 0.6, dx / 4)
    q = np.stack([xs, np.full_like(xs, 0.5 * dx)], axis=1)
    t2 = cKDTree(xm)
    s = np.zeros(len(xs))
    for k, nb in enumerate(t2.query_ball_point(q, h)):
        if nb:
            s[k] = (dx * dx * wendland(np.linalg.norm(xm[nb] - q[k], axis=1), h)).sum()
    wet = np.nonzero(s >= 0.5)[0]
    if len(wet):
        # first dry point after the contiguous wet run from the column
        k = wet[0]
        while k + 1 < len(s) and s[k + 1] >= 0.5:
            k += 1
        f = xs[k] + (s[k] - 0.5) / (s[k] - s[k + 1]) * dx / 4 if k + 1 < len(s) else xs[k]
        out["kernel"] = f
    else:
        out["kernel"] = np.nan
    out["n_ahead"] = int((x[:, 0] + 0.5 * dx > out["kernel"]).sum())
    return out


def analyse(path):
    """Print each definition's error against K&O at their times; returns {T: errors}."""
    d = np.load(path)
    dx, h = float(d["dx"]), float(d["h"])
    T = d["t"] * np.sqrt(2 * G / A)
    rows = [fronts(x, dx, h) for x in d["x"]]
    keys = ["probe", "body", "bottom", "kernel"]
    Z = {k: np.array([r[k] for r in rows]) / A for k in keys}
    nah = np.array([r["n_ahead"] for r in rows])
    sel = (KO[:, 0] >= 0.7) & (KO[:, 0] <= 3.0)
    print(f"{os.path.basename(path)}  dx = a/{A / dx:.0f}  sets={list(d['sets'])}  {d['status']}")
    print("  T     K&O  " + " ".join(f"{k:>8s}" for k in keys) + "  n_ahead_of_kernel")
    res = {}
    for Tr, Zr in KO[sel]:
        errs = [np.interp(Tr, T, Z[k]) / Zr - 1 for k in keys]
        res[round(Tr, 2)] = errs
        print(f"  {Tr:4.2f}  {Zr:4.2f} " + " ".join(f"{100 * e:+7.1f}%" for e in errs)
              + f"  {int(np.interp(Tr, T, nah))}")
    return res


def _front(path):
    d = np.load(path)
    return d, d["t"] * np.sqrt(2 * G / A), d["front"] / A


def speed(path):
    """The front's speed dZ/dT over T 1.5-2.75 and the tip fluid's speed at T = 2.32 [a sqrt(2 g / a)]."""
    d, T, Z = _front(path)
    s = (T >= 1.5) & (T <= 2.75)
    if s.sum() < 2:
        print(f"{os.path.basename(path)}: the run ends at T = {T[-1]:.2f}; speed needs T 1.5-2.75")
        return
    k = np.polyfit(T[s], Z[s], 1)[0]
    i = np.argmin(abs(T - 2.32))
    x, v = d["x"][i], d["v"][i]
    o = np.argsort(x[:, 0])[-20:]  # the 20 most advanced particles
    print(f"{os.path.basename(path):16s} dZ/dT over T 1.5-2.75 = {k:.2f}; tip u at T=2.32: "
          f"{v[o, 0].mean() / np.sqrt(2 * G * A):.2f} (units a*sqrt(2g/a))")


def delay(path):
    """The pure time delay dT of our front that best matches K&O over T in [0.8, 3] (max |error|)."""
    _, T, Z = _front(path)
    s = (KO[:, 0] >= 0.8) & (KO[:, 0] <= 3.0)
    Tk, Zk = KO[s, 0], KO[s, 1]
    best = None
    for dT in np.arange(0, 0.6, 0.005):
        Ts = np.concatenate([[0, dT], T[1:] + dT])
        Zs = np.concatenate([[Z[0], Z[0]], Z[1:]])
        e = np.interp(Tk, Ts, Zs) / Zk - 1
        if best is None or np.abs(e).max() < best[0]:
            best = (np.abs(e).max(), dT, e)
    print(f"{os.path.basename(path):16s} best delay dT={best[1]:.3f} (t={best[1] / np.sqrt(2 * G / A) * 1e3:.0f} ms): "
          f"max|err|={100 * best[0]:.1f}%  errs " + " ".join(f"{100 * x:+.1f}" for x in best[2]))


def plot(path, out):
    """The tip at T = 0.77, 1.54, 2.32, 2.72, coloured by speed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d, T, _ = _front(path)
    fig, axs = plt.subplots(4, 1, figsize=(10, 9))
    for ax, Tr in zip(axs, T_REP):
        k = np.argmin(abs(T - Tr))
        x, v = d["x"][k], d["v"][k]
        ax.scatter(x[:, 0] / A, x[:, 1] / A, s=2, c=np.hypot(*v.T), cmap="viridis")
        f = x[:, 0].max() / A
        ax.set_xlim(f - 1.2, f + 0.1)
        ax.set_ylim(0, 0.5)
        ax.set_aspect("equal")
        ax.set_title(f"T={T[k]:.2f}")
    fig.tight_layout()
    fig.savefig(out, dpi=90)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    r = sub.add_parser("run")
    r.add_argument("out")
    r.add_argument("--case", default=os.path.join(ROOT, "cases", "dam_break.toml"))
    r.add_argument("--set", action="append", default=[])
    r.add_argument("--T-end", type=float, default=3.05)
    for name in ("analyse", "speed", "delay"):
        sub.add_parser(name).add_argument("runs", nargs="+")
    p = sub.add_parser("plot")
    p.add_argument("run")
    p.add_argument("out")
    args = ap.parse_args(argv)
    if args.what == "run":
        run(args)
    elif args.what == "plot":
        plot(args.run, args.out)
    else:
        for path in args.runs:
            {"analyse": analyse, "speed": speed, "delay": delay}[args.what](path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
