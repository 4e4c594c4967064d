"""The DOB-CPC controller as MATLAB data: each block's discrete state space, its gains and units.

Owns the blocks of one controller at one rate as the simulator runs them (the H-inf feedback
discretised by Tustin, the TD-DOB observer and its output filter as exact discrete updates,
the LQR-DOB with its internal actuator model, the P gain), the switching parameters, the
units of every variable, and the ``.mat`` file they go to (``scipy.io.savemat``, written
atomically). Must not simulate or change any number: every matrix is the one the loop's
inputs hold, or an exact regrouping of its update.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lct_opt.controllers.lqr_dob import lqr_dob_gains
from lct_opt.controllers.parameters import UNITS
from lct_opt.loop.setup import ControllerSetup
from lct_opt.loop.structure import C_NAMES
from lct_opt.model.params import ModelData
from lct_opt.model.scenario import Scenario
from lct_opt.studies.export_c import sampled_at_rate
from lct_opt.studies.interop_files import atomic_write_bytes, safe_label

Signal = tuple[str, str]
"""A signal's name and unit."""

E_DEG: Signal = ("e", "deg")
MEAS: tuple[Signal, ...] = (("theta_A", "rad"), ("omega_A", "rad/s"), ("theta_m", "rad"))
XG: tuple[Signal, ...] = (("I", "A"), ("omega_m", "rad/s"), ("theta_m", "rad"))

COMPOSITION = (
    "Every Ts seconds, with theta_A, omega_A, theta_m measured and r the reference (rad):",
    "e = (r - theta_A) * 180/pi (deg); u_p = blocks.p(e) = K_p e (V);",
    "u_b = blocks.hinf(e) (V); d_hat = blocks.dob_observer([theta_A; omega_A; theta_m]);",
    "T_do = blocks.dob_filter(d_hat) (N m, the filter state: it lags d_hat by one step);",
    "u_d = blocks.lqr_dob(-T_do) (V);",
    "fine = |e| <= delta_h + hysteresis * fine_prev (fine_prev = 0 at start);",
    "u = fine ? k_b u_b + k_f u_d : u_p; u_c = min(max(u, -U_COM), U_COM) (V).",
    "While not fine, the H-inf state is set to bumpless * hinf_reset * (u_p - D e) at the",
    "next step instead of its update (0 when bumpless = 0). Without a block (p, hinf, ",
    "p+lqrdob) its term is absent: the P controller has no switching, u = u_p.",
)
"""How the blocks make the controller (also written into the file as ``composition``)."""


HEADER_BYTES = 116
"""Length of the descriptive text that opens a MAT v5 file."""
HEADER_TEXT = b"MATLAB 5.0 MAT-file, written by lct-opt export-mat"
"""That text: fixed, so the same export gives the same bytes."""


@dataclass(frozen=True)
class MatBlock:
    """One discrete block :math:`x_{k+1} = A x_k + B u_k`, :math:`y_k = C x_k + D u_k`.

    Attributes
    ----------
    name : str
        Field name under ``blocks`` (a MATLAB identifier).
    A, B, C, D : ndarray
        (n, n), (n, m), (p, n), (p, m); n may be 0 (a static gain).
    inputs, outputs, states : tuple of (name, unit)
        Signal names and units, in the order of the matrices' columns and rows.
    description : str
        What the block is.
    """

    name: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    inputs: tuple[Signal, ...]
    outputs: tuple[Signal, ...]
    states: tuple[Signal, ...]
    description: str

    def __post_init__(self) -> None:
        n, m, p = len(self.states), len(self.inputs), len(self.outputs)
        want = {"A": (n, n), "B": (n, m), "C": (p, n), "D": (p, m)}
        for key, shape in want.items():
            M = np.asarray(getattr(self, key), dtype=float).reshape(shape)
            object.__setattr__(self, key, M)

    def respond(self, u: np.ndarray) -> np.ndarray:
        """Response from rest to the inputs ``u`` (k, m): the outputs, (k, p)."""
        x = np.zeros(self.A.shape[0])
        ys = []
        for uk in np.atleast_2d(u):
            ys.append(self.C @ x + self.D @ uk)
            x = self.A @ x + self.B @ uk
        return np.array(ys)

    def to_mat(self, Ts: float) -> dict[str, Any]:
        """The block as a MATLAB struct whose fields follow ``ss``'s property names."""

        def cell(items: tuple[Signal, ...], i: int) -> np.ndarray:
            return np.array([s[i] for s in items], dtype=object).reshape(-1)

        return {
            "A": self.A,
            "B": self.B,
            "C": self.C,
            "D": self.D,
            "Ts": Ts,
            "InputName": cell(self.inputs, 0),
            "InputUnit": cell(self.inputs, 1),
            "OutputName": cell(self.outputs, 0),
            "OutputUnit": cell(self.outputs, 1),
            "StateName": cell(self.states, 0),
            "StateUnit": cell(self.states, 1),
            "Notes": self.description,
        }


