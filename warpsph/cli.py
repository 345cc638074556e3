"""Command line: ``warpsph run CASE.toml [--device cpu|cuda] [--out DIR] [--set KEY=VALUE ...] [--quiet]
[--checkpoint-interval S] [--view [--host H] [--port P]]``, ``warpsph run --resume DIR``,
``warpsph check CASE.toml`` and ``warpsph view RUN_DIR [--host H] [--port P]`` (play a run back).
Tools built on the core add their own commands through the ``warpsph.commands`` entry points (the
studies package: ``warpsph study``, ``warpsph chart``): each names a function that adds its sub-parser
and sets ``handler`` (args -> exit code) on it.

Exit codes: 0 success, 2 bad input (one line on stderr, no traceback), 3 the run became unstable
(diagnosis on stderr and in summary.json; outputs so far are kept), 130 interrupted.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile

from .config import CaseError, load_case

EXIT_OK, EXIT_BAD_INPUT, EXIT_UNSTABLE = 0, 2, 3


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's usage errors are bad input too
        print(f"warpsph: {message}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="warpsph", description="ISPH liquid sloshing on NVIDIA Warp")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser("run", help="run a case")
    run.add_argument("case", nargs="?", help="case file (TOML); not with --resume")
    run.add_argument("--resume", metavar="DIR", default=None,
                     help="continue the run in DIR from its checkpoint.npz (its case.resolved.toml is the case)")
    run.add_argument("--checkpoint-interval", type=float, default=0.0, metavar="SECONDS",
                     help="write DIR/checkpoint.npz every this much simulated time [s] (0: only on Ctrl-C)")
    run.add_argument("--device", choices=["cpu", "cuda"], default=None, help="default: cuda if present")
    run.add_argument("--out", default=None, help="output directory (default: runs/<case name>)")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                     help="override a case value by its dotted key, e.g. particles.spacing=0.01")
    run.add_argument("--quiet", action="store_true", help="no progress lines")
    _view_args(run, "--view", "watch the run live in a browser (needs the viewer extra)")
    chk = sub.add_parser("check", help="validate a case and print its particle counts and time-step limits")
    chk.add_argument("case")
    chk.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides")
    view = sub.add_parser("view", help="play a finished run back in a browser, from its snapshots and probes")
    view.add_argument("run_dir", metavar="RUN_DIR")
    _view_args(view)
    for register in _plugins():  # the tools built on the core (warpsph_studies: study, chart) add theirs
        register(sub)
    return p


def _plugins():
    """The ``register(subparsers)`` functions of the installed ``warpsph.commands`` entry points."""
    from importlib.metadata import entry_points

    found = []
    for ep in sorted(entry_points(group="warpsph.commands"), key=lambda e: e.name):
        try:
            found.append(ep.load())
        except Exception as err:  # noqa: BLE001 - a broken tool must not take `warpsph run` down with it
            print(f"warpsph: the commands of {ep.value} are left out ({type(err).__name__}: {err})", file=sys.stderr)
    return found


def _view_args(p, flag=None, help_text=None):
    if flag:
        p.add_argument(flag, action="store_true", help=help_text)
    p.add_argument("--host", default="127.0.0.1", help="address the viewer listens on (default 127.0.0.1: this "
                   "machine only; 0.0.0.0 exposes it to the network)")
    p.add_argument("--port", type=_port, default=8080, help="viewer port (default 8080; the next free one if taken)")


def _port(text: str) -> int:
    if not text.isdigit() or not 0 <= int(text) <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r}: a port number 0..65535")
    return int(text)


def _viewer(module: str):
    """Import a viewer module, or a one-line error naming the extra to install."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as err:
        raise CaseError(f"the viewer needs the viewer extra ({err}): python3 -m pip install -e \".[viewer]\"")


NO_DRIVER = "Could not find or load the NVIDIA CUDA driver"


