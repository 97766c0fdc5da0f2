"""Sanity warnings (master.sanity): each fires where a closed form says the number is off,
and stays quiet where it is not; the command line says them on stderr and in its JSON."""
from __future__ import annotations

import json
import math

import pytest

from master.sanity import (MAX_PLAUSIBLE_SPEED, MIN_STEPS_PER_PERIOD, TRUNCATION_TOL, scenario_warnings,
                           static_truncation)
from master.scenario import PAPER_EI, PAPER_RHOA, PAPER_SPAN, paper_scenario
from master.solver import solve
from vbi_kernels.bridge.roughness import ISO8608
from vbi_cosim.cli import main
from vbi_cosim.sweep import print_warnings

OMEGA_1 = math.pi ** 2 / PAPER_SPAN ** 2 * math.sqrt(PAPER_EI / PAPER_RHOA)     # simply supported span


def simply_supported_moment_error(n):
    """(modal - exact) / exact static mid-span moment of a simple span under a mid-span
    point load from n modes: the odd modes give M = (2 P l / pi^2) sum 1/j^2, the exact P l / 4."""
    return 8.0 / math.pi ** 2 * sum(1.0 / j ** 2 for j in range(1, n + 1, 2)) - 1.0


def test_too_few_steps_for_the_first_mode_names_the_steps_to_take():
    sc = paper_scenario(0.5, steps=1)
    first = [w for w in scenario_warnings(sc) if "first mode" in w]
    T1 = 2 * math.pi / OMEGA_1
    need = math.ceil(MIN_STEPS_PER_PERIOD * sc.crossing_time / T1)
    assert len(first) == 1 and "steps = 1 " in first[0] and f"take at least {need} steps" in first[0]
    assert not [w for w in scenario_warnings(paper_scenario(0.5)) if "first mode" in w]   # the paper's 200


def test_the_highest_modes_shorter_than_a_step_are_named():
    """alpha = 0.05: the crossing is 10 T1 long, h = T1 / 20, and T_j = T1 / j^2 < h from j = 5."""
    text = [w for w in scenario_warnings(paper_scenario(0.05)) if "periods shorter" in w]
    assert len(text) == 1 and text[0].startswith("bridge modes 5..8 ")
    assert not [w for w in scenario_warnings(paper_scenario(0.5)) if "periods shorter" in w]


def test_a_speed_beyond_every_vehicle_is_warned_of():
    v = lambda alpha: alpha * OMEGA_1 * PAPER_SPAN / math.pi      # noqa: E731 - alpha = v pi / (omega_1 l)
    assert v(0.5) < MAX_PLAUSIBLE_SPEED < v(0.6)
    assert not [w for w in scenario_warnings(paper_scenario(0.5)) if "speed" in w]
    said = [w for w in scenario_warnings(paper_scenario(1e6)) if "speed" in w]
    assert len(said) == 1 and f"{v(1e6):.4g} m/s" in said[0] and "km/h" in said[0] and "alpha = 1e+06" in said[0]


@pytest.mark.parametrize("n", [8, 16, 41])
def test_the_modal_truncation_of_the_static_moment_is_the_closed_form(n):
    sc = paper_scenario(0.5, n_modes=n)
    w_err, M_err = static_truncation(sc.beam, n, (PAPER_SPAN / 2,))
    assert M_err[0] == pytest.approx(simply_supported_moment_error(n), abs=1e-6)
    warned = [w for w in scenario_warnings(sc) if "modes rebuild" in w]
    assert bool(warned) == (abs(M_err[0]) > TRUNCATION_TOL)
    if warned:
        assert f"the static moment {abs(M_err[0]):.1%} low" in warned[0]
        enough = int(warned[0].split("about ")[-1].split(" modes")[0])
        assert abs(simply_supported_moment_error(enough)) <= 1.05 * TRUNCATION_TOL     # the 1/n estimate holds


def test_a_road_with_waves_shorter_than_a_step_is_warned_of():
    """ISO 8608 up to 10 cycles/m (0.1 m waves) at the paper's 200 steps and alpha = 0.05: the
    wheel travels 0.125 m a step, so it samples the road less than once a wave; the paper's
    own 2.5 m waves pass in 20 steps and are quiet."""
    sc = paper_scenario(0.05).with_(roughness=ISO8608("A", 1))
    said = [w for w in scenario_warnings(sc) if "wavelength" in w]
    v_h = sc.speed.v0 * sc.crossing_time / sc.steps
    assert len(said) == 1 and f"{0.1 / v_h:.3g} time steps" in said[0] and "rigid contact" in said[0]
    assert not [w for w in scenario_warnings(paper_scenario(0.65, rough=True)) if "wavelength" in w]


def test_an_explicit_scheme_is_said_to_be_first_order():
    sc = paper_scenario(0.5)
    assert any("first order" in w for w in scenario_warnings(sc, scheme="jacobi"))
    assert not any("first order" in w for w in scenario_warnings(sc))


def test_the_result_carries_the_warnings_and_the_command_line_says_them(capsys):
    result = solve(paper_scenario(0.5, steps=5))
    assert result.extra["warnings"] == scenario_warnings(paper_scenario(0.5, steps=5))
    code = main(["run", "--preset", "paper-rough", "--macro-step", "1", "--solver", "monolithic", "--json"])
    out, err = capsys.readouterr()
    said = json.loads(out)["warnings"]
    assert code == 0 and any("first mode" in w for w in said)
    assert [line for line in err.splitlines() if line.startswith("vbi-cosim: warning: ")] == \
        [f"vbi-cosim: warning: {w}" for w in said]


def test_a_sweep_says_each_kind_of_warning_once(capsys):
    """Said in every run: once; in one run: with it; the same but for its numbers in some:
    once, with how many and which alphas."""
    rows = [dict(alpha=a, recontact="impact", warnings=["common"] + ([f"speed {100 * a:g} m/s"] if a > 0.5 else [])
                 + (["alone"] if a == 0.4 else [])) for a in (0.4, 0.6, 0.7)]
    print_warnings(rows)
    err = capsys.readouterr().err.splitlines()
    assert err == ["vbi-cosim: warning (every run): common",
                   "vbi-cosim: run alpha = 0.4, recontact = impact: warning: alone",
                   "vbi-cosim: warning (2 runs, alpha 0.6 to 0.7; the first: alpha = 0.6, recontact = impact): "
                   "speed 60 m/s"]
