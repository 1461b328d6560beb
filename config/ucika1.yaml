# UC-Ika 1 model parameters: the file to edit (ROS 2 params-file format).
# One file feeds the model core, every node (--ros-args --params-file) and the offline tools.
#
# `profile` names the parameter set to start from (config/profiles/<name>.yaml):
#   paper       the equations as printed (reproduces the paper's figures; not energy-consistent)
#   physical    energy-consistent (body-frame drag, eq. 26's lever from the fin joint, eq. 25's
#               transmitted moment) with body added mass, finite-span fin and lift stall
#   calibrated  physical, with C_Dx and I0 fitted to the tank's speed and yaw swing (default)
# Every value set below overrides the profile's; leave a value out to keep the profile's.
# `--profile NAME` on the command line (ucika simulate, run, reproduce, fit, sweep) replaces
# the profile line; fish_sim, motor_driver and the recorder read the same `profile` parameter.
# Names, units and allowed values of every parameter: docs/model.md and the profile files.
/**:
  ros__parameters:
    profile: calibrated
    # Overrides, for example:
    # drag:
    #   cx: 0.45                  # body drag coefficient along X, CDx (eq. 14)
    # scenario:
    #   duration: 60.0            # s
