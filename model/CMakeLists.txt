overstep_module(NAME model
  LIBS Eigen3::Eigen overstep::urdfdom yaml-cpp fcl spdlog::spdlog Threads::Threads)
