# The paper's literal Table I values (Task 1), L_z = L_k = 0.001.
#
# Not the default: the paper gives no unit for pixels or scale for theta. In our normalised
# image coordinates (x_bar = (x - c)/1000) 0.001 makes the adaptation negligible -- the run is
# practically the ablation -- and in raw pixels the same numbers diverge for almost every random
# camera (docs/architecture.md, "Units"). Kept so that claim can be checked: gym.make(..., controller="paper_literal").
K_p: [2.0, 2.0]
c_d: 1.0
L_z: 0.001
L_k: 0.001
n_k: 15
