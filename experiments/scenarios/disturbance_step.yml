# The demo's scenario (libcosim's format, read by `cosim run --scenario`): on top of the
# paper's sinusoidal disturbance, a step of 30 N.m on joint 1 from 5 s to 7 s, which the
# backstepping controller's adaptive estimate must follow.
defaults:
  model: plant
  variable: tau_d1
events:
  - time: 5.0
    action: override
    value: 30.0
  - time: 7.0
    action: reset
