"""The viewer: colours on the device, snapshot playback reading, the Run hook (pause, step, restart), and
an end-to-end run in a real headless Chromium (skipped without one, unless WARPSPH_REQUIRE_BROWSER=1)."""

import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from conftest import ROOT, make_case

viser = pytest.importorskip("viser")

from viewer import colormap as cm  # noqa: E402
from viewer.browser import wait_until  # noqa: E402

ARTIFACTS = os.path.join(ROOT, "test-artifacts")


# -- colours ------------------------------------------------------------------------------------
def _colors_on_device(wp, field, x, v, p, kind, row_type, value_range):
    from warpsph.kernels import colors as kc
    from warpsph.kernels.common import particles_struct

    n = len(kind)
    arr = lambda a, dt: wp.array(np.asarray(a), dtype=dt, device="cpu")  # noqa: E731
    points = wp.zeros((n, 3), dtype=wp.float32, device="cpu")
    rgb = wp.zeros((n, 3), dtype=wp.uint8, device="cpu")
    pa = particles_struct(arr(x, wp.vec2), arr(v, wp.vec2), arr(p, float), arr(kind, wp.int32), arr(row_type, wp.int32))
    wp.launch(kc.particle_colors, dim=n,
              inputs=[pa, arr(cm.LUT, wp.uint8), arr(cm.PALETTE, wp.uint8), field, arr(value_range, float)],
              outputs=[points, rgb], device="cpu")
    return points.numpy(), rgb.numpy()


def test_colour_map_ends_are_viridis():
    assert cm.LUT.shape == (256, 3) and cm.LUT.dtype == np.uint8
    assert tuple(cm.LUT[0]) == (0x44, 0x01, 0x54) and tuple(cm.LUT[255]) == (0xFD, 0xE7, 0x25)
    assert tuple(cm.LUT[128]) == (0x21, 0x91, 0x8C)  # the middle stop (#21918c)


def test_kernel_maps_known_values_to_known_colours(wp):
    # pressure over (1000, 3000) Pa: the low end, the high end, the middle, clamped below and above, NaN;
    # then a wall and a dummy particle
    p = [1000.0, 3000.0, 2000.0, -50.0, 9000.0, float("nan"), 2000.0, 2000.0]
    kind = [0, 0, 0, 0, 0, 0, 1, 2]
    n = len(p)
    x = np.arange(2 * n, dtype=np.float32).reshape(n, 2)
    v = np.zeros((n, 2))
    v[2] = (3.0, 4.0)  # speed 5 m/s
    row_type = [0, 1, 0, 0, 1, 0, 0, 0]
    pts, rgb = _colors_on_device(wp, cm.PRESSURE, x, v, p, kind, row_type, [1000.0, 3000.0])
    np.testing.assert_array_equal(pts[:, :2], x)
    np.testing.assert_array_equal(pts[:, 2], 0.0)
    expect = [cm.LUT[0], cm.LUT[255], cm.LUT[128], cm.LUT[0], cm.LUT[255], cm.PALETTE[cm.NONFINITE],
              cm.PALETTE[cm.WALL], cm.PALETTE[cm.DUMMY]]
    np.testing.assert_array_equal(rgb, np.array(expect))
    # speed over (0, 10) m/s: 5 m/s is the middle, 0 the low end
    _, rgb = _colors_on_device(wp, cm.SPEED, x, v, p, kind, row_type, [0.0, 10.0])
    np.testing.assert_array_equal(rgb[2], cm.LUT[128])
    np.testing.assert_array_equal(rgb[0], cm.LUT[0])
    # a range of zero width: the middle colour
    _, rgb = _colors_on_device(wp, cm.PRESSURE, x, v, p, kind, row_type, [5.0, 5.0])
    np.testing.assert_array_equal(rgb[0], cm.LUT[128])
    # categories
    _, rgb = _colors_on_device(wp, cm.FREE_SURFACE, x, v, p, kind, row_type, [0.0, 0.0])
    np.testing.assert_array_equal(rgb[:2], [cm.PALETTE[cm.INTERIOR], cm.PALETTE[cm.SURFACE]])
    np.testing.assert_array_equal(rgb[6], cm.PALETTE[cm.WALL])
    _, rgb = _colors_on_device(wp, cm.KIND, x, v, p, kind, row_type, [0.0, 0.0])
    np.testing.assert_array_equal(rgb, [cm.PALETTE[cm.FLUID]] * 6 + [cm.PALETTE[cm.WALL], cm.PALETTE[cm.DUMMY]])


