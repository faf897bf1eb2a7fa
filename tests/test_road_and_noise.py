"""ISO 8608 road profiles (Eq. 9-10), measured profiles, and measurement noise (Section 4.8)."""

import numpy as np
import pytest
from scipy.signal import welch

from vbident import DataFileError, ProfileRoad, add_noise, iso8608_road
from vbident.road import ISO_CLASSES, PAPER_N0, iso8608_psd, roughness_of_class


def test_class_values_are_iso_geometric_means():
    assert roughness_of_class("A") == pytest.approx(16e-6)
    assert roughness_of_class("b") == pytest.approx(64e-6)
    assert roughness_of_class("H") == pytest.approx(262144e-6)
    assert roughness_of_class("good") == ISO_CLASSES["B"]
    assert roughness_of_class("poor") == ISO_CLASSES["D"]
    with pytest.raises(ValueError, match="unknown road class 'Z'.*allowed: A, B"):
        roughness_of_class("Z")


def test_variance_equals_band_limited_target():
    gd, n1, n2 = 256e-6, 0.01, 4.0
    road = iso8608_road(gd, seed=1, n_min=n1, n_max=n2)
    target = gd * 0.1**2 * (1 / n1 - 1 / n2)       # sigma^2 = Gd(n0) n0^2 (1/n1 - 1/n2)
    assert road.variance == pytest.approx(target, rel=1e-12)
    # the realised variance of a long stretch, averaged over seeds
    x = np.arange(0.0, 5000.0, 0.37)          # sampling does not bias the variance of cosines
    var = np.mean([np.var(iso8608_road(gd, seed=s, n_min=n1, n_max=n2).elevation(x)) for s in range(6)])
    assert var == pytest.approx(target, rel=0.05)


def test_spectrum_matches_target_psd():
    gd = 64e-6
    dx = 0.125                                             # Nyquist 4 cycle/m
    x = np.arange(0.0, 1500.0, dx)
    psds = []
    for seed in range(3):
        z = iso8608_road(gd, seed=seed, harmonics=4000).elevation(x)
        n, p = welch(z, fs=1 / dx, nperseg=1024)           # one-sided PSD in m^2/(cycle/m)
        psds.append(p)
    p = np.mean(psds, axis=0)
    band = (n > 0.05) & (n < 3.0)
    ratio = p[band] / iso8608_psd(n[band], gd)
    assert np.median(ratio) == pytest.approx(1.0, abs=0.05)
    assert np.all((ratio > 0.5) & (ratio < 1.6))


def test_paper_reference_wavenumber_is_converted():
    """The paper quotes Gd at n0 = 1/(2 pi) cycle/m; the same road at ISO's 0.1 cycle/m has
    Gd(0.1) = Gd(1/2pi) (1/(2 pi) / 0.1)^2 = 2.533 Gd(1/2pi)."""
    a = iso8608_road(20e-6, seed=3, n0=PAPER_N0)
    b = iso8608_road(20e-6 * (PAPER_N0 / 0.1) ** 2, seed=3)
    assert (PAPER_N0 / 0.1) ** 2 == pytest.approx(2.533, abs=1e-3)
    np.testing.assert_allclose(a.amplitudes, b.amplitudes, rtol=1e-13)


def test_same_seed_same_profile_and_slope_is_derivative():
    x = np.linspace(-20, 40, 3001)
    a, b, c = (iso8608_road(64e-6, seed=s).elevation(x) for s in (7, 7, 8))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    road = iso8608_road(64e-6, seed=7)
    h = 1e-5
    fd = (road.elevation(x + h) - road.elevation(x - h)) / (2 * h)
    np.testing.assert_allclose(road.slope(x), fd, atol=1e-7 * np.abs(fd).max() + 1e-9)


def test_measured_profile_csv(tmp_path):
    x = np.linspace(-10, 40, 501)
    z = 0.002 * np.sin(0.7 * x)
    p = tmp_path / "road.csv"
    np.savetxt(p, np.column_stack([x, z]), delimiter=",", header="x,elevation", comments="")
    road = ProfileRoad.from_csv(p)
    xq = np.linspace(-5, 35, 77)
    np.testing.assert_allclose(road.elevation(xq), 0.002 * np.sin(0.7 * xq), atol=1e-7)
    np.testing.assert_allclose(road.slope(xq), 0.0014 * np.cos(0.7 * xq), atol=1e-5)
    with pytest.raises(DataFileError, match=r"profile covers only x = -10.000 .. 40.000"):
        road.elevation([50.0])
    bad = tmp_path / "bad.csv"
    bad.write_text("pos,z\n0,0\n")
    with pytest.raises(DataFileError, match="header must be 'x,elevation'"):
        ProfileRoad.from_csv(bad)


