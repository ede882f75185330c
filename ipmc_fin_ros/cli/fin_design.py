"""``fin_design``: one fin design (resonance, deflection, flap, thrust, current, power, COT).

Examples
--------
::

    fin_design --design baseline
    fin_design --design scarus_frenatus --voltage 6 --speeds 0,0.3,0.6,0.9 --json
    fin_design --design baseline --thickness 0.3e-3 --coefficients flatplate_highre
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np

from ipmc_fin_ros.cli import OneLineParser, parse_float, parse_float_list, run
from ipmc_fin_ros.physics.design import RANGES, check_voltage, load_design
from ipmc_fin_ros.physics.energy import energy_summary, energy_text
from ipmc_fin_ros.physics.response import FinModel

__all__ = ["main"]

PROG = "fin_design"


def _parser() -> OneLineParser:
    ap = OneLineParser(prog=PROG, description=__doc__.split("\n")[0] if __doc__ else None)
    ap.add_argument("--design", default="baseline", help="design name or YAML path")
    ap.add_argument("--thickness", help="override thickness h [m]")
    ap.add_argument("--voltage", help="drive amplitude [V] (default: the design's)")
    ap.add_argument(
        "--speeds",
        default="0,0.1,0.2,0.3,0.45,0.6,0.75,0.9",
        help="forward speeds [m/s], comma-separated",
    )
    ap.add_argument("--coefficients", help="force-coefficient set (default: the design's)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    return ap


def main(argv: list[str] | None = None) -> int:
    """Entry point.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success, 2 on a user error.
    """
    args = _parser().parse_args(argv)

    def body() -> int:
        design = load_design(args.design)
        if args.thickness is not None:
            lo, hi, unit = RANGES["thickness"]
            design = design.replace(
                thickness=parse_float(args.thickness, "thickness", lo, hi, unit)
            )
        if args.coefficients is not None:
            design = design.replace(force_coefficients=args.coefficients)
        if args.voltage is not None:
            v = parse_float(args.voltage, "voltage", 0.0, design.max_voltage, "V")
        else:
            v = design.drive_voltage
        check_voltage(v, design)
        speeds = parse_float_list(args.speeds, "speeds", 0.0, 5.0, "m/s")
        model = FinModel(design)
        fn = model.natural_frequencies()
        zeta = model.damping_ratios()
        fr, tip, flap = model.peak_response(v)
        # the pitch amplitude at this flap (docs/blade.md section 2): proportional to it, or fixed
        pitch = design.pitch_amplitude
        if design.pitch_law == "proportional":
            pitch *= flap / design.reference_flap
        cm = model.mean_forces(np.array(speeds), v, fr)
        thrust = np.atleast_1d(cm.thrust)
        out = {
            "design": design.name,
            "coefficient_set": design.force_coefficients,
            "hydro_function": design.hydro_function,
            "voltage_v": v,
            "length_m": design.length,
            "chord_m": design.chord,
            "thickness_m": design.thickness,
            "youngs_modulus_pa": design.youngs_modulus,
            "natural_frequency_hz": float(fn[0]),
            "natural_frequencies_hz": [float(x) for x in fn],
            "damping_ratios": [float(x) for x in zeta],
            "resonance_frequency_hz": fr,
            "peak_tip_deflection_m": tip,
            "peak_flapping_angle_deg": math.degrees(flap),
            "pitch_law": design.pitch_law,
            "reference_flap_deg": math.degrees(design.reference_flap),
            "pitch_amplitude_deg": math.degrees(pitch),
            "speeds_m_s": speeds,
            "mean_thrust_n": [float(x) for x in thrust],
            "mean_thrust_pair_n": [2.0 * float(x) for x in thrust],
            "mean_power_w": [float(x) for x in np.atleast_1d(cm.power)],
            "froude_efficiency": [
                float(x) if math.isfinite(x) else None for x in np.atleast_1d(cm.efficiency)
            ],
            "thrust_note": "cycle mean of ONE fin at the resonance frequency; pair = 2 x",
        }
        energy = energy_summary(model, v, fr)  # current, power, efficiency, cost of transport
        out.update(energy)
        if args.json:
            print(json.dumps(out))
            return 0
        w = sys.stdout.write
        w(
            f"design {design.name}: L = {design.length * 1e3:.2f} mm, "
            f"c = {design.chord * 1e3:.2f} mm, "
            f"h = {design.thickness * 1e3:.3f} mm, E = {design.youngs_modulus / 1e9:.4g} GPa\n"
        )
        w(
            "wet natural frequencies: "
            + ", ".join(f"{x:.3f}" for x in fn)
            + " Hz  (damping ratios "
            + ", ".join(f"{z:.3f}" for z in zeta)
            + ")\n"
        )
        w(f"resonance (peak |w_tip/V|): {fr:.3f} Hz\n")
        w(
            f"at {v:g} V: peak tip deflection {tip * 1e3:.3f} mm, flapping angle "
            f"{math.degrees(flap):.2f} deg\n"
        )
        w(
            f"pitch ({design.pitch_law}): {math.degrees(pitch):.2f} deg"
            + (
                f" ({math.degrees(design.pitch_amplitude):g} deg at the reference flap "
                f"{math.degrees(design.reference_flap):.3f} deg)\n"
                if design.pitch_law == "proportional"
                else " at any flap\n"
            )
        )
        w(
            "mean thrust over a full cycle, one fin, coefficient set "
            f"'{design.force_coefficients}':\n"
        )
        for s, t in zip(speeds, thrust):
            w(f"  U = {s:5.2f} m/s : {t * 1e3:+.4f} mN  (pair {2 * t * 1e3:+.4f} mN)\n")
        w(energy_text(energy))
        return 0

    return run(body, PROG)


if __name__ == "__main__":
    raise SystemExit(main())
