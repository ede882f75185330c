"""``CircuitStepper.step_block`` reuses the last ``predict`` only when nothing has changed."""

from __future__ import annotations

import math

import numpy as np

from ipmc_fin_ros.physics import load_design
from ipmc_fin_ros.physics.electrical import CircuitStepper, strip_circuit


def _stepper() -> CircuitStepper:
    d = load_design("baseline")
    assert d.electrical is not None
    return CircuitStepper(strip_circuit(d), 1e-3, d.electrical.n_sections)


def _volts(n: int, phase: float = 0.0) -> np.ndarray:
    return 6.0 * np.sin(2 * math.pi * 2.8 * np.arange(1, n + 1) * 1e-3 + phase)


def test_reuse_equals_fresh_computation() -> None:
    a, b = _stepper(), _stepper()
    for k in range(5):
        v = _volts(100, k)
        pred = a.predict(v)
        got = a.step_block(v)  # reused
        want = b.step_block(v)  # computed
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(pred, want)
        assert got is not pred  # the caller's copy
        np.testing.assert_array_equal(a.get_state()["modal"], b.get_state()["modal"])
        assert a.last_voltage == b.last_voltage


def test_stale_prediction_is_not_reused() -> None:
    v = _volts(100)
    # other voltages than predicted
    a, b = _stepper(), _stepper()
    a.predict(v)
    w = v.copy()
    w[50] += 1.0
    np.testing.assert_array_equal(a.step_block(w), b.step_block(w))
    # the state moved after the prediction (advance_state, set_state, reset)
    for change in ("advance", "set_state", "reset"):
        a, b = _stepper(), _stepper()
        a.step_block(v)
        b.step_block(v)
        a.predict(v)
        if change == "advance":
            a.advance_state(2.0)
            b.advance_state(2.0)
        elif change == "set_state":
            st = b.get_state()
            st["modal"] = st["modal"] * 0.5
            a.set_state(st)
            b.set_state(st)
        else:
            a.reset()
            b.reset()
        np.testing.assert_array_equal(a.step_block(v), b.step_block(v))
    # a prediction is used once: stepping the same voltages again starts from the new state
    a, b = _stepper(), _stepper()
    a.predict(v)
    a.step_block(v)
    b.step_block(v)
    np.testing.assert_array_equal(a.step_block(v), b.step_block(v))
