"""The exact kernel's lanes version (vbident.integrate_lanes) against the plain-numpy reference
and against the per-member version, on the prepared inputs of real crossings.

The SDOF's identification batches run in lanes by default; the cases here add what those do not
reach: several geometries in one batch, a batch that does not fill its chunks, lift-off of one
lane while the others stay on the road, and -- with the lane sizes widened to the half car --
several wheels (the lanes' elimination and its active-set fallback), tyre dampers and braking."""

import numba
import numpy as np
import pytest

from tests.test_kernel_reference import LIGHT_HALF_CAR, YY, assert_agree, simulate_both
from tests.test_kernel_reference import calls as calls  # noqa: F401 (fixtures)
from tests.test_kernel_reference import modes_run as modes_run  # noqa: F401
from vbident import BeamBridge, Crossing, Sensor, Vehicle, integrate, integrate_lanes, iso8608_road
from vbident.integrate_reference import exact_reference

SENSORS = [Sensor("d", "displacement", 12.5), Sensor("a", "acceleration", 10.0), Sensor("e", "strain", 9.0)]
SDOF = {"mass": 5750.0, "stiffness": 1.595e6, "damping": 2e3}


@pytest.fixture
def lanes_calls(monkeypatch):
    """The member index arrays (``mem``) of every lanes-kernel call."""
    seen = []
    version = integrate_lanes.lanes_version

    def spying(nv, nc):
        compiled = version(nv, nc)

        def call(n, *args):
            seen.append(args[8].copy())
            compiled(n, *args)
        call.dispatcher = compiled.dispatcher
        return call

    monkeypatch.setattr(integrate_lanes, "lanes_version", spying)
    return seen


def per_member(crossing, values, names, monkeypatch, record_states=True):
    """The same simulation through the per-member kernel (lanes off)."""
    with monkeypatch.context() as m:
        m.setattr(integrate_lanes, "LANES", 0)
        return crossing.simulate(values, names=names, record_states=record_states)


def assert_close(res, other, rtol=1e-12):
    for a, b in [(res.responses, other.responses), (res.contact_forces, other.contact_forces)]:
        assert np.abs(a - b).max() <= rtol * np.abs(b).max()


@pytest.mark.parametrize("record_states", [True, False])
def test_lanes_two_geometries_and_a_partly_filled_chunk(calls, lanes_calls, monkeypatch, record_states):
    """Eleven SDOF members on two speeds (two geometries) in chunks of at most 4 lanes: each
    chunk holds members of one geometry, the spare lanes repeat its last member, and every member
    agrees with the reference and with the per-member kernel."""
    monkeypatch.setattr(integrate_lanes, "LANES", 4)
    bridge = BeamBridge(**YY, modes=30, damping_ratio=0.02, bottom_fibre=0.5)
    crossing = Crossing(bridge, [Vehicle("sdof", SDOF, speed=25.0, x0=-3.0)], SENSORS,
                        iso8608_road(256e-6, seed=3), dt=1e-3, duration=1.0)
    speeds = np.where(np.arange(11) % 3 == 0, 20.0, 25.0)
    values = np.column_stack([np.linspace(0.7, 1.3, 11) * 5750.0, speeds])
    names = [(0, "mass"), (0, "speed")]
    ours, ref, args = simulate_both(calls, crossing, values, names, record_states=record_states)
    assert args[6][0] and args[6][4] is not None                            # precomputed, split
    (mem,) = lanes_calls
    gidx = args[1][5]
    assert sorted(set(mem.ravel())) == list(range(11))                      # every member, once a lane
    assert all(np.unique(gidx[row]).size == 1 for row in mem)               # one geometry per chunk
    assert (mem[:, -1] == mem[:, -2]).any()                                 # and padding
    assert_agree(ours, ref)
    lanes = crossing.simulate(values, names=names, record_states=record_states)
    calls.clear()
    assert_close(lanes, per_member(crossing, values, names, monkeypatch, record_states))


def test_lanes_one_lane_lifts_off_while_the_others_stay(calls, lanes_calls, monkeypatch):
    """A class E road and a light, stiff SDOF: the lightest members leave the road (F = 0 for
    some steps), the heaviest do not, in the same chunk; each lane as the reference."""
    bridge = BeamBridge(**YY, modes=20, damping_ratio=0.02)
    car = Vehicle("sdof", {"mass": 300.0, "stiffness": 2e6, "damping": 300.0}, speed=30.0, x0=-5.0)
    crossing = Crossing(bridge, [car], SENSORS[:2], iso8608_road(16384e-6, seed=5), dt=5e-4, duration=1.0)
    values = np.array([[300.0], [600.0], [2000.0], [30000.0], [60000.0], [120000.0]])
    ours, ref, args = simulate_both(calls, crossing, values, [(0, "mass")])
    assert len(lanes_calls) == 1
    F = ours[1][:, 0]
    air = F == 0
    assert air[0].any() and not air[-1].any()                               # lift-off in one lane only
    assert_agree(ours, ref)