def test_noise_is_level_times_rms_and_seeded():
    t = np.linspace(0, 1, 20001)
    clean = np.stack([np.sin(2 * np.pi * 3 * t), 1e-3 * np.cos(2 * np.pi * 5 * t) ** 2])
    noisy = add_noise(clean, 0.05, seed=11)
    assert np.array_equal(noisy, add_noise(clean, 0.05, seed=11))
    assert not np.array_equal(noisy, add_noise(clean, 0.05, seed=12))
    rms = np.sqrt(np.mean(clean**2, axis=1))
    rms_noise = np.sqrt(np.mean((noisy - clean) ** 2, axis=1))
    # 20001 samples: the sample RMS of N(0,1) is within 2 % of 1 with overwhelming probability
    np.testing.assert_allclose(rms_noise / rms, 0.05, rtol=0.02)
    with pytest.raises(ValueError, match="noise level must be >= 0"):
        add_noise(clean, -0.1, seed=1)


def test_tabulated_road_used_by_the_simulator_matches_the_exact_sum():
    road = iso8608_road(256e-6, seed=9)
    x = np.linspace(-25.0, 40.0, 9973)
    tab = road.tabulated(-25.0, 40.0)
    assert np.max(np.abs(tab.elevation(x) - road.elevation(x))) < 1e-8 * np.abs(road.elevation(x)).max()
    assert np.max(np.abs(tab.slope(x) - road.slope(x))) < 1e-5 * np.abs(road.slope(x)).max()
    assert road.tabulated(-20.0, 30.0) .spline is tab.spline            # cached, reused


def test_a_sensor_gain_scales_its_reading_and_is_validated():
    """``[[sensors]] gain``: the channel reads gain x the response (a sensor's calibration factor)."""
    from vbident import BeamBridge
    from vbident.sensors import Sensor
    from vbident.simulate import Crossing
    from vbident.vehicles import Vehicle
    beam = BeamBridge(length=20.0, youngs_modulus=3e10, second_moment=1.0, mass_per_length=1e4, modes=4,
                      damping_ratio=0.02, bottom_fibre=0.5)
    veh = [Vehicle("sdof", {"mass": 1e4, "stiffness": 1e6, "damping": 1e4}, speed=15.0)]
    plain = [Sensor("d", "displacement", 10.0), Sensor("e", "strain", 7.0)]
    gained = [Sensor("d", "displacement", 10.0, gain=1.05), Sensor("e", "strain", 7.0, gain=0.9)]
    a = Crossing(beam, veh, plain, dt=2e-3).simulate().responses[0]
    b = Crossing(beam, veh, gained, dt=2e-3).simulate().responses[0]
    assert np.allclose(b[0], 1.05 * a[0], rtol=1e-12, atol=0) and np.allclose(b[1], 0.9 * a[1], rtol=1e-12, atol=0)
    with pytest.raises(ValueError, match="gain must be > 0"):
        Sensor("d", "displacement", 1.0, gain=0.0)


def test_every_road_has_the_one_road_interface(tmp_path):
    """Road: elevation, slope, bandwidth and tabulated on every road class, so the simulator
    calls them without asking what it was given."""
    from vbident.interaction import contact_geometry
    from vbident.road import FeatureRoad, Road, RoadFeature, SmoothRoad
    from vbident import BeamBridge
    harmonic = iso8608_road(64e-6, seed=2)
    profile = ProfileRoad(np.linspace(-20.0, 60.0, 81), 1e-3 * np.sin(np.linspace(-20.0, 60.0, 81)))
    bump = RoadFeature("bump", x=5.0, height=0.01, length=1.0)
    roads = [SmoothRoad(), harmonic, profile, FeatureRoad(harmonic, [bump]), FeatureRoad(profile, [bump])]
    x = np.linspace(-5.0, 30.0, 701)
    for road in roads:
        assert isinstance(road, Road)
        tab = road.tabulated(-5.0, 30.0)
        assert isinstance(tab, Road) and isinstance(road.bandwidth, float)
        np.testing.assert_allclose(tab.elevation(x), road.elevation(x), atol=1e-9)
        np.testing.assert_allclose(tab.slope(x), road.slope(x), atol=1e-6)
    assert roads[0].tabulated(0.0, 1.0) is roads[0] and profile.tabulated(0.0, 1.0) is profile
    assert harmonic.tabulated(0.0, 1.0).bandwidth == harmonic.bandwidth == pytest.approx(4.0, rel=1e-2)
    assert roads[3].bandwidth == max(harmonic.bandwidth, 2.0)

    class Plain(Road):                       # a road of one's own: the base class's tabulated is itself
        def elevation(self, x):
            return 0.001 * np.asarray(x, dtype=float)

        def slope(self, x):
            return np.full_like(np.asarray(x, dtype=float), 0.001)

    plain = Plain()
    assert plain.tabulated(0.0, 10.0) is plain and plain.bandwidth == 0.0
    X = np.linspace(0.0, 25.0, 11)[None, :, None]
    geo = contact_geometry(BeamBridge(25.0, 2.87e9, 2.9, 2303.0, modes=2), FeatureRoad(plain, [bump]),
                           X, np.full_like(X, 10.0), np.zeros((1, 1)))
    np.testing.assert_allclose(geo.r[0, :, 0], 0.001 * X[0, :, 0] + bump.elevation(X[0, :, 0]))
    with pytest.raises(NotImplementedError):
        Road().elevation(0.0)
