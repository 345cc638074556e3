"""Kernel identities on lattices: Wendland unit integral, corrected gradient, free-surface flags."""

import math

import numpy as np
import pytest

from warpsph.solver import readback

from conftest import make_case


def test_wendland_integrates_to_one(wp):
    """int W dA = 1: the radial integral (exact quadrature) and the lattice sum sum_j V_j W_ij."""
    from warpsph.kernels.common import kernel_w

    h = 0.026
    w0 = 7.0 / (math.pi * h * h)

    @wp.kernel
    def eval_w(r: wp.array(dtype=float), out: wp.array(dtype=float)):
        i = wp.tid()
        out[i] = kernel_w(r[i], h, w0)

    r = np.linspace(0.0, h, 20001)
    out = wp.zeros(len(r), dtype=float, device="cpu")
    wp.launch(eval_w, dim=len(r), inputs=[wp.array(r.astype(np.float32), dtype=float, device="cpu")],
              outputs=[out], device="cpu")
    integral = np.trapezoid(2 * math.pi * r * out.numpy(), r)
    assert integral == pytest.approx(1.0, abs=2e-4)
    # lattice sum at spacing dx = h / 2.6 (the default support ratio): a quadrature of the same
    # integral whose error at this ratio is about 1 % (measured 1.0105), so 1.5 % is the bound
    dx = h / 2.6
    k = np.arange(-4, 5)
    gx, gy = np.meshgrid(k * dx, k * dx)
    rr = np.hypot(gx, gy).ravel()
    wp.launch(eval_w, dim=len(rr), inputs=[wp.array(rr.astype(np.float32), dtype=float, device="cpu")],
              outputs=[out], device="cpu")
    assert dx * dx * out.numpy()[: len(rr)].sum() == pytest.approx(1.0, abs=0.015)


def _geometry(case):
    from warpsph.simulation import Simulation

    sim = Simulation(case, "cpu")
    return sim


@pytest.mark.parametrize("correction", [True, False])
def test_gradient_of_linear_field(wp, correction):
    """Corrected gradients are exact for a linear field, at the free surface too; plain ones are not."""
    from warpsph.kernels.common import NeighborList, Particles, SPHParams
    from warpsph.kernels.operators import pressure_gradient

    case = make_case(solver={"kernel_correction": correction})
    sim = _geometry(case)
    m, so, s = sim.model, sim.solver, sim.state
    g_true = np.array([3.0, -2.0])
    x = s.x.numpy()
    field = (x @ g_true + 5.0) * m.density  # p = rho (g . x + 5): grad p / rho = g_true
    s.p.assign(field.astype(np.float32))

    @wp.kernel
    def grad(pa: Particles, nl: NeighborList, params: SPHParams, out: wp.array(dtype=wp.vec2)):
        i = wp.tid()
        out[i] = pressure_gradient(i, pa, nl, params)

    out = wp.zeros(m.n_fluid, dtype=wp.vec2, device="cpu")
    wp.launch(grad, dim=m.n_fluid, inputs=[so.particles(s), so.nl, m.params], outputs=[out], device="cpu")
    err = np.linalg.norm(out.numpy() - g_true, axis=1) / np.linalg.norm(g_true)
    fs = readback.free_surface_flags(so, sim.state) != 0
    if correction:
        assert err.max() < 1e-3  # float32 round-off only, surface particles included
    else:
        assert err[fs].max() > 0.2  # a truncated support halves the plain gradient at the surface


@pytest.mark.parametrize("floor", [0.0, 0.6])
def test_correction_floor_caps_the_gain_in_a_thin_sheet(wp, floor):
    """A sheet three rows thick squeezed to half its thickness: the exact correction amplifies the
    gradient across it 2.2 times; the floor caps that at 1 / floor, and on a lattice (the block of
    the other tests, surface included) it changes nothing."""
    from warpsph.simulation import Simulation

    dx = 0.025
    sim = Simulation(make_case(solver={"correction_floor": floor}, fluid=[{"min": [0.0, 0.2], "max": [0.8, 0.2 + 3 * dx]}]), "cpu")
    so, s, nf = sim.solver, sim.state, sim.model.n_fluid
    x = s.x.numpy()
    yc = 0.2 + 1.5 * dx
    x[:nf, 1] = yc + 0.5 * (x[:nf, 1] - yc)
    s.x.assign(x)
    so.find_neighbors(s)
    so.compute_geometry(s)
    inner = s.row_type.numpy()[:nf] == 0
    assert inner.sum() > 10
    gains = np.array([np.linalg.eigvalsh(0.5 * (b + b.T)) for b in so.corr.numpy()[:nf][inner]])
    if floor == 0.0:
        assert gains[:, 1].max() > 2.0
    else:
        assert gains[:, 1].max() <= 1.0 / floor + 1e-4
    block = Simulation(make_case(solver={"correction_floor": floor}), "cpu")
    exact = Simulation(make_case(), "cpu")
    assert np.allclose(block.solver.corr.numpy(), exact.solver.corr.numpy(), atol=1e-6)