def test_device_colours_match_the_host_reference(wp):
    """The live frame (device) and playback (host) colour a real state alike, auto range included."""
    from viewer.frames import FrameRenderer
    from warpsph.simulation import Simulation

    sim = Simulation(make_case(motion={"kind": "sine", "amplitude": 0.02, "period": 0.8}), "cpu")
    sim.advance(0.05)
    d = sim.particles()
    speed = np.sqrt(d["v"][:, 0] ** 2 + d["v"][:, 1] ** 2).astype(np.float32)
    fluid = d["kind"] == 0
    renderer = FrameRenderer(sim)
    for field in (cm.PRESSURE, cm.SPEED, cm.FREE_SURFACE, cm.KIND):
        frame = renderer.render(field)
        lo = hi = 0.0
        if field in cm.SCALAR_FIELDS:
            lo, hi = cm.auto_range((d["p"] if field == cm.PRESSURE else speed)[fluid])
            assert (frame.lo, frame.hi) == pytest.approx((lo, hi), rel=1e-6)
            assert hi > lo
        host = cm.colors_host(field, d["p"], speed, d["kind"], d["free_surface"], lo, hi)
        # speed: |v| rounded differently on host and device may move a colour by one row
        diff = np.abs(host.astype(int) - frame.colors.astype(int)).max()
        assert diff <= (3 if field == cm.SPEED else 0), (field, diff)
        np.testing.assert_array_equal(frame.points[:, :2], d["x"])
    fixed = renderer.render(cm.PRESSURE, (0.0, 100.0))
    assert (fixed.lo, fixed.hi) == (0.0, 100.0)
    assert np.sum(np.all(fixed.colors[fluid] == cm.LUT[255], axis=1)) > 0.5 * fluid.sum()  # most above 100 Pa


# -- playback reading ---------------------------------------------------------------------------
def test_snapshots_round_trip_through_the_playback_reader(tmp_path, wp):
    from viewer.playback import RunRecord, frame_colors, load_particles
    from warpsph.runner import Run

    case = make_case(time={"end": 0.04, "output_interval": 0.02}, output={"snapshots": True, "walls": True})
    run = Run(case, str(tmp_path), device="cpu", quiet=True)
    assert run.execute() == 0
    final = run.sim.particles()
    rec = RunRecord(str(tmp_path))
    assert [s.t for s in rec.snapshots] == pytest.approx([0.0, 0.02, 0.04])
    assert set(rec.snapshots[-1].files) == {"fluid", "walls"}
    d = load_particles(rec.snapshots[-1])
    nf = run.sim.model.n_fluid
    assert rec.n == run.sim.model.n == d["x"].shape[0]
    np.testing.assert_array_equal(d["x"][:, :2], final["x"])
    np.testing.assert_array_equal(d["v"][:, :2], final["v"])
    np.testing.assert_array_equal(d["p"], final["p"])
    np.testing.assert_array_equal(d["kind"], final["kind"])
    np.testing.assert_array_equal(d["free_surface"][:nf], final["free_surface"][:nf])
    assert rec.probe_names == [] and rec.probes["t"].size == 3
    colors, lo, hi = frame_colors(d, cm.PRESSURE)
    assert lo == pytest.approx(final["p"][:nf].min()) and hi == pytest.approx(final["p"][:nf].max())
    assert colors.shape == (run.sim.model.n, 3)


def test_view_of_a_directory_without_snapshots_is_a_one_line_error(tmp_path):
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-m", "warpsph", "view", str(tmp_path / "nowhere")],
                       capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "no such directory" in r.stderr


