"""Tests of vbi_kernels.bridge.roughness against closed forms, finite differences and spectra."""
import json
import math

import numpy as np
import pytest

from vbi_kernels.common.errors import ParameterError
from vbi_kernels.bridge.roughness import ISO8608, Harmonic, Profile, Smooth, make_roughness

TWO_PI = 2.0 * math.pi


def raises_field(field):
    """Context manager: a ParameterError whose field is ``field``."""
    class _Check:
        def __enter__(self):
            self._ctx = pytest.raises(ParameterError)
            self.info = self._ctx.__enter__()
            return self.info

        def __exit__(self, *exc):
            handled = self._ctx.__exit__(*exc)
            assert self.info.value.field == field, str(self.info.value)
            return handled
    return _Check()


def central(f, x, h):
    """Central differences of (r, r') of roughness f: estimates of (r', r'')."""
    rp, drp, _ = f(x + h)
    rm, drm, _ = f(x - h)
    return (rp - rm) / (2 * h), (drp - drm) / (2 * h)


# --------------------------------------------------------------------------- Smooth

def test_smooth_is_zero_and_shaped_like_x():
    x = np.linspace(0, 3, 6).reshape(2, 3)
    out = Smooth()(x)
    assert len(out) == 3       # r, r', r''
    for v in out:
        assert v.shape == (2, 3) and not v.any()
    assert [np.ndim(v) for v in Smooth()(1.0)] == [0, 0, 0]
    assert Smooth().describe() == {"kind": "none"}


# ------------------------------------------------------------------------- Harmonic

def test_harmonic_quarter_points_by_hand():
    d, lb = -0.002, 2.5
    k = TWO_PI / lb
    x = np.array([0, lb / 4, lb / 2, 3 * lb / 4, lb, 7 * lb / 2])
    r, dr, ddr = Harmonic(d, lb)(x)
    # r = (d/2)(1 - cos kx), r' = (d/2) k sin kx, r'' = (d/2) k^2 cos kx, evaluated by hand
    np.testing.assert_allclose(r, [0, d / 2, d, d / 2, 0, d], atol=1e-18)
    # (measured 2.2e-18: sin(7 pi) is 8.6e-16, not 0)
    np.testing.assert_allclose(dr, [0, d / 2 * k, 0, -d / 2 * k, 0, 0], atol=1e-17)
    np.testing.assert_allclose(ddr, [d / 2 * k**2, 0, -d / 2 * k**2, 0, d / 2 * k**2, -d / 2 * k**2],
                               atol=1e-17)