def test_free_surface_flags_on_block(wp):
    """div r < 1.6 flags the top row of a block of water (the walls support its other sides) and,
    of a free-standing column, its exposed side; never the bulk."""
    sim = _geometry(make_case())
    fs = readback.free_surface_flags(sim.solver, sim.state) != 0
    dx = sim.model.dx
    y = sim.particles_init.x[: sim.model.n_fluid, 1]
    top = np.isclose(y, y.max())
    assert fs[top].all()
    assert not fs[~top].any()
    col = _geometry(make_case(fluid=[{"min": [0.0, 0.0], "max": [0.2, 0.3]}]))
    fs = readback.free_surface_flags(col.solver, col.state) != 0
    x = col.particles_init.x[: col.model.n_fluid]
    exposed = np.isclose(x[:, 1], x[:, 1].max()) | np.isclose(x[:, 0], x[:, 0].max())
    assert fs[exposed].all()
    inner = (x[:, 1] < x[:, 1].max() - 1.5 * dx) & (x[:, 0] < x[:, 0].max() - 1.5 * dx)
    assert not fs[inner].any()


def test_wall_backstop_counts_steps_into_a_solid(wp):
    """keep_inside_tank (the clip at half a spacing, no spring): a step that ends past a tank face or
    inside a baffle is counted (contacts[2]) before the particle is put back at dx/4; one that ends
    dx/8 in front of a face is put back too but did not go through; one at dx/3 keeps its place and
    loses only its wall-ward velocity."""
    from warpsph.kernels import correction
    from warpsph.kernels.common import StepInputs
    from warpsph.model import Model
    from warpsph.builder import build_particles

    case = make_case(baffles=[{"kind": "vertical", "x": 0.5, "height": 0.2, "thickness": 0.1}],
                     solver={"wall_clip_distance": 0.5, "wall_spring_frequency": 0.0})  # the backstop alone
    model = Model(case, build_particles(case), "cpu")
    dx, L = model.dx, model.tank_length
    bx0, _, bx1, by1 = model.baffle_rectangles[0]
    trial = np.array([
        [-0.3 * dx, 0.1],          # past the left face: through
        [0.125 * dx, 0.1],         # in front of it, nearer than dx/4: put back, not through
        [L + 0.2 * dx, 0.1],       # past the right face: through
        [0.5 * (bx0 + bx1), 0.05],  # inside the baffle: through
        [0.3, 0.1 + dx / 3],       # free: a third of a spacing above nothing
        [dx / 3, 0.1],             # dx/3 from the left face: keeps its place
    ], dtype=np.float32)
    n = len(trial)
    x_new = wp.array(trial, dtype=wp.vec2, device="cpu")
    v = wp.array(np.tile([-1.0, 0.0], (n, 1)).astype(np.float32), dtype=wp.vec2, device="cpu")
    contacts = wp.zeros(correction.N_CONTACTS, dtype=wp.int32, device="cpu")
    rects = wp.array(np.array(model.baffle_rectangles, dtype=np.float32), dtype=wp.vec4, device="cpu")
    step = StepInputs()
    step.tank_offset = step.wall_velocity = wp.zeros(1, dtype=wp.vec2, device="cpu")
    tank = correction.Tank()
    tank.length, tank.lid, tank.baffles = L, model.tank_lid, rects
    fix = correction.Backstop()
    fix.x_new, fix.v, fix.row_type, fix.contacts = x_new, v, wp.zeros(n, dtype=wp.int32, device="cpu"), contacts
    fix.removed, fix.mass = wp.zeros(correction.N_REMOVED, dtype=wp.float64, device="cpu"), 0.1
    wp.launch(correction.keep_inside_tank, dim=n, inputs=[step, tank, model.params], outputs=[fix], device="cpu")
    c = contacts.numpy()
    assert c[2] == 3, c  # through: left face, right face, baffle
    assert c[0] == 4, c  # put back: those three and the one at dx/8
    x = x_new.numpy()
    assert x[0, 0] == pytest.approx(0.25 * dx) and x[1, 0] == pytest.approx(0.25 * dx)
    assert x[3, 0] <= bx0 - 0.25 * dx + 1e-7 or x[3, 0] >= bx1 + 0.25 * dx - 1e-7
    assert x[5, 0] == pytest.approx(dx / 3) and v.numpy()[5, 0] == 0.0  # stays, stops going into the wall