@dataclass(frozen=True)
class MatExportResult:
    """What ``export-mat`` wrote.

    Attributes
    ----------
    path : Path
        The ``.mat`` file.
    controller : str
    rate_hz : float
        Controller rate, Hz.
    Ts : float
        Sampling period, s.
    blocks : tuple of MatBlock
        The blocks in the file, in the order of :data:`COMPOSITION`.
    controller_spectral_radius : float
        Largest |eig| of the controller's own discrete dynamics.
    """

    path: Path
    controller: str
    rate_hz: float
    Ts: float
    blocks: tuple[MatBlock, ...]
    controller_spectral_radius: float

    def block(self, name: str) -> MatBlock:
        """The block called ``name``; KeyError when the controller has none."""
        for b in self.blocks:
            if b.name == name:
                return b
        raise KeyError(name)


def dob_blocks(c: dict[str, float], Ts: float) -> tuple[MatBlock, MatBlock]:
    """The TD-DOB observer and its output filter as the loop updates them.

    Regroups :func:`lct_opt.controllers.dob.dob_block`: with a = L2/J_A held over the step,
    z+ = e^{-a Ts} z + (1 - e^{-a Ts})/a v, v linear in the measurements, d_hat = z + L1
    theta_A + L2 omega_A; T_do+ = e^{-Ts/lam} T_do + (1 - e^{-Ts/lam}) d_hat, T_do the output.
    """
    L1, L2, J_A, D1, K, N = (c[k] for k in ("L1", "L2", "J_A", "D1", "K_RDC", "N"))
    a = L2 / J_A
    ez = math.exp(-a * Ts)
    v = np.array([[a * K - a * L1, -a * L2 - (L1 - L2 * D1 / J_A), -a * K / N]])
    obs = MatBlock(
        "dob_observer",
        np.array([[ez]]),
        (1 - ez) / a * v,
        np.array([[1.0]]),
        np.array([[L1, L2, 0.0]]),
        MEAS,
        (("d_hat", "N m"),),
        (("z", "N m"),),
        "TD-DOB (seed Eq. 19-22): raw disturbance torque estimate, exact ZOH update",
    )
    ef = math.exp(-Ts / c["lam"])
    filt = MatBlock(
        "dob_filter",
        np.array([[ef]]),
        np.array([[1 - ef]]),
        np.array([[1.0]]),
        np.array([[0.0]]),
        (("d_hat", "N m"),),
        (("T_do", "N m"),),
        (("T_do", "N m"),),
        "DOB output filter 1/(lam s + 1) (seed Eq. 23-24), exact ZOH update; outputs its state",
    )
    return obs, filt