def _init_warp(wp) -> None:
    """wp.init() without Warp's native "no CUDA driver" line: on a machine without the driver the
    user has only the CPU, and the line says nothing to them. Anything else Warp prints on the
    way stays (the native library writes to file descriptor 2, so it is caught there)."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            kept = [line for line in tmp.read().decode(errors="replace").splitlines() if NO_DRIVER not in line]
    if kept:
        print("\n".join(kept), file=sys.stderr)


def _device(name):
    import warp as wp

    wp.config.log_level = wp.LOG_ERROR  # no greeting or module-load lines in our output
    _init_warp(wp)
    if name == "cuda" and not wp.is_cuda_available():
        raise CaseError("--device = cuda: no CUDA device is available here")
    return name


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "check":
            return _check(load_case(args.case, args.overrides), args.case)
        if getattr(args, "handler", None) is not None:
            return args.handler(args)
        if args.command == "view":
            return _viewer("viewer.playback").serve(args.run_dir, host=args.host, port=args.port)
        if args.resume:
            if args.case:
                raise CaseError(f"--resume {args.resume}: give no case file (the run's own is used)")
            path = os.path.join(args.resume, "case.resolved.toml")
            if not os.path.exists(os.path.join(args.resume, "checkpoint.npz")):
                raise CaseError(f"--resume {args.resume}: no checkpoint.npz there")
            case, out = load_case(path, args.overrides), args.resume
        elif args.case:
            case = load_case(args.case, args.overrides)
            name = case.name or os.path.splitext(os.path.basename(args.case))[0]
            out = args.out or os.path.join("runs", name)
        else:
            raise CaseError("run: give a case file, or --resume DIR")
        if args.checkpoint_interval < 0:
            raise CaseError(f"--checkpoint-interval = {args.checkpoint_interval}: must be >= 0")
        live = _viewer("viewer.live") if args.view else None
        device = _device(args.device)
        from .runner import Run

        hook = live.LiveViewer(case, host=args.host, port=args.port, quiet=args.quiet) if live else None
        run = Run(case, out, device=device, quiet=args.quiet, source=args.case or path,
                  checkpoint_interval=args.checkpoint_interval, resume=bool(args.resume), hook=hook)
        return hook.serve(run) if hook else run.execute()
    except CaseError as err:
        print(f"warpsph: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT


def _check(case, path) -> int:
    """Validate without running: particle counts, time-step limits at rest, device memory."""
    _device("cpu")
    from .simulation import Simulation

    sim = Simulation(case, "cpu")
    m = sim.model
    limits = sim.time_step_limits(0.0)
    limits.pop("cfl", None)
    mem = sim.device_bytes()
    print(f"{path}: valid")
    print(f"particles: {m.n_fluid} fluid, {m.n_wall} wall, {m.n_dummy} dummy ({m.dummy_rows} dummy rows)")
    print("time-step limits at rest: " + ", ".join(f"{k} {v:.3g} s" for k, v in limits.items())
          + f"; and cfl {case.time.cfl:g} x dx / max speed while running")
    so = sim.solver
    pre = f", preconditioner {so.preconditioner}" if case.solver.pressure == "cg" else ""
    if getattr(so.pressure, "multigrid", None) is not None:
        pre += f" ({so.pressure.multigrid.levels} grid levels, {' '.join(f'{a}x{b}' for a, b in so.pressure.multigrid.shapes)})"
    print(f"pressure: {case.solver.pressure}{pre}; hash grid {so.grid_dims[0]} x {so.grid_dims[1]} cells")
    print(f"device memory: {mem / 2**20:.1f} MiB in arrays ({mem / m.n:.0f} bytes a particle), plus the hash grid")
    print(_outputs_line(case, m))
    return EXIT_OK


VTU_BYTES_A_PARTICLE = 68  # a fluid snapshot's size over its particles (x, v, p, flags; binary)


def _outputs_line(case, m) -> str:
    """What a run of the case writes: probe rows, snapshots and their size (an estimate)."""
    from .config import effective_snapshot_interval

    rows = math.ceil(case.time.end / case.time.output_interval - 1e-9) + 1
    text = f"outputs: {rows} probe rows"
    if case.output.snapshots:
        n = math.floor(case.time.end / effective_snapshot_interval(case) + 1e-9) + 1
        each = VTU_BYTES_A_PARTICLE * m.n_fluid
        walls = VTU_BYTES_A_PARTICLE * (m.n_wall + m.n_dummy) if case.output.walls else 0
        text += (f"; {n} snapshots every {effective_snapshot_interval(case):.4g} s, about "
                 f"{_size(n * each + walls)} in all ({_size(each)} each)")
    return text


def _size(b: float) -> str:
    return f"{b / 2**20:.1f} MB" if b >= 2**20 else f"{b / 2**10:.0f} kB"