@pytest.mark.parametrize("clip,keeps", [(0.5, False), (0.25, True)])
def test_wall_clip_distance_sets_where_the_backstop_takes_velocity(wp, clip, keeps):
    """[solver] wall_clip_distance (the spring off): a particle 0.4 dx from the left face moving into
    it loses that velocity under a clip of 0.5 dx and keeps it under 0.25 dx (only the put-back left)."""
    from warpsph.kernels import correction
    from warpsph.kernels.common import StepInputs
    from warpsph.model import Model
    from warpsph.builder import build_particles

    case = make_case(solver={"wall_clip_distance": clip, "wall_spring_frequency": 0.0})
    model = Model(case, build_particles(case), "cpu")
    dx = model.dx
    x_new = wp.array(np.array([[0.4 * dx, 0.1]], dtype=np.float32), dtype=wp.vec2, device="cpu")
    v = wp.array(np.array([[-1.0, 0.0]], dtype=np.float32), dtype=wp.vec2, device="cpu")
    step = StepInputs()
    step.tank_offset = step.wall_velocity = wp.zeros(1, dtype=wp.vec2, device="cpu")
    tank = correction.Tank()
    tank.length, tank.lid = model.tank_length, model.tank_lid
    tank.baffles = wp.zeros(0, dtype=wp.vec4, device="cpu")
    fix = correction.Backstop()
    fix.x_new, fix.v, fix.row_type = x_new, v, wp.zeros(1, dtype=wp.int32, device="cpu")
    fix.contacts = wp.zeros(correction.N_CONTACTS, dtype=wp.int32, device="cpu")
    fix.removed, fix.mass = wp.zeros(correction.N_REMOVED, dtype=wp.float64, device="cpu"), 0.1
    wp.launch(correction.keep_inside_tank, dim=1, inputs=[step, tank, model.params], outputs=[fix], device="cpu")
    assert (v.numpy()[0, 0] == -1.0) == keeps
    assert fix.contacts.numpy()[correction.CONTACTS_CLIPPED] == (0 if keeps else 1)

def _drift_against_the_walls(model, x, v0, steps: int = 60, dt: float = 1.0e-3):
    """Particles at x [m] with velocities v0 [m/s] (numpy, (n, 2)) drifting for steps steps of dt [s],
    each followed by the tank's backstop (keep_inside_tank: the put-back, the clip, the wall spring),
    as the solver orders them. Returns the positions after each step (a list), the end velocities,
    the backstop's contact counts and its account of the kinetic energy each crutch took [J/m]."""
    import warp as wp

    from warpsph.kernels import correction
    from warpsph.kernels.common import StepInputs

    n = len(x)
    x_new = wp.array(x, dtype=wp.vec2, device="cpu")
    v = wp.array(v0, dtype=wp.vec2, device="cpu")
    step = StepInputs()
    step.tank_offset = step.wall_velocity = wp.zeros(1, dtype=wp.vec2, device="cpu")
    step.dt = wp.array([dt], dtype=float, device="cpu")
    tank = correction.Tank()
    tank.length, tank.lid = model.tank_length, model.tank_lid
    rects = np.array(model.baffle_rectangles, dtype=np.float32).reshape(-1, 4)
    tank.baffles = wp.array(rects, dtype=wp.vec4, device="cpu")
    fix = correction.Backstop()
    fix.x_new, fix.v, fix.row_type = x_new, v, wp.zeros(n, dtype=wp.int32, device="cpu")
    fix.contacts = wp.zeros(correction.N_CONTACTS, dtype=wp.int32, device="cpu")
    fix.removed, fix.mass = wp.zeros(correction.N_REMOVED, dtype=wp.float64, device="cpu"), 0.1
    path = []
    for _ in range(steps):
        x = x + dt * v.numpy()
        x_new.assign(x)
        wp.launch(correction.keep_inside_tank, dim=n, inputs=[step, tank, model.params], outputs=[fix], device="cpu")
        x = x_new.numpy()
        path.append(x.copy())  # numpy() of a CPU array is a view of its memory
    return path, v.numpy(), fix.contacts.numpy(), fix.removed.numpy()