# -- the Run hook: pause, single step, restart (no browser) --------------------------------------
def test_pause_step_resume_restart_through_the_hook(tmp_path, wp):
    from viewer.live import LiveViewer
    from warpsph.runner import Run

    case = make_case(time={"end": 30.0, "output_interval": 0.01})
    viewer = LiveViewer(case, port=0, quiet=True)
    run = Run(case, str(tmp_path), device="cpu", quiet=True, hook=viewer)
    result = {}
    th = threading.Thread(target=lambda: result.setdefault("code", viewer.serve(run)), daemon=True)
    th.start()
    try:
        assert _wait(lambda: viewer.sim is not None and viewer.sim.state.step > 20, 120)
        viewer._control("pause")
        time.sleep(0.5)
        sim = viewer.sim
        held = sim.state.step
        time.sleep(1.0)
        assert sim.state.step == held, "paused, yet the simulation stepped"
        t0 = sim.state.t
        viewer._control("step")
        assert _wait(lambda: sim.state.step == held + 1, 10)
        time.sleep(0.5)
        assert sim.state.step == held + 1, "Step must advance exactly one time step"
        assert sim.state.t == pytest.approx(t0 + sim.dt)
        viewer._control("resume")
        assert _wait(lambda: sim.state.step > held + 10, 30)
        viewer._control("restart")
        assert _wait(lambda: viewer.sim is not sim, 60)
        assert _wait(lambda: viewer.sim.state.step > 0, 60)
        assert viewer.sim.state.t < sim.state.t
    finally:
        run._stop_requested = True  # as Ctrl-C does
        th.join(60)
        viewer.close()
    assert result.get("code") == 130


def test_tabs_that_read_stall_or_leave_do_not_hold_the_run(tmp_path, wp):
    """Two clients that read get frames; one that never reads and one that leaves change nothing: the
    simulation keeps stepping (websocket clients, as the benchmark's; the browser test is below)."""
    import msgspec
    import zstandard
    from websockets.sync.client import connect

    from viewer.live import LiveViewer
    from warpsph.runner import Run

    case = make_case(time={"end": 30.0, "output_interval": 0.01})
    viewer = LiveViewer(case, port=0, quiet=True, fps=30)
    run = Run(case, str(tmp_path), device="cpu", quiet=True, hook=viewer)
    ws_url, proto = viewer.url.replace("http://", "ws://"), [f"viser-v{viser.__version__}"]
    frames = [0, 0]

    def reader(k):
        dz = zstandard.ZstdDecompressor()
        with connect(ws_url, subprotocols=proto, max_size=None) as ws:
            while not run.stop_requested:
                try:
                    raw = ws.recv(timeout=0.2)
                except TimeoutError:
                    continue
                except Exception:  # noqa: BLE001 - the server went away
                    return
                n_inner, n_comp = int.from_bytes(raw[:8], "little"), int.from_bytes(raw[8:16], "little")
                inner = msgspec.msgpack.decode(dz.decompress(raw[16:16 + n_comp], max_output_size=n_inner))
                frames[k] += sum(m.get("name") == "/particles" and "points" in m.get("updates", ())
                                 for m in inner["messages"])

    readers = [threading.Thread(target=reader, args=(k,), daemon=True) for k in (0, 1)]
    stalled = connect(ws_url, subprotocols=proto, max_size=None, close_timeout=0.5)  # connected, never reads
    with connect(ws_url, subprotocols=proto):  # a tab that comes and goes
        pass
    for r in readers:
        r.start()
    th = threading.Thread(target=viewer.serve, args=(run,), daemon=True)
    th.start()
    try:
        assert _wait(lambda: viewer.sim is not None and viewer.sim.state.step > 0, 120)
        step0 = viewer.sim.state.step
        assert _wait(lambda: min(frames) >= 20, 60), frames
        assert viewer.sim.state.step > step0 + 20
    finally:
        stalled.close()
        run._stop_requested = True
        th.join(60)
        viewer.close()
        for r in readers:
            r.join(10)


