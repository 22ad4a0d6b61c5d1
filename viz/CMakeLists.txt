# All SVG drawing (robot collision model, footstep plans and gait plots, perception top views).
# Only the CLI (`overstep`) links it; the service does not draw.
overstep_module(NAME viz DEPENDS model sim planning)