def test_wall_spring_gives_back_what_it_takes(wp):
    """[solver] wall_spring_frequency: a particle drifting at 0.3 m/s into the left face (no other
    force, the clip narrowed to the put-back) turns round inside the spring's reach (0.4 dx) without
    being put back and leaves at the speed it came with (to 2 %), the spring's work back to about 0; one
    0.45 dx off the face is not touched; a baffle's face pushes the same way."""
    from warpsph.builder import build_particles
    from warpsph.kernels import correction
    from warpsph.model import Model

    case = make_case(solver={"wall_clip_distance": 0.25, "wall_spring_frequency": 1000.0, "wall_spring_damping": 0.0},
                     baffles=[{"kind": "vertical", "x": 0.5, "height": 0.2, "thickness": 0.1}])
    model = Model(case, build_particles(case), "cpu")
    dx = model.dx
    bx0 = model.baffle_rectangles[0][0]
    start = np.array([[0.5 * dx, 0.1], [0.45 * dx, 0.3], [bx0 - 0.5 * dx, 0.05]], dtype=np.float32)
    v0 = np.array([[-0.3, 0.0], [0.0, 0.0], [0.3, 0.0]], dtype=np.float32)
    path, vel, c, removed = _drift_against_the_walls(model, start.copy(), v0)
    x, nearest = path[-1], min(p[0, 0] for p in path)
    assert c[correction.CONTACTS_PUT_BACK] == 0 and c[correction.CONTACTS_CLIPPED] == 0, c
    assert 0.25 * dx < nearest < 0.4 * dx, nearest / dx  # it went into the reach and turned there
    assert vel[0, 0] == pytest.approx(0.3, rel=0.02) and vel[2, 0] == pytest.approx(-0.3, rel=0.02), vel
    assert np.all(vel[1] == 0.0) and np.all(x[1] == start[1])  # outside the reach: untouched
    assert c[correction.CONTACTS_SPRUNG] > 0
    e_in = 0.5 * 0.1 * 2 * 0.3**2  # the two bounces' kinetic energy
    assert abs(removed[correction.REMOVED_SPRING]) < 0.05 * e_in


@pytest.mark.parametrize("damping", [2.0, 3.0])
def test_wall_spring_damping_lets_a_particle_out_slowly(wp, damping):
    """[solver] wall_spring_damping: released at rest 0.3 dx off the left face (0.1 dx inside the
    spring's reach), the undamped spring sends a particle off at omega (0.1 dx) = 2.5 m/s at 25 mm,
    its stored energy; damped (zeta 2 or 3: at the step limit omega dt = 1 the discrete dashpot needs more than the continuous critical 1), it creeps back to the reach line without passing it far
    (under 0.45 dx after 60 steps) and leaves no faster than a tenth of that; one drifting in at 0.3 m/s
    turns without being put back and leaves slower than it came, the spring's account showing the
    kinetic energy taken (to 1e-6 J/m)."""
    from warpsph.builder import build_particles
    from warpsph.kernels import correction
    from warpsph.model import Model

    def run(zeta):
        case = make_case(solver={"wall_clip_distance": 0.25, "wall_spring_frequency": 1000.0,
                                 "wall_spring_damping": zeta})
        model = Model(case, build_particles(case), "cpu")
        dx = model.dx
        x = np.array([[0.3 * dx, 0.1], [0.5 * dx, 0.3]], dtype=np.float32)
        v0 = np.array([[0.0, 0.0], [-0.3, 0.0]], dtype=np.float32)
        path, v, c, removed = _drift_against_the_walls(model, x, v0)
        return dx, path[-1], v, c, removed[correction.REMOVED_SPRING]

    dx, _, u_free, _, _ = run(0.0)
    assert u_free[0, 0] == pytest.approx(1000.0 * 0.1 * dx, rel=0.05)  # the stored energy, released
    dx, x, u, c, removed = run(damping)
    assert 0.38 * dx < x[0, 0] < 0.45 * dx and 0.0 <= u[0, 0] < 0.1 * u_free[0, 0], (x[0, 0] / dx, u[0, 0])
    assert c[correction.CONTACTS_PUT_BACK] == 0 and 0.0 < u[1, 0] < 0.3, u[1]
    e = 0.5 * 0.1 * (0.3**2 - float(u[1] @ u[1]) - float(u[0] @ u[0]))  # in: the drifter's; out: both
    assert removed == pytest.approx(e, abs=1e-6)


