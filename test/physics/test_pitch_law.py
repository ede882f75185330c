"""The blade model's pitch laws (``docs/blade.md`` section 2).

``proportional`` (the designs' default): ``theta = k (-phi_dot cos(chi) / w + phi sin(chi))``,
``k = theta0 / phi_ref`` -- passive twist that scales with the flap; ``fixed``: ``theta0`` at any
non-zero flap, locked to the flap's phase (the paper's prescribed kinematics). Checked here: the
analytic limits of the law (zero flap, linearity, its derivatives, agreement with the fixed law
at the reference flap), the designs' reference flaps against the model, the validation of the
fields, and what the law is for: thrust that grows with the drive voltage and dies with the flap.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ipmc_fin_ros.errors import ConfigError
from ipmc_fin_ros.physics import FinSimulator, load_design
from ipmc_fin_ros.physics.blade import BladeElementModel, pitch_from_flap, pitch_kinematics
from ipmc_fin_ros.physics.design import DESIGN_NAMES
from ipmc_fin_ros.physics.energy import energy_summary
from ipmc_fin_ros.physics.response import FinModel, model_reference_flap

ROOT = Path(__file__).resolve().parents[2]
TH0 = math.radians(10.0)
F = 3.0  # Hz
W = 2.0 * math.pi * F


def _signal(scale: float, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """A non-sinusoidal flap (two harmonics and a decaying offset) and its 3 exact derivatives."""
    a, b, c, lam = 0.05 * scale, 0.012 * scale, 0.02 * scale, 1.7
    c1, s1 = np.cos(W * t), np.sin(W * t)
    c3, s3 = np.cos(3 * W * t), np.sin(3 * W * t)
    ex = c * np.exp(-lam * t)
    phi = a * c1 + b * s3 + ex
    d1 = -a * W * s1 + 3 * W * b * c3 - lam * ex
    d2 = -a * W**2 * c1 - 9 * W**2 * b * s3 + lam**2 * ex
    d3 = a * W**3 * s1 - 27 * W**3 * b * c3 - lam**3 * ex
    return phi, d1, d2, d3


def _prop(phi, d1, d2, d3, chi=0.0, ref=0.05, f=F):
    return pitch_kinematics(phi, d1, d2, d3, f, TH0, chi, law="proportional", reference_flap=ref)


def test_zero_flap_zero_pitch() -> None:
    """No flap, no pitch -- where the fixed law pitches by all of theta0 at a flap of 1e-9 rad."""
    z = np.zeros(5)
    for arr in _prop(z, z, z, z, chi=0.7):
        assert np.all(arr == 0.0)
    t = np.linspace(0.0, 1.0 / F, 9)
    tiny = 1e-9 * np.cos(W * t), -1e-9 * W * np.sin(W * t)
    th_p, _ = pitch_from_flap(*tiny, 0.0, F, TH0, law="proportional", reference_flap=0.05)
    th_f, _ = pitch_from_flap(*tiny, 0.0, F, TH0)
    assert np.max(np.abs(th_p)) < 1e-9 * TH0 / 0.05 * (1 + 1e-12)
    assert np.max(np.abs(th_f)) == pytest.approx(TH0, rel=1e-12)


@pytest.mark.parametrize("chi", [0.0, 0.6, math.pi])
def test_linear_in_the_flap(chi: float) -> None:
    t = np.linspace(0.0, 2.0, 801)
    full = _prop(*_signal(1.0, t), chi=chi)
    half = _prop(*_signal(0.5, t), chi=chi)
    for a, b in zip(full, half):
        np.testing.assert_allclose(b, 0.5 * a, rtol=0, atol=1e-15 * np.max(np.abs(a)))
    # superposition: the pitch of a sum of flaps is the sum of their pitches
    s1, s2 = _signal(1.0, t), _signal(0.3, t + 0.1)
    both = _prop(*(x + y for x, y in zip(s1, s2)), chi=chi)
    for a, b, c in zip(both, _prop(*s1, chi=chi), _prop(*s2, chi=chi)):
        np.testing.assert_allclose(a, b + c, rtol=0, atol=1e-14 * np.max(np.abs(a)))


@pytest.mark.parametrize("chi", [0.0, 0.6])
def test_rates_are_the_derivatives_of_the_pitch(chi: float) -> None:
    """theta_dot and theta_ddot against central differences of theta (O(h^2) error)."""
    h = 1e-5
    t = np.linspace(0.05, 1.0, 97)
    th, thd, thdd = _prop(*_signal(1.0, t), chi=chi)
    thp = _prop(*_signal(1.0, t + h), chi=chi)
    thm = _prop(*_signal(1.0, t - h), chi=chi)
    fd1 = (thp[0] - thm[0]) / (2 * h)
    fd2 = (thp[0] - 2 * th + thm[0]) / h**2
    np.testing.assert_allclose(fd1, thd, rtol=0, atol=1e-6 * np.max(np.abs(thd)))
    np.testing.assert_allclose(fd2, thdd, rtol=0, atol=1e-4 * np.max(np.abs(thdd)))
    fd3 = (thp[1] - thm[1]) / (2 * h)
    np.testing.assert_allclose(fd3, thdd, rtol=0, atol=1e-6 * np.max(np.abs(thdd)))


@pytest.mark.parametrize("chi", [0.0, 0.6, math.pi, -2.0])
def test_equals_the_fixed_law_at_the_reference_flap(chi: float) -> None:
    """phi = phi_ref cos wt: the two laws agree exactly, theta = theta0 sin(wt + chi) -- and at
    half the flap the proportional pitch is half of it, the fixed one unchanged."""
    ref = math.radians(4.0)
    t = np.linspace(0.0, 2.0 / F, 101)
    c, s = np.cos(W * t), np.sin(W * t)
    sig = (ref * c, -ref * W * s, -ref * W**2 * c, ref * W**3 * s)
    fixed = pitch_kinematics(*sig, F, TH0, chi)
    prop = _prop(*sig, chi=chi, ref=ref)
    for a, b in zip(fixed, prop):
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * TH0 * W * W)
    # the docstring's sign convention: chi = 0 is theta0 sin wt (nose into the stroke)
    np.testing.assert_allclose(prop[0], TH0 * np.sin(W * t + chi), rtol=0, atol=1e-14)
    half = tuple(0.5 * x for x in sig)
    np.testing.assert_allclose(_prop(*half, chi=chi, ref=ref)[0], 0.5 * prop[0], atol=1e-16)
    np.testing.assert_allclose(pitch_kinematics(*half, F, TH0, chi)[0], fixed[0], atol=1e-14)


def test_no_reference_frequency_no_pitch() -> None:
    sig = (np.array([0.01, -0.02]), np.array([0.3, 0.1]), np.array([1.0, 2.0]), np.zeros(2))
    for arr in _prop(*sig, chi=0.5, f=0.0):
        assert np.all(arr == 0.0)


def test_law_validation() -> None:
    with pytest.raises(ConfigError, match="pitch_law"):
        pitch_kinematics(0.0, 0.0, 0.0, 0.0, F, TH0, law="passive")
    for bad in (None, 0.0, -0.1, math.pi / 2, float("nan")):
        with pytest.raises(ConfigError, match="reference_flap"):
            BladeElementModel(0.03, 0.004, 10, TH0, pitch_law="proportional", reference_flap=bad)
    bem = BladeElementModel(0.03, 0.004, 10, TH0, pitch_law="proportional", reference_flap=0.05)
    assert bem.pitch_gain == pytest.approx(TH0 / 0.05)
    assert BladeElementModel(0.03, 0.004, 10, TH0).pitch_law == "fixed"  # a bare model: as before


def test_design_fields_are_validated(tmp_path: Path) -> None:
    d = load_design("baseline")
    assert d.pitch_law == "proportional"
    with pytest.raises(ConfigError, match="pitch_law"):
        d.replace(pitch_law="twist")
    for bad in (0.0, -0.01, math.radians(61.0), float("inf")):
        with pytest.raises(ConfigError, match="reference_flap"):
            d.replace(reference_flap=bad)
    src = (ROOT / "config" / "designs" / "baseline.yaml").read_text()
    for old, new, field in (
        ("{value: proportional,", "{value: wobbly,", "pitch_law"),
        ("reference_flap_deg: {value: 4.002,", "reference_flap_deg: {value: -1.0,",
         "reference_flap"),
        ("reference_flap_deg: {value: 4.002,", "reference_flap_deg: {value: lots,",
         "reference_flap"),
    ):
        assert old in src
        p = tmp_path / "bad.yaml"
        p.write_text(src.replace(old, new))
        with pytest.raises(ConfigError, match=field):
            load_design(str(p))
    # fixed: today's law, from the file
    p = tmp_path / "fixed.yaml"
    p.write_text(src.replace("{value: proportional,", "{value: fixed,"))
    assert load_design(str(p)).pitch_law == "fixed"


def test_a_file_without_a_reference_flap_gets_the_model_s() -> None:
    src = (ROOT / "config" / "designs" / "scarus_frenatus.yaml").read_text()
    lines = [x for x in src.splitlines() if "reference_flap_deg" not in x]
    assert len(lines) == len(src.splitlines()) - 1
    import tempfile

    with tempfile.TemporaryDirectory() as td:
        p = Path(td) / "no_ref.yaml"
        p.write_text("\n".join(lines) + "\n")
        d = load_design(str(p))
    assert d.reference_flap == pytest.approx(model_reference_flap(d), rel=1e-12)
    assert "computed at load" in d.provenance["reference_flap"]


@pytest.mark.parametrize("name", DESIGN_NAMES)
def test_shipped_reference_flap_is_the_model_s_6v_resonant_flap(name: str) -> None:
    """The YAML's reference flap is the design's own flap at 6 V at resonance, to 1 %: fails when
    the beam (or the calibration) changes and the file is not updated."""
    d = load_design(name)
    assert d.provenance["reference_flap"].startswith("est: derived")  # from the file
    phi6 = FinModel(d).peak_response(6.0)[2] if d.max_voltage >= 6.0 else None
    assert phi6 is not None
    assert model_reference_flap(d) == pytest.approx(phi6, rel=1e-12)
    assert d.reference_flap == pytest.approx(phi6, rel=0.01)


@pytest.mark.parametrize("name", DESIGN_NAMES)
def test_thrust_and_cruise_speed_grow_with_the_voltage(name: str) -> None:
    """At resonance, 2 / 4 / 6 V: the hover thrust and the cruise speed rise with the voltage
    (the fixed law's hover thrust of the fish fins barely did, and their cruise speed fell), and
    the 6 V point is the fixed law's (10 deg pitch at the reference flap, both laws)."""
    d = load_design(name)
    m = FinModel(d)
    f = m.resonance_frequency()
    thrust = [float(m.mean_thrust([0.0], v, f)[0]) for v in (2.0, 4.0, 6.0)]
    assert thrust[0] > 0.0
    assert thrust[0] < thrust[1] < thrust[2]
    speeds = [energy_summary(m, v)["cruise_speed_m_s"] for v in (2.0, 4.0, 6.0)]
    assert 0.0 < speeds[0] < speeds[1] < speeds[2]
    fixed = FinModel(d.replace(pitch_law="fixed"))
    t6 = float(fixed.mean_thrust([0.0], 6.0, f)[0])
    assert thrust[2] == pytest.approx(t6, rel=0.01)  # modal phi = atan(.) is not a pure cosine


@pytest.mark.parametrize("name", ["baseline", "gomphosus_varius"])
def test_a_switched_off_fin_stops_thrusting_with_its_flap(name: str) -> None:
    """Drive at resonance, 6 V, to the steady state, then 0 V. The flap rings down with the first
    wet mode's envelope exp(-t / tau), tau = 1 / (xi w_n) (higher modes and the coupling lag
    decay faster); every force term of the blade model is at least linear in the flap (added
    mass) or quadratic (circulatory), and the proportional pitch is linear in it, so from 3 tau
    after the switch-off the mean |thrust| is below exp(-3) of the driven one. The fixed law
    fails this: its pitch stays at theta0 while the flap decays."""
    d = load_design(name)
    m = FinModel(d)
    f = m.resonance_frequency()
    xi = float(m.damping_ratios()[0])
    tau = 1.0 / (xi * 2.0 * math.pi * float(m.natural_frequencies()[0]))
    dt = 1e-3
    sim = FinSimulator(d, dt=dt, reference_frequency=f)
    n_on = int(round(max(12.0 * tau, 30.0 / f) / dt))
    t = np.arange(1, n_on + 1) * dt
    on = sim.step_block(6.0 * np.sin(2.0 * math.pi * f * t), 0.0)
    period = int(round(1.0 / (f * dt)))
    driven = float(np.mean(np.abs(on.thrust[-2 * period:])))
    flap_on = float(np.max(np.abs(on.flapping_angle[-2 * period:])))
    off = sim.step_block(np.zeros(int(round(3.0 * tau / dt)) + 2 * period), 0.0)
    win = slice(-2 * period, None)
    flap_off = float(np.max(np.abs(off.flapping_angle[win])))
    assert flap_off < math.exp(-3.0) * flap_on  # the ring-down the bound rests on
    assert float(np.mean(np.abs(off.thrust[win]))) < math.exp(-3.0) * driven


def test_fin_design_reports_the_pitch_at_the_drive(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """``fin_design --json``: the law, the reference flap and the pitch amplitude at this drive
    (proportional: theta0 x flap / reference flap; fixed: theta0 at any flap)."""
    import json

    from ipmc_fin_ros.cli import fin_design

    def run_cli(design: str, volts: float) -> dict:
        assert fin_design.main(["--design", design, "--voltage", str(volts), "--speeds", "0",
                                "--json"]) == 0
        return json.loads(capsys.readouterr().out)

    d = load_design("gomphosus_varius")
    for volts in (2.0, 6.0):
        out = run_cli("gomphosus_varius", volts)
        assert out["pitch_law"] == "proportional"
        assert out["reference_flap_deg"] == pytest.approx(math.degrees(d.reference_flap))
        flap = math.radians(out["peak_flapping_angle_deg"])
        assert out["pitch_amplitude_deg"] == pytest.approx(10.0 * flap / d.reference_flap)
    assert out["pitch_amplitude_deg"] == pytest.approx(10.0, rel=0.01)  # 6 V: the paper's
    src = (ROOT / "config" / "designs" / "gomphosus_varius.yaml").read_text()
    p = tmp_path / "fixed.yaml"
    p.write_text(src.replace("{value: proportional,", "{value: fixed,"))
    out = run_cli(str(p), 2.0)
    assert out["pitch_law"] == "fixed" and out["pitch_amplitude_deg"] == pytest.approx(10.0)