def test_lanes_several_wheels_with_dampers_braking_and_lift_off(calls, lanes_calls, modes_run, monkeypatch):
    """The half car (4 DOFs, 2 wheels, tyre dampers), braking on a class E road, run in lanes
    with its sizes added to the fixed and the lane sizes: the lanes' elimination without
    pivoting, its per-lane active-set fallback when a wheel leaves the road, the dampers' sums
    and the pitch load of braking, against the reference."""
    monkeypatch.setattr(integrate, "FIXED_SIZES", integrate.FIXED_SIZES | {(4, 2)})
    monkeypatch.setattr(integrate_lanes, "LANE_SIZES", integrate_lanes.LANE_SIZES | {(4, 2)})
    bridge = BeamBridge(**YY, modes=30, damping_ratio=0.02, bottom_fibre=0.5)
    car = Vehicle("half_car", LIGHT_HALF_CAR, speed=35.0, x0=-10.0, acceleration=-2.0)
    crossing = Crossing(bridge, [car], SENSORS, iso8608_road(4096e-6, seed=3), dt=5e-4, duration=0.9)
    values = np.linspace(0.7, 1.3, 9)[:, None] * 800.0
    ours, ref, args = simulate_both(calls, crossing, values, [(0, "body_mass")])
    assert args[7:9] == (4, 2) and len(lanes_calls) == 1
    assert args[5][2]                                                       # accelerating
    assert (ours[1] == 0).any(axis=2).all()                                 # every member lifts off
    assert modes_run and modes_run[0] < 30                                  # the split ran in lanes
    assert_agree(ours, ref)


def test_lanes_results_do_not_depend_on_the_threads(monkeypatch):
    """The lane count follows the threads (lane_count), the numbers must not: the same batch on
    one and on two threads, to the bit."""
    bridge = BeamBridge(**YY, modes=30, damping_ratio=0.02, bottom_fibre=0.5)
    crossing = Crossing(bridge, [Vehicle("sdof", SDOF, speed=25.0, x0=-3.0)], SENSORS,
                        iso8608_road(256e-6, seed=3), dt=1e-3, duration=1.0)
    values = np.linspace(0.7, 1.3, 41)[:, None] * 5750.0
    threads = numba.get_num_threads()
    out = {}
    try:
        for n in sorted({1, numba.config.NUMBA_NUM_THREADS}):
            numba.set_num_threads(n)
            out[n] = crossing.simulate(values, names=[(0, "mass")], record_states=False)
    finally:
        numba.set_num_threads(threads)
    first, *rest = out.values()
    for other in rest:
        assert np.array_equal(first.responses, other.responses)
        assert np.array_equal(first.contact_forces, other.contact_forces)
    assert integrate_lanes.lane_count(41, 1, 128) != integrate_lanes.lane_count(41, 2, 128)


def test_lane_count_chunks_and_when_lanes_apply():
    """Chunks: a multiple of the threads, members spread evenly, widths rounded up to the vector
    body (32) from 8 up; lanes only for the lane sizes, precomputed products and few modes."""
    lc = integrate_lanes.lane_count
    assert lc(200, 2, 128) == 128 and lc(200, 1, 256) == 224 and lc(200, 2, 32) == 32
    assert lc(12, 2, 128) == 6 and lc(23, 2, 128) == 32 and lc(1, 2, 128) == 1 and lc(40, 2, 128) == 32
    applies = integrate_lanes.applies
    assert applies(True, 1, 1, 10) and applies(True, 1, 1) and applies(True, 1, 1, integrate_lanes.LANE_MODES)
    assert not applies(True, 1, 1, integrate_lanes.LANE_MODES + 1)         # the demo's slab: 50 modes
    assert not applies(False, 1, 1, 10) and not applies(True, 7, 4, 10) and not applies(True, 0, 0, 10)
    for batch in (1, 5, 12, 23, 200, 401):
        for threads in (1, 2, 3):
            lanes = lc(batch, threads, 64)
            mem = integrate_lanes.chunks(np.zeros(batch, dtype=np.int64), lanes)
            assert mem.shape[1] == lanes and np.array_equal(np.unique(mem), np.arange(batch))
            assert mem.shape[0] <= threads * -(-batch // (threads * 64))


def test_exact_reference_on_lanes_inputs_is_not_trivially_equal(calls):
    """The agreement tests above can fail: a wrong lane (one member's mass changed in the
    recorded inputs) is seen by the reference."""
    bridge = BeamBridge(**YY, modes=20, damping_ratio=0.02)
    crossing = Crossing(bridge, [Vehicle("sdof", SDOF, speed=25.0, x0=-3.0)], SENSORS[:1], dt=1e-3, duration=0.6)
    values = np.linspace(0.7, 1.3, 8)[:, None] * 5750.0
    res = crossing.simulate(values, names=[(0, "mass")], record_states=False)
    args = list(calls.pop("exact_kernel"))
    veh = list(args[2])
    veh[14] = veh[14].copy()
    veh[14][3] *= 1.01                                                      # member 3's tyre stiffness
    args[2] = tuple(veh)
    fresh = [np.full_like(a, np.nan) for a in args[-1]]
    exact_reference(*args[:-1], tuple(fresh))
    diff = np.abs(fresh[0] - res.responses).max(axis=(1, 2)) / np.abs(res.responses).max()
    assert diff[3] > 1e-4 and np.delete(diff, 3).max() < 1e-10