def test_wall_spring_pushes_each_side_of_a_thin_plate_off_its_own_face(wp):
    """The spring on a plate of no thickness: a particle at rest 0.3 dx off either face is pushed off
    the face of its own side (the side it started the step on), one 0.45 dx off is not touched."""
    from warpsph.builder import build_particles
    from warpsph.kernels import correction
    from warpsph.kernels.common import StepInputs
    from warpsph.model import Model

    case = make_case(baffles=[{"kind": "vertical", "x": 0.5, "height": 0.2}],
                     solver={"wall_clip_distance": 0.25, "wall_spring_frequency": 1000.0, "wall_spring_damping": 0.0})
    model = Model(case, build_particles(case), "cpu")
    dx, dev = model.dx, "cpu"
    pos = np.array([[0.5 - 0.3 * dx, 0.1], [0.5 + 0.3 * dx, 0.1], [0.5 - 0.45 * dx, 0.1]], dtype=np.float32)
    n = len(pos)
    x_new = wp.array(pos, dtype=wp.vec2, device=dev)
    v = wp.zeros(n, dtype=wp.vec2, device=dev)
    step = StepInputs()
    step.tank_offset = step.wall_velocity = wp.zeros(1, dtype=wp.vec2, device=dev)
    step.dt = wp.array([1.0e-3], dtype=float, device=dev)
    tank = correction.Tank()
    tank.plates = model.thin_plate_array
    fix = correction.Backstop()
    fix.x_new, fix.v, fix.row_type = x_new, v, wp.zeros(n, dtype=wp.int32, device=dev)
    fix.contacts = wp.zeros(correction.N_CONTACTS, dtype=wp.int32, device=dev)
    fix.removed, fix.mass = wp.zeros(correction.N_REMOVED, dtype=wp.float64, device=dev), 0.1
    wp.launch(correction.keep_off_thin_plates, dim=n, inputs=[wp.array(pos, dtype=wp.vec2, device=dev), step, tank,
              model.params], outputs=[fix], device=dev)
    u = v.numpy()
    kick = 1.0e-3 * 1000.0**2 * 0.1 * dx  # dt omega^2 (0.4 - 0.3) dx
    assert u[0, 0] == pytest.approx(-kick, rel=1e-4) and u[1, 0] == pytest.approx(kick, rel=1e-4), u
    assert np.all(u[2] == 0.0) and np.all(u[:, 1] == 0.0)
    assert fix.contacts.numpy()[correction.CONTACTS_SPRUNG] == 2


def test_density_term_targets_each_particles_own_start(wp):
    """With the density term on, its target is each inner particle's kernel sum in the layout it
    starts from: a lattice's value on a lattice start; on a stretched start (a wave's crest), the
    stretched columns' own lower sums, so the term does not flatten the wave it was given."""
    from warpsph.simulation import Simulation

    tank = {"length": 0.4, "height": 0.3}
    fluid = [{"min": [0.0, 0.0], "max": [0.4, 0.2]}]
    flat = Simulation(make_case(particles={"spacing": 0.01}, tank=tank, fluid=fluid,
                                solver={"density_relaxation_time": 0.2}), "cpu")
    s0 = flat.model.params.kernel_sum_rest
    ref = flat.solver.kernel_sum_ref.numpy()
    assert np.allclose(ref, s0, rtol=1e-5)  # every one: inner ones measure it, the rest take it
    wave = Simulation(make_case(particles={"spacing": 0.01}, tank=tank, fluid=fluid,
                                initial_surface={"mode": 1, "amplitude": 0.01},
                                solver={"density_relaxation_time": 0.2}), "cpu")
    ref = wave.solver.kernel_sum_ref.numpy()
    x = wave.model.rest_positions()[: wave.model.n_fluid]
    crest = (x[:, 0] < 0.05) & (x[:, 1] > 0.05) & (x[:, 1] < 0.12)  # columns stretched by up to 5 %
    trough = (x[:, 0] > 0.35) & (x[:, 1] > 0.05) & (x[:, 1] < 0.12)  # squeezed
    assert ref[crest].mean() < s0 * 0.98 and ref[trough].mean() > s0 * 1.02


