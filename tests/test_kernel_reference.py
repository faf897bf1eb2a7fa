"""The compiled kernels of vbident.integrate against the plain-numpy reference of
vbident.integrate_reference, to round-off, on exactly the same prepared inputs.

``Crossing.simulate`` prepares every array the kernels take (geometry, vehicle matrices, the
static equilibrium at t = 0, ...). The tests wrap the kernel it calls so that the wrapper keeps
a copy of the arguments and calls through; the reference then runs on the recorded arguments
with fresh (NaN-filled) output arrays, and its outputs are compared with the kernel's."""

import numpy as np
import pytest

from vbident import BeamBridge, Crossing, Sensor, Vehicle, integrate, integrate_lanes, iso8608_road
from vbident.bridge import fe
from vbident.integrate_reference import _contact_forces, exact_reference, newmark_reference, rk4_reference

RTOL = 1e-10
"""Agreement required, relative to the largest magnitude of each output channel."""

REFERENCES = {"newmark": ("newmark_kernel", newmark_reference), "rk4": ("rk4_kernel", rk4_reference),
              "exact": ("exact_kernel", exact_reference)}
YY = dict(length=25.0, youngs_modulus=2.87e9, second_moment=2.9, mass_per_length=2303.0)
LIGHT_HALF_CAR = dict(body_mass=800.0, pitch_inertia=900.0, axle_mass_front=60.0, axle_mass_rear=60.0,
                      k_susp_front=3e4, k_susp_rear=3e4, c_susp_front=2e3, c_susp_rear=2e3,
                      k_tyre_front=3e5, k_tyre_rear=3e5, c_tyre_front=100.0, c_tyre_rear=100.0,
                      a_front=1.2, a_rear=1.4)


@pytest.fixture
def calls(monkeypatch):
    """Replace both kernels by wrappers that record (copies of) their arguments and call through."""
    recorded = {}
    for kernel in ("newmark_kernel", "rk4_kernel", "exact_kernel"):
        compiled = getattr(integrate, kernel)

        def recording(*args, _compiled=compiled, _kernel=kernel):
            assert _kernel not in recorded, "one kernel call per simulation expected"
            recorded[_kernel] = tuple(_copied(a) for a in args)
            _compiled(*args)

        monkeypatch.setattr(integrate, kernel, recording)
    return recorded


def _copied(a):
    """A copy of a kernel argument: arrays copied, tuples of them (the exact kernel's groups) too."""
    if isinstance(a, np.ndarray):
        return np.copy(a)
    if isinstance(a, tuple):
        return tuple(_copied(x) for x in a)
    return a


def channel_scale(x):
    """Largest magnitude of each channel (axis 1: sensor, wheel or DOF) of a (B, n, T) output."""
    return np.abs(x).max(axis=(0, 2))


def max_relative_difference(a, b):
    """max |a - b| per channel over the channel's largest |b|, the worst channel."""
    scale = channel_scale(b)
    diff = np.abs(a - b).max(axis=(0, 2))
    return float(np.max(np.where(scale > 0, diff / np.where(scale > 0, scale, 1.0), diff)))


