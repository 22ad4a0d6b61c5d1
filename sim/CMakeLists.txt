# The simulated world: scene files (parsing, OBJ meshes, ground truth), the Embree camera renderer
# and the accuracy of perception results against the ground truth, and the `mujoco` physics hardware
# backend (it implements control's hardware interface). Perception never links it.
overstep_module(NAME sim DEPENDS model control LIBS embree yaml-cpp spdlog::spdlog mujoco::mujoco)