def test_thin_plate_backstop_keeps_each_side(wp):
    """A plate of no thickness (the clip at half a spacing, no spring): the face to stay off is the
    one on the side the particle came from.
    A step that ends past the plate is put back on its own side and counted as through a wall; one
    that ends beside it nearer than dx/4 is put back; one above the plate's top may pass over."""
    from warpsph.builder import build_particles
    from warpsph.kernels import correction
    from warpsph.kernels.common import StepInputs
    from warpsph.model import Model

    case = make_case(baffles=[{"kind": "vertical", "x": 0.5, "height": 0.2}],
                     solver={"wall_clip_distance": 0.5, "wall_spring_frequency": 0.0})  # the backstop alone
    model = Model(case, build_particles(case), "cpu")
    dx = model.dx
    assert len(model.thin_plates) == 1 and model.baffle_rectangles[0][0] == model.baffle_rectangles[0][2] == 0.5
    old = np.array([[0.5 - 0.3 * dx, 0.1], [0.5 + 0.3 * dx, 0.1], [0.5 - 0.4 * dx, 0.1], [0.5 - 0.3 * dx, 0.25],
                    [0.3, 0.1]], dtype=np.float32)
    new = np.array([[0.5 + 0.2 * dx, 0.1], [0.5 - 0.1 * dx, 0.1], [0.5 - 0.2 * dx, 0.1], [0.5 + 0.3 * dx, 0.25],
                    [0.31, 0.1]], dtype=np.float32)
    n = len(old)
    dev = "cpu"
    x_new = wp.array(new, dtype=wp.vec2, device=dev)
    v = wp.array(np.tile([1.0, 0.0], (n, 1)).astype(np.float32), dtype=wp.vec2, device=dev)
    contacts = wp.zeros(correction.N_CONTACTS, dtype=wp.int32, device=dev)
    step = StepInputs()
    step.tank_offset = step.wall_velocity = wp.zeros(1, dtype=wp.vec2, device=dev)
    tank = correction.Tank()
    tank.plates = model.thin_plate_array
    fix = correction.Backstop()
    fix.x_new, fix.v, fix.row_type, fix.contacts = x_new, v, wp.zeros(n, dtype=wp.int32, device=dev), contacts
    fix.removed, fix.mass = wp.zeros(correction.N_REMOVED, dtype=wp.float64, device=dev), 0.1
    v0 = v.numpy().copy()
    wp.launch(correction.keep_off_thin_plates, dim=n,
              inputs=[wp.array(old, dtype=wp.vec2, device=dev), step, tank, model.params], outputs=[fix], device=dev)
    x, c = x_new.numpy(), contacts.numpy()
    assert x[0, 0] == pytest.approx(0.5 - 0.25 * dx) and x[1, 0] == pytest.approx(0.5 + 0.25 * dx)  # own sides
    assert x[2, 0] == pytest.approx(0.5 - 0.25 * dx)  # nearer than dx/4 on its side: put back
    assert x[3, 0] == pytest.approx(0.5 + 0.3 * dx) and x[4, 0] == pytest.approx(0.31)  # over the top; free
    assert list(c[:3]) == [3, 3, 2], c  # put back: three; through: the two that crossed the mid-line
    assert v.numpy()[0, 0] == 0.0 and v.numpy()[4, 0] == 1.0
    # the clip is counted: each particle whose velocity it changed, and the kinetic energy it took out
    v1 = v.numpy()
    changed = np.any(v1 != v0, axis=1)
    assert c[correction.CONTACTS_CLIPPED] == changed.sum() > 0
    lost = 0.5 * 0.1 * (np.sum(v0[changed] ** 2) - np.sum(v1[changed] ** 2))
    assert fix.removed.numpy()[correction.REMOVED_BACKSTOP] == pytest.approx(lost, rel=1e-6) and lost > 0


