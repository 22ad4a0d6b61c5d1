# The simulated world: scene files (parsing, OBJ meshes, ground truth), the Embree camera renderer
# and the accuracy of perception results against the ground truth. Perception never links it.
overstep_module(NAME sim DEPENDS model LIBS embree yaml-cpp spdlog::spdlog)
