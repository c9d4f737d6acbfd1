"""Frequency responses: block algebra, the paper's Eq. (5)-(8), branches, validation."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fosp_utils.models import (
    Design,
    Plant,
    equivalent_controller,
    fopi_response,
    loop_responses,
    plant_response,
    predictor_responses,
)

S = np.concatenate([1j * np.logspace(-5, 3, 200), 0.01 + 1j * np.linspace(-5, 5, 101),
                    np.array([0.3, 2.0 + 0.0j])])
DESIGNS = [(0.5, 0.02, 1.0, 0.8), (20.0, 2.0, 1.8, 0.2), (2.0, 0.1, 0.5, 1.5), (5, 0.5, 1.2, 4.0)]


def test_plant_matches_integer_power():
    p = Plant(2.0, 20.0, 4.0)
    assert np.allclose(plant_response(S, p), 2.0 / (20.0 * S + 1) ** 4, rtol=1e-13)


def test_fopi_equals_the_factored_form_of_eq7():
    # (kp + ki/s)^lam = s^-lam (kp s + ki)^lam off the negative real axis.
    kp, ki, lam = 3.0, 0.4, 1.7
    ref = S ** (-lam) * (kp * S + ki) ** lam
    assert np.allclose(fopi_response(S, kp, ki, lam), ref, rtol=1e-12)


def test_fopi_agrees_with_mpmath_to_a_few_ulps_on_both_sides_of_the_imaginary_axis():
    # Abscissae like the engine's: the damped Fourier line and Talbot-like
    # points with negative real parts, |q| from tiny to large, and |q| near 1.
    import mpmath as mp

    mp.mp.dps = 30
    rng = np.random.default_rng(7)
    s = np.concatenate([0.0135 + 1j * np.linspace(0.0, 25.0, 60),
                        rng.uniform(-30, 5, 60) + 1j * rng.uniform(-40, 40, 60),
                        np.array([-0.5 + 1e-9j, 1e-3 - 2e-3j, 1e6 + 1e7j])])
    for kp, ki, lam in [(3.0, 0.4, 1.7), (0.01, 2.0, 0.3), (20.0, 0.001, 1.99), (1.0, 0.0, 0.5)]:
        got = fopi_response(s, kp, ki, lam)
        ref = np.array([complex(mp.power(mp.mpf(kp) + mp.mpf(ki) / mp.mpc(z), lam)) for z in s])
        assert np.max(np.abs(got - ref) / np.abs(ref)) < 2e-14, (kp, ki, lam)


def test_the_controller_kernel_falls_back_to_the_complex_log_out_of_range():
    # |q|^2 overflows, underflows or is NaN: those elements alone take np.log,
    # the others keep the real formulation (a row never depends on its neighbours).
    from fosp_utils.models import fopi_power_inplace

    q = np.array([[1e200 + 1e200j, 2 + 3j, 1e-170 - 1e-170j, 0.5 - 0.1j],
                  [2 + 3j, complex(np.nan, 1.0), 2 + 3j, 2 + 3j]])
    lam = np.array([[0.7], [1.3]])
    with np.errstate(all="raise"):  # no warning escapes the kernel
        got = fopi_power_inplace(q.copy(), lam, np.empty(q.shape), np.empty(q.shape))
    ref = np.exp(lam * np.log(q))
    ok = np.isfinite(ref)
    assert np.allclose(got[ok], ref[ok], rtol=1e-15, atol=0)
    assert np.isnan(got[1, 1])
    alone = fopi_power_inplace(q[:1, 1:2].copy(), lam[:1], np.empty((1, 1)), np.empty((1, 1)))
    assert alone[0, 0] == got[0, 1] and got[1, 0] == got[1, 2] == got[1, 3]


def test_fopi_integer_order_is_the_pi():
    assert np.allclose(fopi_response(S, 3.0, 0.4, 1.0), 3.0 + 0.4 / S, rtol=1e-13)


def test_predictor_parts_multiply_to_the_model():
    m = Plant(1.5, 18.0, 4.3)
    gp1, gp2, one_minus = predictor_responses(S, 0.6, m)
    assert np.allclose(gp1 * gp2, plant_response(S, m), rtol=1e-12)
    assert np.allclose(one_minus, 1 - gp2, rtol=1e-9, atol=1e-15)
    # 1 - Gp2 keeps relative accuracy near s = 0: ~ (nm - chi) Tm s.
    s = np.array([1e-12j])
    assert np.allclose(predictor_responses(s, 0.6, m)[2], (4.3 - 0.6) * 18.0 * s, rtol=1e-6)


@pytest.mark.parametrize("design", DESIGNS)
def test_closed_loop_maps_solve_the_loop_equations(design):
    # u = Gc (r - y - G3 u), y = G (u + d), solved as a linear system per frequency.
    plant, model = Plant(), Plant(1.1, 18.0, 4.4)
    for mdl in (None, model):
        lr = loop_responses(S, *design, plant, mdl)
        m = plant if mdl is None else mdl
        gc = fopi_response(S, design[0], design[1], design[2])
        gp1, gp2, _ = predictor_responses(S, design[3], m)
        g3 = gp1 * (1 - gp2)
        g = plant_response(S, plant)
        for r, d, y_ref, u_ref in ((1, 0, lr.yr, lr.ur), (0, 1, lr.yd, lr.ud)):
            # [1 + Gc G3, Gc; -G, 1] [u; y] = [Gc r; G d]
            a11, a12, a21 = 1 + gc * g3, gc, -g
            det = a11 - a12 * a21
            u = (gc * r - a12 * g * d) / det
            y = (a11 * g * d - a21 * gc * r) / det
            assert np.allclose(u_ref, u, rtol=1e-10, atol=1e-300)
            assert np.allclose(y_ref, y, rtol=1e-10, atol=1e-300)


@pytest.mark.parametrize("design", DESIGNS[:3])
def test_perfect_model_reduces_to_smith_form(design):
    plant = Plant()
    lr = loop_responses(S, *design, plant)
    gc = fopi_response(S, *design[:3])
    gp1, gp2, _ = predictor_responses(S, design[3], plant)
    assert np.allclose(lr.delta, 1 + gc * gp1, rtol=1e-13)
    assert np.allclose(lr.yr, gc * gp1 / (1 + gc * gp1) * gp2, rtol=1e-11)
    # The general formula (model passed as a distinct object that differs) tends to it.
    near = Plant(1.0, 20.0, 4.0 + 1e-9)
    lr2 = loop_responses(S, *design, plant, near)
    assert np.allclose(lr2.yr, lr.yr, rtol=1e-6)


@pytest.mark.parametrize("design", DESIGNS[:3])
def test_equivalent_controller_reproduces_eq6_and_eq8(design):
    plant = Plant()
    lr = loop_responses(S, *design, plant)
    gec = equivalent_controller(S, *design, plant)
    g = plant_response(S, plant)
    assert np.allclose(lr.yr, gec * g / (1 + gec * g), rtol=1e-11)
    assert np.allclose(lr.yd, g / (1 + gec * g), rtol=1e-11)


def test_dc_values():
    lr = loop_responses(np.array([1e-10 + 0j]), 2.0, 0.1, 0.7, 0.8, Plant(2.5, 20, 4))
    assert np.allclose(lr.yr, 1.0, atol=1e-5)  # zero static error, Eq. (7)
    assert np.allclose(lr.yd, 0.0, atol=1e-5)  # full recovery, Eq. (9)
    assert np.allclose(lr.ur, 1 / 2.5, atol=1e-5)
    assert np.allclose(lr.ud, -1.0, atol=1e-5)


@pytest.mark.parametrize(
    "kwargs, name",
    [({"K": 0.0}, "K"), ({"T": 0.0}, "T"), ({"T": -1.0}, "T"), ({"n": 0.0}, "n"),
     ({"K": np.nan}, "K"), ({"n": np.inf}, "n"), ({"T": "x"}, "T")],
)
def test_plant_rejects_bad_input(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name} must"):
        Plant(**kwargs)


@given(
    kp=st.floats(allow_nan=True, allow_infinity=True),
    ki=st.floats(allow_nan=True, allow_infinity=True),
    lam=st.floats(allow_nan=True, allow_infinity=True),
)
def test_design_accepts_exactly_the_documented_ranges(kp, ki, lam):
    ok = all(np.isfinite([kp, ki, lam])) and kp > 0 and ki > 0 and 0 < lam < 2
    if ok:
        Design(kp, ki, lam, 1.0)
    else:
        with pytest.raises(ValueError, match=r"(kp|ki|lam) must"):
            Design(kp, ki, lam, 1.0)


@pytest.mark.parametrize("chi", [0.0, -0.1, 4.0001, np.nan])
def test_chi_checked_against_model_order(chi):
    d = Design(1.0, 0.1, 1.0, chi) if np.isfinite(chi) else None
    if d is None:
        with pytest.raises(ValueError, match="chi"):
            Design(1.0, 0.1, 1.0, chi)
    else:
        with pytest.raises(ValueError, match=r"chi must lie in the interval \(0.0, 4.0\]"):
            d.check_chi(Plant())


@pytest.mark.parametrize("design", DESIGNS)
def test_loop_responses_design_form_is_bit_identical(design):
    plant, model = Plant(1.2, 22.0, 4.4), Plant()
    a = loop_responses(S, *design, plant, model)
    b = loop_responses(S, Design(*design), plant=plant, model=model)
    c = loop_responses(S, kp=design[0], ki=design[1], lam=design[2], chi=design[3], plant=plant,
                       model=model)
    for x, y, z in zip(a, b, c, strict=True):
        assert np.array_equal(x, y) and np.array_equal(x, z)
    assert np.array_equal(equivalent_controller(S, *design, model),
                          equivalent_controller(S, Design(*design), model=model))


@pytest.mark.parametrize("field", ["K", "T", "n"])
@pytest.mark.parametrize("value", ["1", True, None, 2j, 10**400, np.array([1.0, 2.0])])
def test_plant_fields_must_be_real_numbers(field, value):
    with pytest.raises(ValueError, match=rf"^{field} must"):
        Plant(**{field: value})


def test_validate_helpers_keep_their_contract():
    from fosp_utils._validate import (
        check_half_open,
        check_int,
        check_open_interval,
        check_positive,
        check_real,
    )

    assert check_real("x", np.float32(0.5)) == 0.5 and type(check_real("x", 3)) is float
    assert check_positive("x", np.array(2)) == 2.0
    assert check_open_interval("x", 1, 0, 2) == 1.0 and check_half_open("x", 2, 0, 2) == 2.0
    assert check_int("n", np.int16(3)) == 3
    for bad, f in [(0.0, check_positive), (2.0, lambda n, v: check_open_interval(n, v, 0, 2)),
                   (0.0, lambda n, v: check_half_open(n, v, 0, 2)), (3.0, check_int),
                   (np.bool_(False), check_real), (float("nan"), check_real)]:
        with pytest.raises(ValueError, match="^x must|^n must"):
            f("n" if f is check_int else "x", bad)


def test_a_sweep_worker_imports_neither_scipy_nor_control_nor_matplotlib():
    # A fresh interpreter: other tests have imported all three into this one.
    import subprocess
    import sys

    code = (
        "import sys, fosp_utils, fosp_utils.executors, fosp_utils.objectives\n"
        "heavy = {'scipy', 'control', 'matplotlib'}\n"
        "print(sorted({m.split('.')[0] for m in sys.modules} & heavy))\n"
        "consts = ('ACCURACY_THRESHOLD', 'PAPER_SCENARIO')\n"
        "print(all(callable(getattr(fosp_utils, n)) or n in consts for n in fosp_utils.__all__))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.split("\n")[:2] == ["[]", "True"]
