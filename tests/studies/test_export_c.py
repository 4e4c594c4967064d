"""Generated C and the sampled-data loop: compile, replay, refuse, and agree with the simulator."""

from __future__ import annotations

import dataclasses
import shutil

import numpy as np
import pytest

from lct_opt import Sampling, load_gains, load_model, load_scenario, setup_controller, simulate
from lct_opt.loop.simulator import Simulator
from lct_opt.loop.structure import YI
from lct_opt.studies.export_c import ExportError, build_and_replay, export_c, relative_error

needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="no C compiler (gcc)")


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("v15-a6")


@needs_gcc
@pytest.mark.parametrize("controller", ["p+lqrdob", "hinf+lqrdob"])
def test_generated_c_compiles_and_replays_exactly(controller, model, scenario, tmp_path):
    setup = setup_controller(controller, load_gains())
    res = export_c(setup, model, scenario, 1000.0, tmp_path, record_seconds=12.0)
    u_c = build_and_replay(res.out)  # gcc -std=c99 -Wall -Werror, raises on any warning
    u_py = np.loadtxt(res.out / "expected_u.csv")
    assert len(u_c) == len(u_py) == 12000
    assert relative_error(u_c, u_py) <= 1e-12
    header = (res.out / "lct_dobcpc.h").read_text()
    assert "typedef struct" in header and "malloc" not in (res.out / "lct_dobcpc.c").read_text()


def test_exported_controller_is_the_simulated_one(model, scenario, tmp_path):
    """The replay inputs come from a closed-loop run with the baked controller; its commands
    equal the compiled simulator's to 1e-10 of the command range 2 U_COM (same expressions,
    other arithmetic order). The runs agree bit for bit until the switch to the composite
    controller; from there a rounding-level difference in the handed-over state persists
    through the H-inf controller's pole at 1 - 1e-6 (measured 1.5e-9 V at U_COM = 10 V)."""
    setup = setup_controller("hinf+lqrdob", load_gains())
    res = export_c(setup, model, scenario, 1000.0, tmp_path, record_seconds=12.0)
    u_py = np.loadtxt(res.out / "expected_u.csv")
    sim = simulate(setup, scenario, model, [0])
    assert np.max(np.abs(sim.u_c[0][: len(u_py)] - u_py)) <= 1e-10 * 2 * model.plant.U_COM


def test_export_refuses_unstable_rate(model, scenario, tmp_path):
    # R = 1e5 puts the LQR-DOB inner loop near 1000 rad/s: unstable when run at 200 Hz.
    setup = setup_controller("p+lqrdob", load_gains())
    with pytest.raises(ExportError, match="200 Hz is unstable.*spectral radius"):
        export_c(setup, model, scenario, 200.0, tmp_path)


def test_sampled_at_plant_rate_equals_default(model, scenario):
    """A 1 kHz controller with no delay or quantisation is the default simulation."""
    for name in ("p", "hinf+lqrdob"):
        base = setup_controller(name, load_gains())
        smp = Sampling.at_rate(1000.0, scenario.dt)
        assert smp == Sampling()
        same = dataclasses.replace(base, structure=base.structure.with_sampling(smp))
        a = simulate(base, scenario, model, [0, 1])
        b = simulate(same, scenario, model, [0, 1])
        np.testing.assert_array_equal(a.e_arcsec, b.e_arcsec)
        np.testing.assert_array_equal(a.u_c, b.u_c)


def test_slower_controller_holds_its_command(model, scenario):
    base = setup_controller("p", load_gains())
    smp = Sampling.at_rate(250.0, scenario.dt, delay=1, bits_A=24, bits_m=20)
    st = base.structure.with_sampling(smp)
    sim = Simulator(st, scenario.dt, 8000)
    inp = dataclasses.replace(base, structure=st).inputs(model, scenario)
    Y = sim.raw(inp, np.full(8000, 3000.0))  # the 10 deg slew ends near 5.5 s
    u = Y[YI["u_c"]].reshape(-1, 4)
    assert np.all(u == u[:, :1])  # held over each 4 ms period
    assert not np.all(u[:, 0] == u[0, 0])
    with pytest.raises(ValueError, match="whole number"):
        Sampling.at_rate(300.0, scenario.dt)