def controller_blocks(
    mats: dict[str, np.ndarray], c: dict[str, float], Ts: float, feedback: str, ff: bool
) -> tuple[MatBlock, ...]:
    """The controller's blocks from the loop's numbers (``LoopInputs.mats`` and ``c``)."""
    out = [
        MatBlock(
            "p",
            np.zeros((0, 0)),
            np.zeros((0, 1)),
            np.zeros((1, 0)),
            np.array([[c["K_p"]]]),
            (E_DEG,),
            (("u_p", "V"),),
            (),
            "proportional transient controller (seed Sec. 4.1)",
        )
    ]
    if feedback == "ss":
        nk = mats["AK"].shape[0]
        out.append(
            MatBlock(
                "hinf",
                mats["AK"],
                mats["BK"],
                mats["CK"],
                mats["DK"],
                (E_DEG,),
                (("u_b", "V"),),
                tuple((f"xK{i + 1}", "") for i in range(nk)),
                "H-inf feedback, Tustin discretisation as the simulator runs it",
            )
        )
    if ff:
        out.extend(dob_blocks(c, Ts))
        Agd, Bgd, K1, K_r = mats["Agd"], mats["Bgd"], mats["K1"], c["K_r"]
        out.append(
            MatBlock(
                "lqr_dob",
                Agd - Bgd @ K1,
                Bgd * K_r,
                -K1,
                np.array([[K_r]]),
                (("T_ref", "N m"),),
                (("u_d", "V"),),
                XG,
                "LQR-DOB feedforward (seed Eq. 25-31): u_d = -K1 x_g + K_r T_ref, "
                "x_g+ = Agd x_g + Bgd u_d, with T_ref = -T_do",
            )
        )
    return tuple(out)


def _gain_structs(setup: ControllerSetup, c: dict[str, float]) -> tuple[dict, dict]:
    g = setup.gains
    gains: dict[str, Any] = {k: v for k, v in g.as_dict().items() if k not in ("bumpless",)}
    gains["K_p"] = c["K_p"]
    gains["bumpless"] = float(g.bumpless)
    units = {k: UNITS[k] for k in gains}
    return gains, units


def _lqr_struct(setup: ControllerSetup, model: ModelData, Ts: float) -> tuple[dict, dict]:
    g = setup.gains
    lq = lqr_dob_gains(model.plant, g.Q, g.R, Ts, g.feedforward_gain)
    data = {
        "K1": lq.K1,
        "K_r": lq.K_r,
        "Agd": lq.Agd,
        "Bgd": lq.Bgd,
        "A_g": lq.A_g,
        "B_g": lq.B_g,
        "C_g": lq.C_g,
        "P": lq.P,
        "Q": g.Q,
        "R": g.R,
        "dc_ratio": lq.dc_ratio,
        "feedforward_gain": g.feedforward_gain,
        "discrete_spectral_radius": lq.discrete_spectral_radius,
    }
    xg = "x_g = [I (A); omega_m (rad/s); theta_m (rad)], u_d (V)"
    units = {
        "K1": np.array(["V/A", "V s/rad", "V/rad"], dtype=object),
        "K_r": "V/(N m)",
        "Agd": f"discrete, {xg}",
        "Bgd": f"discrete, {xg}",
        "A_g": f"continuous, {xg}",
        "B_g": f"continuous, {xg}",
        "C_g": "N m per unit of x_g (actuator torque)",
        "P": "ARE solution (seed Eq. 31)",
        "Q": UNITS["Q"],
        "R": UNITS["R"],
        "dc_ratio": "1",
        "feedforward_gain": "choice",
        "discrete_spectral_radius": "1",
    }
    return data, units