def test_wall_term_slows_only_an_approach_within_its_reach(wp):
    """[solver] wall_damping kappa: a fluid particle within reach (one spacing) of its nearest wall or
    dummy particle and closing on it at v_n gets rho kappa |v_n| / (y dt) added to its pressure
    equation's source, y its gap to the wall's face; one moving away, and every other row, nothing.
    Shifting off, so that the particles stand where they were put."""
    from warpsph.simulation import Simulation

    def source(kappa):
        case = make_case(particles={"spacing": 0.02}, tank={"length": 0.4, "height": 0.3},
                         fluid=[{"min": [0.0, 0.0], "max": [0.4, 0.2]}],
                         solver={"wall_damping": kappa, "shifting": 0.0},
                         time={"end": 0.01, "output_interval": 0.01, "dt_max": 1e-3})
        sim = Simulation(case, "cpu")
        x, v = sim.state.x.numpy(), sim.state.v.numpy()
        nf, dx = sim.model.n_fluid, sim.model.dx
        pick = [int(np.argmin(np.abs(x[:nf, 0] - xc) + np.abs(x[:nf, 1] - 0.5 * dx))) for xc in (0.11, 0.29)]
        x[pick, 1] = 0.3 * dx  # 0.8 dx from their wall particles, 0.3 dx off the bottom
        v[pick[0]] = (0.0, -0.1)  # closing on the bottom
        v[pick[1]] = (0.0, 0.1)  # moving away
        sim.state.x.assign(x)
        sim.state.v.assign(v)
        sim.advance(0.001)
        return pick, dx, sim.solver.system.rhs_base.numpy().copy(), sim.state.step

    (i, k), dx, off, steps = source(0.0)
    _, _, on, _ = source(2.0)
    assert steps == 1
    expect = 1000.0 * 2.0 * 0.1 / (0.3 * dx * 1e-3)  # rho kappa |v_n| / (y dt)
    assert on[i] - off[i] == pytest.approx(expect, rel=1e-3)
    assert on[k] == off[k]
    assert np.array_equal(np.delete(on, i), np.delete(off, i))


def test_correction_floor_is_the_exact_inverse_where_it_does_not_bind(wp):
    """On a disordered lattice (particles moved up to 0.15 spacings), where none of the moment
    matrix's singular values is below the floor, the floored correction is its exact inverse (where
    one is: test_correction_floor_caps_the_gain_in_a_thin_sheet)."""
    from warpsph.simulation import Simulation

    fluid = [{"min": [0.0, 0.0], "max": [0.8, 0.3]}]
    sims = [Simulation(make_case(fluid=fluid, solver={"correction_floor": f}), "cpu") for f in (0.6, 0.0)]
    nf, dx = sims[0].model.n_fluid, sims[0].model.dx
    x = sims[0].state.x.numpy()
    x[:nf] += np.random.default_rng(5).uniform(-0.15 * dx, 0.15 * dx, (nf, 2))
    for sim in sims:
        sim.state.x.assign(x)
        sim.solver.find_neighbors(sim.state)
        sim.solver.compute_geometry(sim.state)
    b, b0 = (sim.solver.corr.numpy()[:nf] for sim in sims)
    inner = sims[0].state.row_type.numpy()[:nf] == 0
    sv = np.array([np.linalg.svd(np.linalg.inv(m), compute_uv=False) for m in b0])
    keep = inner & (sv.min(axis=1) >= 0.6)
    assert keep.sum() > 100
    assert np.allclose(b[keep], b0[keep], atol=1e-5), np.abs(b[keep] - b0[keep]).max()


def test_hard_sight_through_a_plates_end_on_the_lattice_is_never_a_hole(wp):
    """On the lattice a thin plate's end stands on a node, so the diagonal through it joins two fluid
    particles across the end, and the plate's own particle stands at one of them (standing in for
    what the plate hides). Moved by round-off, the fluid pair and the stand-in must still be seen
    as one: their shares add to 1 (measured: a flip of the pair alone, with the stand-in judged along
    its own line, left a hole the shift pulled a particle into in still water)."""
    from warpsph.builder import build_particles
    from warpsph.kernels.neighbors import ThinPlate, sight_share
    from warpsph.model import Model

    case = make_case(fluid=[{"min": [0.0, 0.0], "max": [0.8, 0.3]}],
                     baffles=[{"kind": "horizontal", "side": "right", "y": 0.1, "length": 0.2, "thickness": 0.0}])
    model = Model(case, build_particles(case), "cpu")
    dx = model.dx

    @wp.kernel
    def shares(q_i: wp.array(dtype=wp.vec2), q_j: wp.array(dtype=wp.vec2), q_s: wp.vec2, tag_s: int,
               plates: wp.array(dtype=ThinPlate), fluid: wp.array(dtype=float), stand_in: wp.array(dtype=float)):
        k = wp.tid()
        fluid[k] = sight_share(q_i[k], 0, q_j[k], 0, plates)
        stand_in[k] = sight_share(q_i[k], 0, q_s, tag_s, plates)

    rng = np.random.default_rng(3)
    m = 2000
    end = np.array([0.6, 0.1])
    a = end + [0.5 * dx, 0.5 * dx] + rng.uniform(-1e-6, 1e-6, (m, 2))  # above the plate, its side 1
    b = end - [0.5 * dx, 0.5 * dx] + rng.uniform(-1e-6, 1e-6, (m, 2))  # below, past the end
    q_s = wp.vec2(*(end - [0.5 * dx, 0.5 * dx]))  # the plate's side-1 particle at b's lattice site
    f = wp.zeros(m, dtype=float, device="cpu")
    g = wp.zeros(m, dtype=float, device="cpu")
    wp.launch(shares, dim=m, inputs=[wp.array(a.astype(np.float32), dtype=wp.vec2, device="cpu"),
                                     wp.array(b.astype(np.float32), dtype=wp.vec2, device="cpu"), q_s, 1 + 2 * 0 + 1,
                                     model.thin_plate_array], outputs=[f, g], device="cpu")
    total = f.numpy() + g.numpy()
    assert np.all(total == 1.0), np.unique(total)
    assert model.thin_plates[0].tol == pytest.approx(0.01 * dx)