def test_view_without_viser_is_a_one_line_error(tmp_path, monkeypatch, capsys):
    from warpsph import cli

    monkeypatch.setitem(sys.modules, "viser", None)  # as if not installed: `import viser` fails
    for mod in ("viewer.scene", "viewer.live", "viewer.playback"):  # imported afresh, and failing
        monkeypatch.delitem(sys.modules, mod, raising=False)
    case = tmp_path / "c.toml"
    case.write_text(E2E_CASE)
    assert cli.main(["run", str(case), "--view", "--device", "cpu"]) == 2
    assert cli.main(["view", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all("viewer extra" in line for line in err), err


def _wait(predicate, timeout_s, poll_s=0.05):
    return wait_until(predicate, timeout_s, poll_s)


# -- end to end, in a real browser ---------------------------------------------------------------
E2E_CASE = """
name = "e2e"
description = "small swaying tank for the viewer test"
[time]
end = 100.0
output_interval = 0.02
[particles]
spacing = 0.0125
[tank]
length = 0.5
height = 0.3
[[fluid]]
min = [0.0, 0.0]
max = [0.5, 0.15]
[motion]
kind = "sine"
amplitude = 0.01
period = 0.8
[output]
snapshots = false
[[probes]]
name = "p_left"
kind = "pressure"
position = [0.0, 0.05]
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _lut_pixels(img: np.ndarray) -> np.ndarray:
    """Index of the nearest colour-map row for each pixel within 12 (RGB distance) of one, else -1."""
    px = img[..., :3].reshape(-1, 3).astype(np.int32)
    d2 = ((px[:, None, :] - cm.LUT[None, ::4, :].astype(np.int32)) ** 2).sum(-1)
    best = d2.argmin(1)
    return np.where(d2[np.arange(len(px)), best] <= 12**2, best * 4, -1)


def test_live_viewer_in_headless_chromium(tmp_path):
    from viewer import browser

    if browser.chromium_path() is None or _no_playwright():
        reason = "no Chromium (apt-get install -y chromium) or no playwright (pip install -e '.[test]')"
        if os.environ.get("WARPSPH_REQUIRE_BROWSER") == "1":
            pytest.fail(reason + ", and WARPSPH_REQUIRE_BROWSER=1")
        pytest.skip(reason)
    from PIL import Image

    case = tmp_path / "e2e.toml"
    case.write_text(E2E_CASE)
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen(
        [sys.executable, "-m", "warpsph", "run", str(case), "--device", "cpu", "--out", str(tmp_path / "out"),
         "--view", "--port", str(_free_port())],
        stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, env=env)
    lines: list[str] = []
    threading.Thread(target=lambda: [lines.append(line) for line in proc.stderr], daemon=True).start()
    try:
        assert _wait(lambda: any("viewer at" in s for s in lines) or proc.poll() is not None, 180), "".join(lines)
        url = re.search(r"viewer at (\S+)", "".join(lines)).group(1)
        os.makedirs(ARTIFACTS, exist_ok=True)
        shot = os.path.join(ARTIFACTS, "viewer_e2e.png")
        with browser.open_page(url, 1280, 800, timeout_s=120) as page:
            assert browser.wait_until(lambda: browser.sim_time(page) > 0.05, 120), browser.status(page)
            browser.dismiss_notifications(page)
            time.sleep(1.0)
            page.screenshot(path=shot)
            # coloured particles, coloured by pressure: the colour map's low and high ends, left of the panel
            img = np.asarray(Image.open(shot).convert("RGB"))[:, :880]
            rows = _lut_pixels(img)
            low, high = int(np.sum((rows >= 0) & (rows < 64))), int(np.sum(rows >= 192))
            assert low > 500 and high > 500, f"colour-map pixels: {low} low, {high} high ({shot})"

            # running: the simulated time advances
            t1 = browser.sim_time(page)
            assert browser.wait_until(lambda: browser.sim_time(page) > t1, 30)
            browser.click(page, "Pause")
            assert browser.wait_until(lambda: browser.status(page).get("state") == "paused", 30)
            time.sleep(0.5)
            t_paused, step_paused = browser.sim_time(page), browser.status(page)["step"]
            time.sleep(2.0)
            assert browser.sim_time(page) == t_paused, "paused, yet the simulated time moved"
            assert browser.status(page)["step"] == step_paused
            browser.click(page, "Step")
            assert browser.wait_until(lambda: browser.status(page)["step"] != step_paused, 30)
            assert int(browser.status(page)["step"]) == int(step_paused) + 1
            browser.click(page, "Resume")
            assert browser.wait_until(lambda: browser.sim_time(page) > t_paused + 0.01, 30)
            assert browser.status(page).get("state") == "running"
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, "".join(lines)  # Ctrl-C: checkpoint and exit


def _no_playwright() -> bool:
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return True
    return False


def test_auto_range_keeps_a_column_and_drops_a_spike():
    """The auto colour range: a hydrostatic column's whole range (uniform values: mean +- 2.5 sd is
    wider than min..max); one particle at 1.4 times the bottom pressure (seen at a swaying tank's
    contact line) no longer takes the top of the map from the rest of the fluid."""
    column = np.linspace(49.0, 1470.0, 480)
    assert cm.auto_range(column) == pytest.approx((49.0, 1470.0))
    lo, hi = cm.auto_range(np.append(column, 2098.0))
    assert lo == pytest.approx(49.0) and 1470.0 < hi < 2000.0
    assert cm.auto_range([np.nan, np.inf]) == (0.0, 0.0)
