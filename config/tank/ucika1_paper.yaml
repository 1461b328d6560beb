# What the paper reports as MEASURED in the water tank (Section 7, last paragraph, and the
# Conclusion). Model-only numbers of the paper (transient 30 s, lateral amplitude 0.025 m,
# fin amplitude 18.7 deg) are simulation results, not measurements, and are not listed here.
# Format: docs/analysis.md ("Summary YAML").
description: UC-Ika 1 water-tank test reported in the paper (Int. J. Adv. Robotic Systems, 2015)
source: "The Kinematics and Dynamics of Undulatory Motion of a Tuna-mimetic Robot, Int. J. Adv. Robotic Systems (2015), DOI 10.5772/60059"
quantities:
  cruise_speed:
    value: 0.29
    unit: m/s
    source: "paper, DOI 10.5772/60059, Section 7: 'The test proved that the robot has a cruising speed of 0.29 m/s.'"
  yaw_amplitude:
    value: 5.56
    unit: deg
    source: "paper, DOI 10.5772/60059, Section 7: 'it also swings slightly around its centre of mass with an amplitude of 5.56 degrees'"
  lateral_amplitude:
    value: null
    unit: m
    source: "paper, DOI 10.5772/60059, Section 7: 'A slight translational motion of the robot along the Y axis is also detected'"
    note: slight lateral motion detected in the tank; no value reported