def simulate_both(calls, crossing, values=None, names=None, record_states=True):
    """Simulate with the kernel (recording its inputs), then run the reference on those inputs.
    Returns (kernel outputs, reference outputs, recorded arguments); outputs are
    [responses, forces, vehicle displacements, vehicle accelerations]."""
    res = crossing.simulate(values, names=names, record_states=record_states)
    kernel, reference = REFERENCES[crossing.integrator]
    args = calls.pop(kernel)
    fresh = [np.full_like(a, np.nan) for a in args[-1]]     # the outputs: the last group
    reference(*args[:-1], tuple(fresh))
    if kernel == "exact_kernel" and record_states and args[2][16].any():
        # trucks that are their own mirror image ran in integrate.mirror_basis' coordinates (so did
        # the reference, on the same arguments): their states back to the vehicle's DOFs, u = T^T u'
        T = np.where(args[2][16][:, None, None], integrate.MIRROR_BASIS, np.eye(args[2][0].shape[1] // 2))
        fresh[2:] = [np.einsum("bwv,bwt->bvt", T, x) for x in fresh[2:]]
    if record_states:
        ours = [res.responses, res.contact_forces, res.vehicle_displacements, res.vehicle_accelerations]
    else:
        ours, fresh = [res.responses, res.contact_forces], fresh[:2]
    for name, r in zip(("responses", "forces", "displacements", "accelerations"), fresh):
        assert not np.isnan(r).any(), f"the reference left {name} unwritten"
    return ours, fresh, args


def assert_agree(ours, ref):
    for name, a, b in zip(("responses", "forces", "displacements", "accelerations"), ours, ref):
        assert a.shape == b.shape, name
        atol = RTOL * channel_scale(b)[None, :, None]          # tiny next to the channel's size
        worst = max_relative_difference(a, b)
        assert np.all(np.abs(a - b) <= atol + RTOL * np.abs(b)), f"{name}: {worst:.3g}"


def sdof_crossing(integrator, modes=10):
    bridge = BeamBridge(**YY, modes=modes, damping_ratio=0.02)
    car = Vehicle("sdof", {"mass": 5750.0, "stiffness": 1.595e6, "damping": 2e3}, speed=27.78)
    sensors = [Sensor("mid", "displacement", 12.5), Sensor("acc", "acceleration", 9.0)]
    # three parameter sets, two speeds: two distinct geometries shared through gidx
    values = np.array([[5750.0, 27.78], [4000.0, 27.78], [7000.0, 20.0]])
    return Crossing(bridge, [car], sensors, dt=1e-3, integrator=integrator), values, [(0, "mass"), (0, "speed")]


def lift_off_crossing(integrator):
    bridge = BeamBridge(**YY, modes=10, damping_ratio=0.02)
    v = Vehicle("half_car", LIGHT_HALF_CAR, speed=35.0, x0=-10.0)
    road = iso8608_road(4096e-6, seed=3)                                     # class E
    crossing = Crossing(bridge, [v], [Sensor("m", "displacement", 12.5)], road, dt=5e-4,
                        integrator=integrator)
    return crossing, np.array([[800.0], [1000.0]]), [(0, "body_mass")]


# ============================================================================ Newmark
@pytest.mark.parametrize("record_states", [True, False])
def test_newmark_sdof_on_a_beam(calls, record_states):
    crossing, values, names = sdof_crossing("newmark")
    ours, ref, args = simulate_both(calls, crossing, values, names, record_states)
    assert np.unique(args[1][5]).size == 2                                   # gidx: two geometries
    assert_agree(ours, ref)


def test_newmark_braking_truck_on_a_plate_deck_and_rough_road(calls, tmp_path, monkeypatch):
    monkeypatch.setenv("VBIDENT_CACHE_DIR", str(tmp_path))
    slab = fe.slab_bridge(fe.SlabModel(modes=8, mesh=(12, 8))).with_damping(0.02)
    assert slab.quads is not None
    truck = Vehicle("two_axle_3d", {}, speed=15.0, x0=-3.0, y=3.0, acceleration=-3.0)
    sensors = [Sensor("S5", "displacement", 6.0, 4.0), Sensor("A", "acceleration", 4.0, 2.0)]
    crossing = Crossing(slab, [truck], sensors, iso8608_road(256e-6, seed=7), dt=2e-3,
                        integrator="newmark")
    values = np.array([[24808.0, 3.0], [20000.0, 4.5]])
    ours, ref, args = simulate_both(calls, crossing, values, [(0, "body_mass"), (0, "y")])
    pl, axd, gidx = args[2][4], args[1][6], args[1][5]
    pitch = pl[:, None, :] * axd[gidx]                                      # the inertial pitch load
    assert np.abs(pitch).max() > 1e4                                        # N m: it is exercised
    assert np.abs(args[1][3]).max() > 0                                     # and the road is rough
    assert_agree(ours, ref)


def test_newmark_light_vehicle_lifting_off(calls):
    crossing, values, names = lift_off_crossing("newmark")
    ours, ref, _ = simulate_both(calls, crossing, values, names)
    assert_agree(ours, ref)
    Fk, Fr = ours[1], ref[1]
    for F in (Fk, Fr):
        air = F == 0.0                                                       # exactly zero
        assert F.min() >= 0.0
        assert air.any(axis=2).all()                                         # every wheel of every member
        assert np.any(air[:, :, :-1] & (F[:, :, 1:] > 0))                    # and it lands again
    # the airborne stretches are the same, but for forces at round-off level
    tiny = RTOL * channel_scale(Fr)[None, :, None]
    assert np.all(((Fk == 0) == (Fr == 0)) | (np.maximum(Fk, Fr) <= tiny))


# ============================================================================ exact
@pytest.mark.parametrize("record_states", [True, False])
def test_exact_sdof_on_a_beam(calls, record_states):
    """30 modes: the top ones (omega h > pi at 1 ms) take the quasi-static branch."""
    crossing, values, names = sdof_crossing("exact", modes=30)
    assert np.any(crossing.omega * crossing.dt > crossing.quasi_static_above)
    ours, ref, args = simulate_both(calls, crossing, values, names, record_states)
    bridge, geometry, vehicles, _, _, control, products, *_ = args
    assert np.unique(geometry[5]).size == 2                                  # gidx: two geometries
    assert np.any(bridge[2][8] > 0) and np.any(bridge[2][8] == 0)            # both kinds of mode
    assert_agree(ours, ref)


def test_exact_braking_truck_on_a_plate_deck_and_rough_road(calls, tmp_path, monkeypatch):
    monkeypatch.setenv("VBIDENT_CACHE_DIR", str(tmp_path))
    slab = fe.slab_bridge(fe.SlabModel(modes=8, mesh=(12, 8))).with_damping(0.02)
    truck = Vehicle("two_axle_3d", {}, speed=15.0, x0=-3.0, y=3.0, acceleration=-3.0)
    sensors = [Sensor("S5", "displacement", 6.0, 4.0), Sensor("A", "acceleration", 4.0, 2.0)]
    crossing = Crossing(slab, [truck], sensors, iso8608_road(256e-6, seed=7), dt=2e-3)
    values = np.array([[24808.0, 3.0], [20000.0, 4.5]])
    ours, ref, args = simulate_both(calls, crossing, values, [(0, "body_mass"), (0, "y")])
    pl, axd, gidx = args[2][12], args[1][9], args[1][5]
    assert args[5][2]                                                        # accelerating
    assert np.abs(pl[:, None, :] * axd[gidx]).max() > 1e4                   # the pitch load is exercised
    assert args[2][16].all()                                                # in mirror coordinates
    assert np.abs(ours[2][:, 2]).max() > 1e-5     # rad: the roll (antisymmetric) is excited, and agrees per channel
    assert_agree(ours, ref)


# ============================================================================ mirror-symmetric trucks
def _truck_arrays(crossing, values, names):
    """The stacked vehicle arrays of a batch, as the exact kernel's dispatch sees them."""
    seen = {}
    real = integrate.mirror_basis

    def spy(*arrays):
        seen["arrays"] = [np.copy(a) for a in arrays]
        return real(*arrays)

    try:
        integrate.mirror_basis = spy
        crossing.simulate(values, names=names, record_states=False)
    finally:
        integrate.mirror_basis = real
    return seen["arrays"]


def test_mirror_basis_finds_the_symmetric_trucks_and_splits_their_equations():
    truck = Vehicle("two_axle_3d", {"c_tyre_front": 800.0, "cg_shift": 0.4}, speed=15.0, y=1.0)
    crossing = Crossing(BeamBridge(**YY, modes=6), [truck], [Sensor("m", "displacement", 12.5)], dt=2e-3,
                        duration=0.2)
    rng = np.random.default_rng(4)
    names = [(0, "body_mass"), (0, "roll_inertia"), (0, "k_susp_front"), (0, "c_susp_rear"), (0, "half_track"),
             (0, "a_front")]
    values = np.array([truck.params[n] for _, n in names]) * rng.uniform(0.5, 2.0, (6, len(names)))
    M, C, K, g, pl, A, kt, ct = _truck_arrays(crossing, values, names)
    T, mirror = integrate.mirror_basis(M, C, K, g, pl, A, kt, ct)
    assert mirror.all() and np.allclose(T, integrate.MIRROR_BASIS, rtol=0, atol=0)
    np.testing.assert_allclose(T @ T.transpose(0, 2, 1), np.broadcast_to(np.eye(7), T.shape), atol=1e-15)
    for X in (M, C, K):                             # the symmetric (0-3) and antisymmetric (4-6) DOFs apart
        Xt = T @ X @ T.transpose(0, 2, 1)
        assert np.abs(Xt[:, :4, 4:]).max() <= 1e-12 * np.abs(X).max()
        assert np.abs(Xt[:, 4:, :4]).max() <= 1e-12 * np.abs(X).max()
        assert np.abs(Xt[:, 4:, 4:]).max() > 0 and np.abs(Xt[:, :4, :4]).max() > 0
    assert np.abs(np.einsum("bwv,bv->bw", T, g)[:, 4:]).max() <= 1e-12 * np.abs(g).max()   # gravity is symmetric
    # any one broken symmetry makes that member (only) dense
    broken = []
    for change in (lambda a: a[6].__setitem__((1, 0), a[6][1, 0] * 1.01),         # one tyre stiffer
                   lambda a: a[0].__setitem__((1, 3, 3), a[0][1, 3, 3] * 1.01),    # one wheel mass heavier
                   lambda a: a[2].__setitem__((1, 2, 3), a[2][1, 2, 3] + 1.0),      # roll coupled to a wheel
                   lambda a: a[5].__setitem__((1, 0, 2), a[5][1, 0, 2] + 0.1),      # a contact row off centre
                   lambda a: a[7].__setitem__((1, 2), a[7][1, 2] + 1.0)):           # one tyre damper more
        arrays = [np.copy(a) for a in (M, C, K, g, pl, A, kt, ct)]
        change(arrays)
        T, mirror = integrate.mirror_basis(*arrays)
        broken.append(mirror.tolist())
        np.testing.assert_array_equal(T[1], np.eye(7))
    assert broken == [[True, False, True, True, True, True]] * 5


def test_a_mirror_truck_gives_what_the_dense_kernel_gives(tmp_path, monkeypatch):
    """The (7, 4) kernel's blocks against its dense branch (every member forced dense, or every
    other one: the flag is per member), on a plate deck off centre (the roll excited), a rough road
    with lift-off, braking, a tyre damper: every output to 1e-12 of its channel."""
    monkeypatch.setenv("VBIDENT_CACHE_DIR", str(tmp_path))
    slab = fe.slab_bridge(fe.SlabModel(modes=8, mesh=(12, 8))).with_damping(0.02)
    truck = Vehicle("two_axle_3d", {"c_tyre_rear": 1500.0}, speed=18.0, x0=-3.0, y=3.0, acceleration=-2.0)
    sensors = [Sensor("S5", "displacement", 6.0, 4.0), Sensor("A", "acceleration", 4.0, 2.0)]
    crossing = Crossing(slab, [truck], sensors, iso8608_road(4096e-6, seed=5), dt=1e-3)
    values = np.column_stack([np.linspace(0.3, 1.5, 8) * truck.params["body_mass"],
                              np.linspace(0.5, 2.0, 8) * truck.params["k_tyre_front"]])
    names = [(0, "body_mass"), (0, "k_tyre_front")]
    real = integrate.mirror_basis

    def some(keep):
        def basis(*arrays):
            T, mirror = real(*arrays)
            mirror = mirror & keep(np.arange(mirror.size))
            return np.where(mirror[:, None, None], T, np.eye(7)), mirror
        return basis

    runs = {}
    for label, keep in (("mirror", lambda b: b >= 0), ("dense", lambda b: b < 0), ("every other", lambda b: b % 2 == 0)):
        monkeypatch.setattr(integrate, "mirror_basis", some(keep))
        r = crossing.simulate(values, names=names)
        runs[label] = [r.responses, r.contact_forces, r.vehicle_displacements, r.vehicle_accelerations]
    assert np.any(runs["mirror"][1] == 0.0)                                 # lift-off
    for label in ("mirror", "every other"):
        assert max_relative_difference(runs[label][0], runs["dense"][0]) < 1e-12
        for a, b in zip(runs[label], runs["dense"]):
            assert max_relative_difference(a, b) < 1e-12, label


def test_exact_light_vehicle_lifting_off(calls):
    crossing, values, names = lift_off_crossing("exact")
    ours, ref, args = simulate_both(calls, crossing, values, names)
    ev_step, ev_kx = args[1][6], args[1][7]
    assert np.all(ev_step[:, :, 0] >= 0) and np.any(ev_kx != 0)              # it enters mid-record
    assert_agree(ours, ref)
    for F in (ours[1], ref[1]):
        air = F == 0.0
        assert F.min() >= 0.0 and air.any(axis=2).all()
        assert np.any(air[:, :, :-1] & (F[:, :, 1:] > 0))                    # and it lands again


@pytest.mark.parametrize("model, params", [("sdof", {"mass": 5750.0, "stiffness": 1.595e6, "damping": 0.0}),
                                           ("half_car", LIGHT_HALF_CAR)])
def test_exact_with_precomputed_contact_products(calls, model, params):
    """A batch sharing one geometry (an identification's): the kernel takes the condensation's
    modal sums precomputed per step (``contact_products``), the reference sums them itself;
    with tyre dampers (half car) and without (SDOF: E2, E3 unused)."""
    bridge = BeamBridge(**YY, modes=20, damping_ratio=0.02, bottom_fibre=0.5)
    name = "mass" if model == "sdof" else "body_mass"
    car = Vehicle(model, params, speed=25.0, x0=-2.0)
    sensors = [Sensor("d", "displacement", 12.5), Sensor("a", "acceleration", 10.0), Sensor("e", "strain", 12.5)]
    crossing = Crossing(bridge, [car], sensors, iso8608_road(64e-6, seed=2), dt=1e-3)
    values = np.linspace(0.7, 1.3, 8)[:, None] * params[name]
    ours, ref, args = simulate_both(calls, crossing, values, [(0, name)])
    pre, E1, E2, E3, split = args[6]
    assert np.unique(args[1][5]).size == 1 and pre                           # one geometry: precomputed
    assert (E2.shape == (1, 1, 1, 1)) == (model == "sdof")                   # E2 only with dampers
    assert_agree(ours, ref)


@pytest.mark.parametrize("model, params, sizes", [
    ("sdof", {"mass": 5750.0, "stiffness": 1.595e6, "damping": 800.0}, (1, 1)),
    ("two_axle_3d", {"c_tyre_front": 2000.0}, (7, 4))])
def test_exact_fixed_sizes_version_equals_the_general_one(calls, monkeypatch, model, params, sizes):
    """The SDOF and the truck run a version of the exact kernel compiled with their sizes as
    constants (``integrate.FIXED_SIZES``); with the set emptied they run the general version,
    and the two agree to round-off (on a rough road, with dampers, entering mid-record)."""
    bridge = BeamBridge(**YY, modes=20, damping_ratio=0.02, bottom_fibre=0.5)
    car = Vehicle(model, params, speed=25.0, x0=-4.0, y=0.5 if model != "sdof" else 0.0)
    sensors = [Sensor("d", "displacement", 12.5), Sensor("a", "acceleration", 10.0), Sensor("e", "strain", 12.5)]
    crossing = Crossing(bridge, [car], sensors, iso8608_road(256e-6, seed=3), dt=1e-3)
    name = "mass" if model == "sdof" else "body_mass"
    values = np.linspace(0.7, 1.3, 6)[:, None] * (params.get(name) or 17000.0)
    fixed = crossing.simulate(values, names=[(0, name)])
    assert calls.pop("exact_kernel")[7:9] == sizes
    monkeypatch.setattr(integrate, "FIXED_SIZES", frozenset())
    general = crossing.simulate(values, names=[(0, name)])
    assert calls.pop("exact_kernel")[7:9] == (0, 0)
    for a, b in [(fixed.responses, general.responses), (fixed.contact_forces, general.contact_forces),
                 (fixed.vehicle_accelerations, general.vehicle_accelerations)]:
        assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()       # (the truck's roll is round-off)


@pytest.mark.parametrize("batch", [1, 6])
def test_exact_several_vehicles_on_a_plate_deck(calls, modes_run, tmp_path, monkeypatch, batch):
    """Three vehicles at once (a two-axle truck with tyre dampers, a three-axle truck in the
    other lane on the deck at t = 0, an SDOF behind them) run the general version on their
    stacked state; it agrees with the reference for one member (contact sums in the step) and for
    a batch on one geometry (precomputed products, the quasi-static split)."""
    monkeypatch.setenv("VBIDENT_CACHE_DIR", str(tmp_path))
    slab = fe.slab_bridge(fe.SlabModel(modes=24, mesh=(12, 8))).with_damping(0.02)
    vehicles = [Vehicle("two_axle_3d", {"c_tyre_front": 2000.0, "c_tyre_rear": 4000.0}, speed=20.0, x0=-2.0,
                        y=2.0, label="a"),
                Vehicle("three_axle_3d", {}, speed=20.0, x0=2.0, y=6.0, label="b"),
                Vehicle("sdof", {"mass": 5750.0, "stiffness": 1.595e6, "damping": 2e3}, speed=20.0, x0=-9.0,
                        y=4.0, label="c")]
    sensors = [Sensor("S5", "displacement", 6.0, 4.0), Sensor("A", "acceleration", 4.0, 2.0),
               Sensor("E", "strain", 6.0, 6.0)]
    crossing = Crossing(slab, vehicles, sensors, iso8608_road(256e-6, seed=7), dt=2e-3, duration=0.9,
                        quasi_static_above=0.5)            # (the road's substeps make omega h small)
    values = np.linspace(0.7, 1.3, batch)[:, None] * np.array([17000.0, 5750.0])
    ours, ref, args = simulate_both(calls, crossing, values, [(1, "body_mass"), (2, "mass")])
    assert args[7:9] == (0, 0)                                               # the general version
    pre, split = args[6][0], args[6][4]
    assert pre == (batch > 1) and (split is not None) == (batch > 1)
    if split is not None:
        assert 0 < split[0].size < slab.n_modes                              # dynamic and quasi-static modes
        assert modes_run == [split[0].size]                                 # and the split ran
    assert_agree(ours, ref)


@pytest.fixture
def modes_run(monkeypatch):
    """The number of modes each compiled exact-kernel call loops over (fewer than the bridge's
    when the quasi-static split applies), the per-member and the lanes versions alike."""
    seen = []
    for module, name in ((integrate, "exact_version"), (integrate_lanes, "lanes_version")):
        version = getattr(module, name)

        def spying(nv, nc, _version=version):
            compiled = _version(nv, nc)

            def call(n, *args):
                seen.append(args[0][0].size)
                compiled(n, *args)
            call.dispatcher = compiled.dispatcher
            return call

        monkeypatch.setattr(module, name, spying)
    return seen


SPLIT_CASES = {
    # vehicle, its parameter and values; x0 < 0: enters mid-record, x0 > 0: on the bridge at t = 0
    "sdof entering": (Vehicle("sdof", {"mass": 5750.0, "stiffness": 1.595e6, "damping": 2e3}, speed=27.78, x0=-3.0),
                      "mass", 5750.0),
    "sdof on the deck at t = 0": (Vehicle("sdof", {"mass": 5750.0, "stiffness": 1.595e6, "damping": 2e3},
                                          speed=20.0, x0=7.0), "mass", 5750.0),
    "truck at the support, tyre dampers": (Vehicle("two_axle_3d", {"c_tyre_front": 2000.0, "c_tyre_rear": 4000.0},
                                                   speed=25.0, x0=0.0, y=0.5), "body_mass", 17000.0),
    "truck on the deck, leaving": (Vehicle("two_axle_3d", {}, speed=25.0, x0=12.0, y=0.5), "body_mass", 17000.0),
    "half car lifting off": (Vehicle("half_car", LIGHT_HALF_CAR, speed=35.0, x0=-10.0), "body_mass", 800.0),
}


@pytest.mark.parametrize("case", list(SPLIT_CASES))
def test_exact_quasi_static_split_equals_the_reference(calls, modes_run, case):
    """With a batch on one geometry the exact kernel runs its loops over the dynamic modes only
    and takes the quasi-static modes' free vibrations from per-geometry tables
    (``integrate.quasi_static_split``); the reference keeps every mode in its step. They agree to
    round-off: entering (kinks), on the deck at t = 0 (an initial free vibration), leaving,
    with tyre dampers (the velocity sums and Xq), on a class E road with lift-off."""
    vehicle, name, nominal = SPLIT_CASES[case]
    bridge = BeamBridge(**YY, modes=40, damping_ratio=0.02, bottom_fibre=0.5)
    sensors = [Sensor("d", "displacement", 12.5), Sensor("a", "acceleration", 10.0), Sensor("e", "strain", 9.0)]
    road = iso8608_road(4096e-6 if "lifting" in case else 256e-6, seed=3)
    crossing = Crossing(bridge, [vehicle], sensors, road, dt=1e-3, duration=1.0)
    values = np.linspace(0.7, 1.3, 6)[:, None] * nominal
    ours, ref, args = simulate_both(calls, crossing, values, [(0, name)])
    e = args[0][2][8]
    assert 10 <= np.sum(e > 0) < e.size                                     # quasi-static modes, and others
    assert modes_run == [np.sum(e == 0)]                                    # the split ran
    assert args[6][4][1].shape[-1] == np.sum(e == 0)         # the kernel's rows: the dynamic modes
    assert_agree(ours[:2], ref[:2])
    for a, b in zip(ours[2:], ref[2:]):     # vehicle DOFs: the trucks' roll on a beam is round-off
        assert np.abs(a - b).max() <= RTOL * np.abs(b).max()
    if "lifting" in case:
        assert (ours[1] == 0).any(axis=2).all()
    if "dampers" in case:
        assert args[6][4][8].shape[1:] == (args[1][0].shape[1], 4, 4)       # Xq: the dampers' term


def test_exact_quasi_static_split_with_an_overdamped_mode_among_them(calls, modes_run):
    """A mode damped beyond 1/sqrt(2) among the high ones is never quasi-static, so the dynamic
    modes are not the first ones: the split then works on copies of the geometry's rows
    (else on the full rows), with the same result."""
    zeta = np.full(40, 0.02)
    zeta[33] = 0.9
    bridge = BeamBridge(**YY, modes=40, damping_ratio=tuple(zeta), bottom_fibre=0.5)
    car = Vehicle("sdof", {"mass": 5750.0, "stiffness": 1.595e6, "damping": 2e3}, speed=27.78, x0=-3.0)
    sensors = [Sensor("d", "displacement", 12.5), Sensor("a", "acceleration", 10.0)]
    crossing = Crossing(bridge, [car], sensors, iso8608_road(256e-6, seed=3), dt=1e-3, duration=0.8)
    values = np.linspace(0.7, 1.3, 6)[:, None] * 5750.0
    ours, ref, args = simulate_both(calls, crossing, values, [(0, "mass")])
    e = args[0][2][8]
    dyn = np.flatnonzero(e == 0)
    assert 33 in dyn and dyn.size < 33 and modes_run == [dyn.size]
    assert args[6][4][1].shape[-1] == dyn.size                              # copies on the dynamic modes
    assert_agree(ours, ref)


def test_exact_quasi_static_split_falls_back_on_a_free_vibration_it_cannot_hold(calls, modes_run):
    """A member whose quasi-static modes start with a free vibration outside the split's initial
    basis runs every mode in the loop (and still agrees with the reference); without quasi-static
    modes there is no split at all."""
    bridge = BeamBridge(**YY, modes=40, damping_ratio=0.02, bottom_fibre=0.5)
    car = Vehicle("sdof", {"mass": 5750.0, "stiffness": 1.595e6, "damping": 2e3}, speed=27.78, x0=-3.0)
    crossing = Crossing(bridge, [car], [Sensor("d", "displacement", 12.5), Sensor("a", "acceleration", 10.0)],
                        dt=1e-3, duration=0.6)
    values = np.linspace(0.7, 1.3, 6)[:, None] * 5750.0
    crossing.simulate(values, names=[(0, "mass")])
    args = list(calls.pop("exact_kernel"))
    e = args[0][2][8]
    assert modes_run == [np.sum(e == 0)]
    xi0 = args[3][0].copy()
    xi0[2, e > 0] = 1e-6 * np.random.default_rng(1).standard_normal(np.sum(e > 0))  # one member rings
    args[3] = (xi0, *args[3][1:])
    outputs = [np.zeros_like(a) for a in args[-1]]
    fresh = [np.full_like(a, np.nan) for a in args[-1]]
    integrate.exact_kernel(*args[:-1], tuple(outputs))
    exact_reference(*args[:-1], tuple(fresh))
    assert modes_run[-1] == e.size                                          # no split
    assert_agree(outputs, fresh)
    assert np.abs(outputs[0][2] - outputs[0][1]).max() > 0                  # that member differs
    cb = integrate.modal_foh_coefficients(crossing.omega, crossing.zeta, 1e-3, np.inf)     # none quasi-static
    geo = args[1]
    assert integrate.quasi_static_split(cb, geo[0], geo[1], *geo[6:9], crossing.Ps, crossing.is_acc,
                                        crossing.zeta, 1, False) is None


# ============================================================================ RK4
def test_rk4_sdof_on_a_beam(calls):
    crossing, values, names = sdof_crossing("rk4")
    ours, ref, _ = simulate_both(calls, crossing, values, names)
    assert_agree(ours, ref)


def test_rk4_light_vehicle_lifting_off(calls):
    """The clamped forces of RK4 (F := max(F, 0) in the right-hand side) agree too."""
    crossing, values, names = lift_off_crossing("rk4")
    ours, ref, _ = simulate_both(calls, crossing, values, names)
    assert_agree(ours, ref)
    assert (ref[1] == 0.0).any(axis=2).all() and (ours[1] == 0.0).any(axis=2).all()


# ============================================================================ the active set itself
def test_reference_active_set_releases_and_solves_the_rest():
    """Two wheels, the second pulled off by the first: released with F = 0 exactly, the first
    then carries F0_1 / H_11; members of a batch are independent."""
    H = np.array([[[2.0, 0.5], [3.0, 1.0]]])
    F0 = np.array([[4.0, 1.0]])                  # full solve: F = (7, -20), the second is tensile
    F = _contact_forces(H, F0)
    assert F[0, 1] == 0.0 and F[0, 0] == pytest.approx(2.0)
    H2 = np.stack([np.eye(2) * 2.0, np.eye(2)])  # one member in full contact, one airborne
    F2 = _contact_forces(H2, np.array([[2.0, 4.0], [-1.0, -3.0]]))
    np.testing.assert_array_equal(F2, [[1.0, 2.0], [0.0, 0.0]])


def test_reference_active_set_solves_the_complementarity_problem(monkeypatch):
    """For H = I + (symmetric positive definite), a P-matrix like the condensed contact
    matrix, the lift-off conditions have one solution: F >= 0; a wheel in contact obeys its
    tyre law, F_j = F0_j - sum_l (H - I)_jl F_l; a released wheel's trial force
    F0_j - sum_{l != j} H_jl F_l is not compressive. Some members must release a wheel and
    put back another on the way (spied on through the active sets solved for)."""
    from vbident import integrate_reference
    rng = np.random.default_rng(0)
    B, nc = 2000, 3
    L = rng.standard_normal((B, nc, nc))
    H = np.eye(nc) + np.einsum("bij,bkj->bik", L, L)
    F0 = rng.standard_normal((B, nc))
    seen = []
    solve = integrate_reference._solve_on_active_set

    def spy(H_, F0_, active):
        seen.append(active.copy())
        return solve(H_, F0_, active)

    monkeypatch.setattr(integrate_reference, "_solve_on_active_set", spy)
    F = _contact_forces(H, F0)
    sets = np.stack(seen)                                                    # (passes, B, nc)
    assert np.any(~sets[:-1] & sets[1:])                                     # some wheels land again
    in_contact = sets[-1]
    law = F0 - np.einsum("bjl,bl->bj", H - np.eye(nc), F)
    trial = F0 - np.einsum("bjl,bl->bj", H * (1.0 - np.eye(nc)), F)
    assert F.min() >= 0.0
    np.testing.assert_allclose(F[in_contact], law[in_contact], rtol=1e-12, atol=1e-12)
    assert np.all(F[~in_contact] == 0.0) and np.all(trial[~in_contact] <= 1e-12)


@pytest.mark.parametrize("model", ["sdof", "two_axle_3d", "tractor_semitrailer"])
def test_condensed_static_equilibrium_equals_the_whole_system(model):
    """The bridge condensed out of the static equilibrium (an nv x nv solve per member) gives the
    same state and forces as the (m + nv) x (m + nv) system, for several wheels, a rough road
    under them and an inertial pitch load."""
    from vbident.interaction import stack_vehicles, static_equilibrium, static_equilibrium_full
    from vbident.vehicles import resolve_model

    spec, params = resolve_model(model, {"mass": 20000.0, "stiffness": 2e6, "damping": 0.0} if model == "sdof" else {})
    full = {n: np.full(3, float(params.get(n, d))) for n, d in spec.parameters.items()}
    veh = stack_vehicles([spec.assemble(full)])
    B, nc, nv = veh.A.shape
    rng = np.random.default_rng(4)
    m = 12
    omega = np.linspace(20.0, 900.0, m)
    N0 = rng.normal(size=(B, nc, m)) * 0.3
    r0 = rng.normal(size=(B, nc)) * 2e-3
    load0 = rng.normal(size=(B, nv)) * 100.0
    got, want = static_equilibrium(omega, veh, N0, r0, load0), static_equilibrium_full(omega, veh, N0, r0, load0)
    for a, b in zip(got, want):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12 * np.abs(b).max())