def mat_document(
    setup: ControllerSetup,
    model: ModelData,
    scenario: Scenario,
    rate_hz: float,
    gains_label: str = "",
) -> tuple[dict[str, Any], tuple[MatBlock, ...], float]:
    """The ``.mat`` variables of ``setup`` at ``rate_hz``, its blocks and the controller's
    spectral radius.

    Raises
    ------
    ExportError
        When the controller or the nominal loop is unstable at that rate.
    """
    from lct_opt import __version__

    at = sampled_at_rate(setup, model, scenario, rate_hz)
    st = at.setup.structure
    Ts = at.dt_c
    c = {n: float(at.inputs.c[i]) for i, n in enumerate(C_NAMES)}
    blocks = controller_blocks(at.inputs.mats, c, Ts, st.feedback, st.feedforward)
    gains, gain_units = _gain_structs(setup, c)
    switching: dict[str, Any] = {
        k: c[k] for k in ("k_b", "k_f", "delta_h", "hysteresis", "U_COM", "K_p")
    }
    switching["bumpless"] = c["bumpless"]
    sw_units = {k: UNITS.get(k, "V") for k in switching}
    if st.feedback == "ss":
        switching["hinf_reset"] = at.inputs.mats["CKpinv"]
        sw_units["hinf_reset"] = "H-inf state per V"
    doc: dict[str, Any] = {
        "Ts": Ts,
        "rate_hz": float(rate_hz),
        "controller": setup.name,
        "gain_set": safe_label(gains_label or "in_memory"),
        "model_hash": model.hash,
        "generator": f"lct-opt {__version__}",
        "composition": np.array(COMPOSITION, dtype=object),
        "blocks": {b.name: b.to_mat(Ts) for b in blocks},
        "gains": gains,
        "switching": switching,
        "sampling": {"diff_velocity": float(st.sampling.diff_velocity)},
    }
    units: dict[str, Any] = {
        "Ts": "s",
        "rate_hz": "Hz",
        "gains": gain_units,
        "switching": sw_units,
        "sampling": {"diff_velocity": "flag: omega_A = (theta_A - previous theta_A) / Ts"},
    }
    if setup.hinf is not None:
        K = setup.hinf
        doc["hinf_continuous"] = {"A": K.A, "B": K.B, "C": K.C, "D": K.D}
        units["hinf_continuous"] = "input e (deg), output u_b (V), continuous time"
    if st.feedforward:
        doc["lqr_dob"], units["lqr_dob"] = _lqr_struct(setup, model, Ts)
        doc["dob"] = {k: c[k] for k in ("L1", "L2", "lam", "J_A", "D1", "K_RDC", "N")}
        units["dob"] = {
            "L1": UNITS["L1"],
            "L2": UNITS["L2"],
            "lam": "s",
            "J_A": "kg m^2",
            "D1": "N m s/rad",
            "K_RDC": "N m/rad",
            "N": "1",
        }
    doc["units"] = units
    return doc, blocks, at.controller_spectral_radius


def export_mat(
    setup: ControllerSetup,
    model: ModelData,
    scenario: Scenario,
    rate_hz: float,
    out: str | Path,
    gains_label: str = "",
) -> MatExportResult:
    """Write ``setup`` at ``rate_hz`` to the MATLAB file ``out`` (v5 format, atomically).

    Parameters
    ----------
    setup : ControllerSetup
    model : ModelData
        The nominal model (the controller's constants).
    scenario : Scenario
        Its plant step fixes which rates are possible (the period must be a whole number of
        plant steps).
    rate_hz : float
        Controller rate, Hz.
    out : str or Path
        The ``.mat`` file.
    gains_label : str
        The gain set's name, recorded in the file (restricted to a safe character set).

    Raises
    ------
    ExportError
        When the controller or the nominal loop is unstable at that rate.
    """
    import scipy.io

    doc, blocks, rho = mat_document(setup, model, scenario, rate_hz, gains_label)
    buf = io.BytesIO()
    scipy.io.savemat(buf, doc, format="5", oned_as="row", long_field_names=True)
    data = bytearray(buf.getvalue())
    data[:HEADER_BYTES] = HEADER_TEXT.ljust(HEADER_BYTES)  # savemat's carries the time
    path = atomic_write_bytes(Path(out), bytes(data))
    return MatExportResult(path, setup.name, float(rate_hz), float(doc["Ts"]), blocks, rho)
