# The step length as a control input (Sec. 5.2-5.3, Fig. 4): the target
# sl_d goes 0.15 -> 0.19 -> 0.13 -> 0.17 m during one walk on level ground.
# Pass: no fall, and the measured steps within 5 mm of each target by the
# third step after its change.
steps: 32
gait:
  step_length_m: 0.15
  initial_step_length_m: 0.15
  step_length_schedule:
    - {after_step: 6, step_length_m: 0.19}
    - {after_step: 14, step_length_m: 0.13}
    - {after_step: 22, step_length_m: 0.17}