def test_harmonic_general_points_and_shapes():
    d, lb = 0.01, 0.7
    x = np.random.default_rng(4).uniform(-3, 30, (4, 5))
    r, dr, ddr = Harmonic(d, lb)(x)
    assert r.shape == dr.shape == ddr.shape == (4, 5)
    np.testing.assert_allclose(r, 0.005 - 0.005 * np.cos(TWO_PI * x / 0.7), rtol=1e-12, atol=1e-17)
    np.testing.assert_allclose(dr, 0.005 * (TWO_PI / 0.7) * np.sin(TWO_PI * x / 0.7), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(ddr, 0.005 * (TWO_PI / 0.7) ** 2 * np.cos(TWO_PI * x / 0.7), rtol=1e-12,
                               atol=1e-13)
    assert [(type(v), v.shape) for v in Harmonic(d, lb)(1.0)] == [(np.ndarray, ())] * 3


@pytest.mark.parametrize("kwargs, field", [
    (dict(depth=0.01, wavelength=0.0), "wavelength"),
    (dict(depth=0.01, wavelength=-2.0), "wavelength"),
    (dict(depth=float("nan"), wavelength=2.0), "depth"),
    (dict(depth="deep", wavelength=2.0), "depth"),
    (dict(depth=0.01, wavelength=float("inf")), "wavelength"),
])
def test_harmonic_rejects(kwargs, field):
    with raises_field(field):
        Harmonic(**kwargs)


def test_from_paper_numbers():
    h = Harmonic.from_paper(r_d=0.05, r_l=10, span=25.0, EI=5e10, weight=1.2e6)
    static = 1.2e6 * 25.0**3 / (48 * 5e10)          # 0.0078125 m, by hand
    assert h.wavelength == pytest.approx(2.5, rel=1e-15)
    assert h.depth == pytest.approx(-0.05 * static, rel=1e-15)
    assert h.depth == pytest.approx(-3.90625e-4, rel=1e-15)
    # ten waves per span: ten dips of depth d, zero at both ends
    x = np.linspace(0, 25, 25001)
    r = h(x)[0]
    interior = r[1:-1]
    dips = np.flatnonzero((interior < r[:-2]) & (interior < r[2:]))
    assert dips.size == 10
    np.testing.assert_allclose(r[dips + 1], h.depth, rtol=1e-14)
    assert abs(r[0]) < 1e-18 and abs(r[-1]) < 1e-18


@pytest.mark.parametrize("name, value", [("r_l", 0), ("span", -1), ("EI", 0), ("weight", float("nan")),
                                         ("r_d", None)])
def test_from_paper_rejects(name, value):
    args = dict(r_d=0.05, r_l=10, span=25.0, EI=5e10, weight=1.2e6)
    args[name] = value
    with raises_field(name):
        Harmonic.from_paper(**args)


# -------------------------------------------------------------------------- ISO8608

GD0_A = 16e-6


@pytest.fixture(scope="module")
def long_road():
    """Class C, 4 km sampled every 0.04 m (Nyquist 12.5 cycles/m > n_max = 10)."""
    iso = ISO8608("C", seed=1)
    dx = 0.04
    x = np.arange(0, 4000, dx)
    return iso, x, dx, iso(x)[0]


def test_iso_variance_matches_psd_integral(long_road):
    iso, _, _, r = long_road
    # ∫ G_d(n0) (n/n0)^-2 dn over [0.01, 10] = G_d(n0) n0^2 (1/0.01 - 1/10)
    expected = 256e-6 * 0.1**2 * (1 / 0.01 - 1 / 10)
    assert iso.variance == pytest.approx(expected, rel=1e-14)
    # the waves' amplitudes are the band powers' (only the phases are random): over 4 km the
    # sample variance and mean miss them by the cross terms only (measured 9.7e-4 and 2.8e-4)
    assert np.var(r) == pytest.approx(expected, rel=5e-3)
    assert abs(np.mean(r)) < 2e-3 * math.sqrt(expected)


def test_iso_periodogram_follows_inverse_square(long_road):
    _, x, dx, r = long_road
    w = np.hanning(x.size)
    spectrum = np.fft.rfft(w * r) * dx
    n = np.fft.rfftfreq(x.size, dx)
    psd = 2 * np.abs(spectrum) ** 2 / (dx * np.sum(w**2))       # one-sided, m^3
    edges = 0.1 * 2.0 ** np.arange(7)                              # 0.1 .. 6.4 cycles/m
    centres, levels = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        band = (n >= a) & (n < b)
        centres.append(math.sqrt(a * b))
        levels.append(psd[band].mean())
    centres, levels = np.array(centres), np.array(levels)
    # for an n^-2 law the mean over [a, 2a] equals the value at the geometric centre
    truth = 256e-6 * (centres / 0.1) ** -2
    np.testing.assert_allclose(levels, truth, rtol=0.01)          # measured 2.6e-3
    slope = np.polyfit(np.log(centres), np.log(levels), 1)[0]
    assert slope == pytest.approx(-2.0, abs=2e-3)                 # measured 3.6e-4


def test_iso_fast_evaluation_equals_direct_spectral_sum():
    # r = Σ sqrt(2 P_i) cos(2π n_i x + φ_i), P_i the band power, φ_i from default_rng(seed)
    n_min, n_max, N, seed = 0.05, 4.0, 37, 11
    iso = ISO8608("D", seed=seed, n_min=n_min, n_max=n_max, n_waves=N)
    edges = np.linspace(n_min, n_max, N + 1)
    n = 0.5 * (edges[1:] + edges[:-1])
    amp = np.sqrt(2 * 1024e-6 * 0.01 * (1 / edges[:-1] - 1 / edges[1:]))
    phi = np.random.default_rng(seed).uniform(0, TWO_PI, N)
    x = np.linspace(-5, 60, 41)
    arg = TWO_PI * np.outer(x, n) + phi
    r, dr, ddr = iso(x)
    # round-off of 37-term sums of size 0.025, 0.13, 1.3 (measured 6.3e-16, 6.1e-15, 1.6e-13)
    np.testing.assert_allclose(r, np.cos(arg) @ amp, rtol=0, atol=6e-15)
    np.testing.assert_allclose(dr, -np.sin(arg) @ (amp * TWO_PI * n), rtol=0, atol=6e-14)
    np.testing.assert_allclose(ddr, -np.cos(arg) @ (amp * (TWO_PI * n) ** 2), rtol=0, atol=2e-12)


def test_iso_derivatives_by_finite_differences():
    iso = ISO8608("E", seed=3)
    x = np.random.default_rng(0).uniform(0, 50, 200)
    _, dr, ddr = iso(x)
    fd1, fd2 = central(iso, x, 1e-4)
    # truncation h^2/6 r''' is ~1e-5 of the rms slope here; 1e-4 catches any real error
    np.testing.assert_allclose(fd1, dr, rtol=0, atol=1e-4 * np.sqrt(np.mean(dr**2)))
    np.testing.assert_allclose(fd2, ddr, rtol=0, atol=1e-4 * np.sqrt(np.mean(ddr**2)))


def test_iso_seeds_reproduce_and_differ():
    x = np.linspace(0, 100, 500)
    a, b, c = (ISO8608("B", seed=s)(x)[0] for s in (5, 5, 6))
    np.testing.assert_array_equal(a, b)
    assert abs(np.corrcoef(a, c)[0, 1]) < 0.5
    assert ISO8608("B", seed=5) == ISO8608("b", seed=5)


def test_iso_class_scaling():
    x = np.linspace(0, 30, 50)
    a, c, h = (ISO8608(k, seed=2)(x) for k in ("A", "C", "H"))
    for va, vc, vh in zip(a, c, h):
        np.testing.assert_allclose(vc, 4 * va, rtol=1e-15, atol=0)     # sqrt(256/16) (measured: exact)
        np.testing.assert_allclose(vh, 128 * va, rtol=1e-15, atol=0)   # sqrt(262144/16)
    # Gd0 overrides the class value (m^3)
    b = ISO8608("B", seed=2)(x)[0]
    np.testing.assert_allclose(ISO8608("A", seed=2, Gd0=64e-6)(x)[0], b, rtol=1e-15, atol=0)
    assert ISO8608("A").variance == pytest.approx(GD0_A * 0.01 * (100 - 0.1), rel=1e-14)


def test_iso_shapes_and_describe():
    iso = ISO8608("C", seed=9, n_waves=50)
    assert [v.shape for v in iso(2.0)] == [()] * 3
    assert [v.shape for v in iso(np.ones((3, 2)))] == [(3, 2)] * 3
    d = iso.describe()
    json.dumps(d)
    assert make_roughness(**d) == iso


@pytest.mark.parametrize("kwargs, field", [
    (dict(road_class="Z"), "road_class"),
    (dict(road_class=3), "road_class"),
    (dict(road_class="C", seed=-1), "seed"),
    (dict(road_class="C", seed=1.5), "seed"),
    (dict(road_class="C", n_min=0.0), "n_min"),
    (dict(road_class="C", n_min=1.0, n_max=1.0), "n_max"),
    (dict(road_class="C", n_waves=0), "n_waves"),
    (dict(road_class="C", n_waves=True), "n_waves"),
    (dict(road_class="C", Gd0=-1e-6), "Gd0"),
])
def test_iso_rejects(kwargs, field):
    with raises_field(field):
        ISO8608(**kwargs)


@pytest.mark.parametrize("rough", [Harmonic(0.01, 2.0), ISO8608("A", n_waves=10), Smooth()])
def test_non_finite_positions_rejected(rough):
    with raises_field("x"):
        rough(np.array([1.0, np.nan]))
    with raises_field("x"):
        rough("here")


# -------------------------------------------------------------------------- Profile

def truth(x):
    """A smooth test profile (m) with its first two derivatives."""
    a, la, b, lb = 0.004, 10.0, 0.002, 4.0
    ka, kb = TWO_PI / la, TWO_PI / lb
    return (a * np.sin(ka * x) + b * np.cos(kb * x),
            a * ka * np.cos(ka * x) - b * kb * np.sin(kb * x),
            -a * ka**2 * np.sin(ka * x) - b * kb**2 * np.cos(kb * x))


XP = np.arange(0, 40.0001, 0.05)


@pytest.fixture(scope="module")
def noisy_profile():
    noisy = truth(XP)[0] + np.random.default_rng(7).normal(0, 1e-6, XP.size)   # 1 µm noise
    return Profile(XP, noisy)


def _relative_errors(profile, x):
    """Max errors of (r, r', r'') relative to the truth's max, and the rms error of r''."""
    got, exact = profile(x), truth(x)
    worst = [np.max(np.abs(g - e)) / np.max(np.abs(e)) for g, e in zip(got, exact)]
    return worst, np.sqrt(np.mean((got[2] - exact[2]) ** 2) / np.mean(exact[2] ** 2))


def test_profile_recovers_smooth_function(noisy_profile):
    x = np.linspace(3, 37, 500)     # away from the ends, where the spline's r'' -> 0
    (er, edr, eddr), rms = _relative_errors(Profile(XP, truth(XP)[0]), x)
    assert er < 3e-6 and edr < 1e-5 and eddr < 2e-3          # exact samples (measured 6.5e-7, 2.4e-6, 3.9e-4)
    (er, edr, eddr), rms = _relative_errors(noisy_profile, x)
    # GCV trades bias against noise for r, not r'': r'' is the hardest to get back
    assert er < 2e-3 and edr < 0.02 and eddr < 0.2 and rms < 0.1


def test_profile_derivatives_by_finite_differences(noisy_profile):
    x = np.random.default_rng(1).uniform(0.1, 39.9, 200)
    _, dr, ddr = noisy_profile(x)
    fd1, fd2 = central(noisy_profile, x, 1e-5)
    # a cubic spline: h^2 r^(3)/6 and round-off only (measured 2.4e-10 and 3.2e-10 of the max)
    np.testing.assert_allclose(fd1, dr, rtol=0, atol=5e-9 * np.max(np.abs(dr)))
    np.testing.assert_allclose(fd2, ddr, rtol=0, atol=5e-9 * np.max(np.abs(ddr)))


def test_profile_range(noisy_profile):
    p = noisy_profile
    assert [v.shape for v in p(40.0)] == [()] * 3
    for bad in (-0.01, 40.01, [1.0, 45.0]):
        with raises_field("x"):
            p(bad)
    assert p.covers(0, 40) and p.covers(10, 20) and not p.covers(-1, 10) and not p.covers(0, 41)
    p.check_covers(40.0)
    with raises_field("profile"):
        p.check_covers(41.0)
    with raises_field("length"):
        p.check_covers(-1.0)


def test_profile_smoothing_zero_interpolates():
    xs = np.array([0.0, 1.0, 2.5, 3.0, 4.0, 6.0])
    rs = np.array([0.0, 1e-3, -2e-3, 5e-4, 0.0, 1e-3])
    np.testing.assert_allclose(Profile(xs, rs, smoothing=0.0)(xs)[0], rs, rtol=0, atol=1e-18)  # a few ulps
    # a large lam tends to the least-squares straight line (measured 3.2e-9 from it, r'' 2e-9)
    slope, intercept = np.polyfit(xs, rs, 1)
    stiff = Profile(xs, rs, smoothing=1e6)(xs)
    np.testing.assert_allclose(stiff[0], slope * xs + intercept, rtol=0, atol=1e-8)
    np.testing.assert_allclose(stiff[1], slope, rtol=0, atol=1e-8)
    assert np.max(np.abs(stiff[2])) < 1e-8


@pytest.mark.parametrize("x, r, smoothing, field", [
    (np.zeros((5, 2)), np.zeros((5, 2)), None, "profile.x"),
    ("abc", np.zeros(5), None, "profile.x"),
    (np.arange(5.0), np.zeros(6), None, "profile.r"),
    (np.arange(4.0), np.zeros(4), None, "profile.x"),
    (np.array([0, 1, 1, 2, 3.0]), np.zeros(5), None, "profile.x"),
    (np.array([0, 2, 1, 3, 4.0]), np.zeros(5), None, "profile.x"),
    (np.arange(5.0), np.array([0, 0, np.inf, 0, 0]), None, "profile.r"),
    (np.arange(5.0), np.zeros(5), -1.0, "profile.smoothing"),
])
def test_profile_rejects(x, r, smoothing, field):
    with raises_field(field):
        Profile(x, r, smoothing)


def _write(tmp_path, text, name="p.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


XS = np.linspace(0, 10, 11)
RS = 1e-3 * np.sin(XS)
PAIRS = [(repr(float(a)), repr(float(b))) for a, b in zip(XS, RS)]   # round-trip exact


@pytest.mark.parametrize("text", [
    "x,r\n" + "".join(f"{a},{b}\n" for a, b in PAIRS),
    "".join(f"{a}, {b}\n" for a, b in PAIRS),
    "# measured\nx (m)  r (m)\n\n" + "".join(f"{a}\t {b}\n" for a, b in PAIRS),
])
def test_profile_csv_parsing(tmp_path, text):
    path = _write(tmp_path, text)
    p = Profile.from_csv(path, smoothing=0.0)
    np.testing.assert_array_equal(p.x, XS)
    np.testing.assert_array_equal(p.r, RS)
    q = Profile(XS, RS, smoothing=0.0)
    x = np.linspace(0, 10, 33)
    for a, b in zip(p(x), q(x)):
        np.testing.assert_array_equal(a, b)
    d = p.describe()
    assert d == {"kind": "profile", "path": str(path), "smoothing": 0.0}
    assert np.array_equal(make_roughness(**d)(x)[0], p(x)[0])


GOOD = "".join(f"{a},{b}\n" for a, b in zip(range(6), [0, 1e-3, 0, -1e-3, 0, 1e-3]))


@pytest.mark.parametrize("text, hint", [
    ("", "no data"),
    ("\n  \n", "no data"),
    ("x,r\n", "no data"),
    ("x,r\n0,0\n1,abc\n2,0\n3,0\n4,0\n", "line 3"),
    ("0,0\n1,0\nx,r\n2,0\n3,0\n4,0\n", "line 3"),
    ("0,0,0\n1,0,0\n2,0,0\n3,0,0\n4,0,0\n", "line 1"),
    ("x,r\n0,0\n1,0\n2,0\n3,0\n", "at least 5"),
    ("0,0\n1,0\n3,0\n2,0\n4,0\n5,0\n", "line 4"),
    ("0,0\n1,0\n1,0\n2,0\n4,0\n5,0\n", "line 3"),
    ("0,0\n1,0\n2,nan\n3,0\n4,0\n", "line 3"),
    ("0,0\n1,0\n2,0\ninf,0\n4,0\n", "line 4"),
    ("0,0\n1,0\n2,1e999\n3,0\n4,0\n", "line 3"),
])
def test_profile_csv_bad_files(tmp_path, text, hint):
    path = _write(tmp_path, text)
    with raises_field("profile") as info:
        Profile.from_csv(path)
    assert info.value.value == str(path)
    assert hint in info.value.reason


def test_profile_csv_unreadable(tmp_path):
    for path in (tmp_path / "missing.csv", tmp_path):
        with raises_field("profile") as info:
            Profile.from_csv(path)
        assert info.value.value == str(path)
    binary = tmp_path / "binary.csv"
    binary.write_bytes(b"\xff\xfe\x00\x81\x00")
    with raises_field("profile"):
        Profile.from_csv(binary)
    assert Profile.from_csv(_write(tmp_path, GOOD)).x.size == 6


# -------------------------------------------------------------------- make_roughness

def test_make_roughness_kinds_round_trip():
    x = np.linspace(0, 25, 17)
    objects = [
        make_roughness("none"),
        make_roughness("harmonic", depth=-0.001, wavelength=2.5),
        make_roughness("paper", r_d=0.05, r_l=10, span=25.0, EI=5e10, weight=1.2e6),
        make_roughness("ISO8608", road_class="c", seed=4, n_waves=100),
        make_roughness("profile", x=np.linspace(-1, 26, 28), r=np.cos(np.linspace(-1, 26, 28)) * 1e-3),
    ]
    assert isinstance(objects[0], Smooth)
    assert objects[2] == Harmonic(-3.90625e-4, 2.5)
    for obj in objects:
        d = obj.describe()
        json.dumps(d)
        again = make_roughness(**d)
        for a, b in zip(obj(x), again(x)):
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("kind, params, field", [
    ("bumpy", {}, "roughness.kind"),
    (None, {}, "roughness.kind"),
    ("none", dict(depth=1.0), "roughness.depth"),
    ("harmonic", dict(depth=0.001, wavelength=2.0, phase=0.1), "roughness.phase"),
    ("harmonic", dict(depth=0.001), "roughness.wavelength"),
    ("harmonic", dict(depth=0.001, wavelength=-2.0), "roughness.wavelength"),
    ("paper", dict(r_d=0.05, r_l=10, span=25.0, weight=1.2e6), "roughness.EI"),
    ("paper", dict(r_d=0.05, r_l=10, span=25.0, EI=0.0, weight=1.2e6), "roughness.EI"),
    ("iso8608", dict(seed=1), "roughness.road_class"),
    ("iso8608", dict(road_class="Q"), "roughness.road_class"),
    ("iso8608", dict(road_class="A", n_wave=10), "roughness.n_wave"),
    ("profile", {}, "roughness.x"),
    ("profile", dict(path="a.csv", x=[1.0]), "roughness.path"),
    ("profile", dict(path="/nonexistent/a.csv"), "profile"),
])
def test_make_roughness_rejects(kind, params, field):
    with raises_field(field):
        make_roughness(kind, **params)


# ------------------------------------------------ the declaration and the FMU translation

def test_declared_parameters_are_the_constructors_and_the_front_ends_names():
    import dataclasses
    import inspect

    from vbi_kernels.bridge.roughness import FMU_KINDS, FMU_PARAMETERS, ROUGHNESS_KINDS

    assert FMU_KINDS == ("none", "harmonic", "iso8608", "profile")
    assert [p.fmu for p in FMU_PARAMETERS] == ["rough_depth", "rough_wavelength", "rough_class", "rough_seed",
                                               "rough_n_min", "rough_n_max", "rough_n_waves", "rough_profile",
                                               "rough_smoothing"]
    keys = {name: tuple(p.key for p in kind.parameters if p.key) for name, kind in ROUGHNESS_KINDS.items()}
    assert keys == {"none": (), "harmonic": ("depth", "wavelength"), "paper": ("r_d", "r_l", "span", "EI", "weight"),
                    "iso8608": ("class", "seed", "n_min", "n_max", "n_waves", "Gd0"), "profile": ("path", "smoothing")}
    for name, kind in ROUGHNESS_KINDS.items():
        signature = inspect.signature(kind.build)
        assert tuple(signature.parameters) == kind.names, name
        for p in kind.parameters:
            default = signature.parameters[p.name].default
            assert p.required == (default is inspect.Parameter.empty), (name, p.name)
            if p.nullable:
                assert default is None, (name, p.name)
            elif not p.required:             # the FMU's start value is the constructor's default
                assert p.default == default and type(p.default) is p.type, (name, p.name)
    assert {f.name for f in dataclasses.fields(ISO8608) if f.init} == set(ROUGHNESS_KINDS["iso8608"].names)


@pytest.mark.parametrize("rough", [Smooth(), Harmonic(-4e-4, 2.5), ISO8608("C", seed=7, n_min=0.05, n_waves=300)],
                         ids=["none", "harmonic", "iso8608"])
def test_fmu_values_round_trip(rough):
    from vbi_kernels.bridge.roughness import FMU_PARAMETERS, fmu_roughness, fmu_values

    values = fmu_values(rough)
    assert values["roughness"] == rough.describe()["kind"]
    starts = {p.fmu: p.default for p in FMU_PARAMETERS}
    assert make_roughness(**rough.describe()) == fmu_roughness(values["roughness"], {**starts, **values})


def test_fmu_values_of_a_profile_file_and_what_the_fmu_cannot_take(tmp_path):
    from vbi_kernels.bridge.roughness import FMU_PARAMETERS, fmu_roughness, fmu_values

    path = _write(tmp_path, GOOD)
    starts = {p.fmu: p.default for p in FMU_PARAMETERS}
    assert fmu_values(Profile.from_csv(path)) == dict(roughness="profile", rough_profile=str(path), rough_smoothing=-1.0)
    again = fmu_roughness("profile", {**starts, **fmu_values(Profile.from_csv(path, 0.5))})
    assert again.source == str(path) and again.smoothing == 0.5
    with raises_field("roughness.Gd0"):
        fmu_values(ISO8608("C", Gd0=1e-5))
    with raises_field("roughness"):
        fmu_values(Profile(np.arange(6.0), np.zeros(6)))             # samples, no file
    with raises_field("roughness"):
        fmu_values(lambda x: (0 * x, 0 * x, 0 * x))                  # a custom one: no describe()


@pytest.mark.parametrize("kind, values, field", [
    ("bumpy", {}, "roughness"),
    ("paper", {}, "roughness"),                                   # a scenario-file form only
    ("harmonic", dict(rough_wavelength=0.0), "rough_wavelength"),
    ("iso8608", dict(rough_class="Z"), "rough_class"),
    ("iso8608", dict(rough_seed=-1), "rough_seed"),
    ("iso8608", dict(rough_n_waves=1.5), "rough_n_waves"),
    ("profile", {}, "rough_profile"),
    ("profile", dict(rough_profile="/nonexistent/a.csv"), "rough_profile"),
])
def test_fmu_roughness_names_the_fmu_parameter(kind, values, field):
    from vbi_kernels.bridge.roughness import FMU_PARAMETERS, fmu_roughness

    with raises_field(field):
        fmu_roughness(kind, {**{p.fmu: p.default for p in FMU_PARAMETERS}, **values})


def test_fmu_roughness_smoothing_and_coverage(tmp_path):
    from vbi_kernels.bridge.roughness import FMU_PARAMETERS, fmu_roughness

    starts = {p.fmu: p.default for p in FMU_PARAMETERS}
    path = _write(tmp_path, GOOD)
    gcv = fmu_roughness(" Profile ", {**starts, "rough_profile": f" {path} "})
    assert gcv.smoothing is None and gcv.source == str(path)
    with raises_field("rough_smoothing"):
        fmu_roughness("profile", {**starts, "rough_profile": str(path), "rough_smoothing": float("nan")})
    with raises_field("rough_profile") as info:
        fmu_roughness("profile", {**starts, "rough_profile": str(path)}, length=gcv.x[-1] + 1.0)
    assert "not the whole bridge" in info.value.reason
