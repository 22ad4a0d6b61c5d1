# The walking runtime: one pipeline from a world (step surfaces, obstacles) and a robot to a
# walked pattern — footstep plan, walking pattern, kinematic evaluation, multi-body ZMP feedback,
# the 1 kHz control stage and the pattern hand-over to it — used by `overstep walk`, `overstep
# plan` and overstepd's walking stage.
overstep_module(NAME runtime DEPENDS model control sim planning)
