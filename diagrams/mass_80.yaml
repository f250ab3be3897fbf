# Sec. 6.4, Fig. 11: torso, thighs and shins at 80 % of their mass (and
# inertia); the controller's internal model stays nominal.
# Pass: no fall over the 20 steps and the contact constraints.
steps: 20
plant:
  model:
    torso: {mass: 0.8, inertia: 0.8}
    thigh: {mass: 0.8, inertia: 0.8}
    shin: {mass: 0.8, inertia: 0.8}
