# Fin inspired by the pectoral fin of Stethojulis trilineata (paper Figs 16-20)
# Values: status paper | lit | est | calibrated (see config/materials.yaml and config/calibration.yaml).
name: stethojulis_trilineata
description: "Fin inspired by the pectoral fin of Stethojulis trilineata (paper Figs 16-20)"
geometry:
  length:    {value: 0.0206, unit: m, status: est, source: "physics.md section 3 estimate (leading-edge span / tip chord; morphometric data not reachable)"}
  chord:     {value: 0.0076, unit: m, status: est, source: "physics.md section 3 estimate (leading-edge span / tip chord; morphometric data not reachable)"}
  thickness: {value: 0.5e-3, unit: m, status: paper, source: "paper: all fish fins 0.5 mm"}
material: ipmc_nafion_pt     # config/materials.yaml; E and d0 come from config/calibration.yaml
water: fresh_water
kinematics:
  pitch_amplitude_deg: {value: 10.0, unit: deg, status: paper, source: "paper: pitch amplitude 10 deg, leading-edge pitching axis (reached at the reference flap below: the 6 V resonant operating point)"}
  pitch_phase_deg: {value: 0.0, unit: deg, status: est, source: "physics.md section 2: pitch in quadrature with the flap, leading edge into the stroke (feathering); the paper states no phase"}
  pitch_law: {value: proportional, status: est, source: "docs/blade.md section 2: the IPMC strip has no pitch actuator; its pitch is passive, coupled twist that scales with the flap (pitch = pitch_amplitude x flap / reference_flap); 'fixed' = the full pitch at any flap, the paper's prescribed kinematics, kept for comparison"}
  reference_flap_deg: {value: 0.8866, unit: deg, status: est, source: "derived: this design's own model flap amplitude atan(|w_tip|/L) at 6 V at its resonance (ipmc_fin_ros.physics.response.model_reference_flap), so that the pitch is the paper's 10 deg at the 6 V resonant operating point; test/physics/test_design.py checks it against the model to 1 %"}
  shape: {value: modal, status: est, source: "blade elements move with the beam's own deflected shape (modal sum); 'rigid' = the paper's rigid plate rotating by atan(w_tip/L)"}
model:
  n_modes: 3                 # clamped-free Euler-Bernoulli modes
  n_elements: 20             # blade elements along the span
  hydro_function: sader      # sader | four_coefficient (paper eq 5)
  force_coefficients: dickinson1999
  blade_model: v2            # v2 (issue 11) | v1 (the blade model before it, for comparison)
  static_correction: true    # quasi-static residual of the truncated modes
drive:
  voltage:       {value: 6.0, unit: V, status: paper, source: "paper: 2, 4, 6 V; fish fins at 6 V"}
  max_voltage:   {value: 10.0, unit: V, status: est, source: "model-side bound; hardware limits live in the drive safety layer"}
  max_frequency: {value: 1000.0, unit: Hz, status: est, source: "well above the modes used; Sader fit valid to Re = 1e4"}
electrical:                  # distributed RC line of the strip (ipmc_fin_ros/physics/electrical.py)
  capacitance_per_area: {value: 20.0, unit: F/m^2, status: est, source: "double-layer capacitance of Pt-Nafion IPMC, order of the 1-10 mF/cm^2 (10-100 F/m^2) boosted by electrode roughness (Aureli, Lin & Porfiri 2009 J. Appl. Phys. 105:104911; Porfiri 2008 J. Appl. Phys. 104:104915: independent of h); 2 mF/cm^2 chosen, not measured for this strip"}
  sheet_resistance:     {value: 0.5, unit: ohm/sq, status: est, source: "Pt (or Pt + Au) electrode of a multiply plated IPMC, order 0.1-1 ohm/sq (distributed surface resistance: Shahinpoor & Kim 2001 Smart Mater. Struct. 10:819; Punning, Kruusmaa & Aabloo 2007 Sens. Actuators A 133:200); not measured for this strip"}
  ion_resistivity:      {value: 0.8715, unit: ohm m, status: est, source: "derived: chosen so that the baseline strip's mean double-layer charge has the low-frequency delay of a first-order lag at the coupling corner f_c = 18 Hz (consistency with d(w); ipmc_fin_ros.physics.electrical.consistent_ion_resistivity); = 0.0115 S/cm, at the low end of hydrated cation-form Nafion (about 0.01-0.1 S/cm)"}
  leakage_resistivity:  {value: 50.0, unit: ohm m, status: est, source: "linearised faradaic/electronic leakage through the thickness (Cha, Aureli & Porfiri 2012 J. Appl. Phys. 111:124901: faradaic element parallel to the double layer); 50 ohm m gives about 11 mA/cm^2 at 1 V DC for h = 0.18 mm; not measured"}
  contact_resistance:   {value: 0.1, unit: ohm, status: est, source: "gold-plated clamp contacts and leads"}
  n_sections: 12             # ladder sections of the time-domain model
