# Sec. 6.4, Fig. 11: torso, thighs and shins at 120 % of their mass (and
# inertia); the controller's internal model stays nominal.
# Pass: no fall over the 20 steps and the contact constraints.
steps: 20
plant:
  model:
    torso: {mass: 1.2, inertia: 1.2}
    thigh: {mass: 1.2, inertia: 1.2}
    shin: {mass: 1.2, inertia: 1.2}