def test_sight_past_a_thin_plates_free_end_has_no_switch(wp):
    """A particle moving past a thin plate's free end sees a neighbour across the end and the plate's
    own particle at the same place (its side's, standing in for what the plate hides) with shares
    that add to 1 and change smoothly: no step of 1 um changes either by more than a slope of one
    band (a spacing) allows. (A hard sight line flips a whole pair: measured, the two particles
    flanking the end of a horizontal plate then jump towards it in still water.)"""
    from warpsph.builder import build_particles
    from warpsph.kernels.neighbors import ThinPlate, sight_share
    from warpsph.model import Model

    case = make_case(fluid=[{"min": [0.0, 0.0], "max": [0.8, 0.3]}], solver={"plate_sight_band": 1.0},
                     baffles=[{"kind": "horizontal", "side": "right", "y": 0.1, "length": 0.2, "thickness": 0.0}])
    model = Model(case, build_particles(case), "cpu")
    dx = model.dx
    (plate,) = model.thin_plates
    assert plate.band == pytest.approx(dx)
    assert plate.rect[0] == pytest.approx(0.6) and plate.rect[1] == plate.rect[3] == pytest.approx(0.1)

    @wp.kernel
    def shares(q_i: wp.array(dtype=wp.vec2), q_j: wp.vec2, tag_j: int, plates: wp.array(dtype=ThinPlate),
               out: wp.array(dtype=float)):
        k = wp.tid()
        out[k] = sight_share(q_i[k], 0, q_j, tag_j, plates)

    # i above the plate, half a spacing in from its end, moving along the line through the end and
    # its lattice partner below it and half a spacing past the end (the pair the lattice sets on it)
    q_j = wp.vec2(0.6 - 0.5 * dx, 0.1 - 0.5 * dx)
    step = 1.0e-6
    s = np.arange(-2.4 * dx, 1.2 * dx, step)  # the crossing point moves half as far: over the band past the end
    pos = np.stack([0.6 + 0.5 * dx + s, np.full_like(s, 0.1 + 0.5 * dx)], axis=1).astype(np.float32)
    q_i = wp.array(pos, dtype=wp.vec2, device="cpu")
    seen = {}
    for name, tag in (("fluid", 0), ("plate", 1 + 2 * 0 + 1)):  # the plate's side-1 particle at j's place
        out = wp.zeros(len(s), dtype=float, device="cpu")
        wp.launch(shares, dim=len(s), inputs=[q_i, q_j, tag, model.thin_plate_array], outputs=[out], device="cpu")
        seen[name] = out.numpy()
    total = seen["fluid"] + seen["plate"]
    assert np.abs(total - 1.0).max() < 1e-3, np.abs(total - 1.0).max()
    assert seen["fluid"].min() < 0.05 and seen["fluid"].max() > 0.95  # the whole range is crossed
    slope = np.abs(np.diff(seen["fluid"])).max() / step  # [1/m]
    assert slope < 3.0 / dx, (slope, 1 / dx)  # a smoothstep over one spacing of depth: about 1.5 / band
    # the default (plate_sight_band = 0): the hard sight line, the whole pair flipping at once
    case0 = make_case(fluid=[{"min": [0.0, 0.0], "max": [0.8, 0.3]}],
                      baffles=[{"kind": "horizontal", "side": "right", "y": 0.1, "length": 0.2, "thickness": 0.0}])
    hard = Model(case0, build_particles(case0), "cpu")
    out = wp.zeros(len(s), dtype=float, device="cpu")
    wp.launch(shares, dim=len(s), inputs=[q_i, q_j, 0, hard.thin_plate_array], outputs=[out], device="cpu")
    assert set(np.unique(out.numpy())) == {0.0, 1.0} and np.abs(np.diff(out.numpy())).max() == 1.0
