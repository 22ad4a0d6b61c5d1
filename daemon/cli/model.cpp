// overstep model: summary of a robot (joints and limits, mass, CoM height in the comfort pose, SSV
// collision model) and an SVG drawing of its SSVs (front and side views).
#include <cmath>
#include <cstdio>
#include <exception>
#include <fstream>
#include <string>

#include "args.hpp"
#include "command.hpp"
#include "overstep/model/collision_model.hpp"
#include "overstep/model/kinematics.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/viz/collision_svg.hpp"

namespace {

std::string limit(double v) {
  if (!std::isfinite(v)) return v > 0 ? "inf" : "-inf";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f", v);
  return buf;
}

int runModel(int argc, char** argv) {
  std::string robot, svg_path;
  overstep::cli::App app(
      "model",
      "Prints the joint list with limits, the total mass, the CoM height in the comfort pose and the\n"
      "SSV collision model (number of SSVs by type, self-collision pairs).");
  app.add_option("--robot", robot,
                 "A robot name (lola, planar5: robots/NAME/robot.yaml in the working directory,\n"
                 "$OVERSTEP_DATA_DIR, <prefix>/share/overstep) or a robot.yaml / folder")
      ->required()
      ->type_name("NAME|PATH");
  app.add_option("--svg", svg_path, "Also write front and side views of the SSV model in the comfort pose")
      ->type_name("FILE");
  if (auto rc = overstep::cli::parse(app, argc, argv)) return *rc;

  overstep::model::Model model;
  overstep::model::CollisionModel cmodel;
  try {
    model = overstep::model::loadRobot(robot);
    cmodel = overstep::model::CollisionModel::load(model);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "overstep model: cannot load robot '%s': %s\n", robot.c_str(), e.what());
    return 2;
  }

  namespace om = overstep::model;
  std::printf("robot: %s (%s)\n", model.name().c_str(), model.urdfPath().c_str());
  std::printf("degrees of freedom: %d (%s base%s)\n", model.nq(), model.floatingBase() ? "floating" : "fixed",
              model.floatingBase() ? ", 6 virtual joints" : "");
  std::printf("\n%-4s %-18s %-9s %10s %10s %10s %10s\n", "#", "joint", "type", "lower", "upper", "comfort",
              "v_max");
  for (int j = 0; j < model.nq(); ++j) {
    std::printf("%-4d %-18s %-9s %10s %10s %10.3f %10s\n", j, model.jointName(j).c_str(),
                model.jointType(j) == om::JointType::Revolute ? "revolute" : "prismatic",
                limit(model.qLower()[j]).c_str(), limit(model.qUpper()[j]).c_str(), model.qComfort()[j],
                limit(model.vMax()[j]).c_str());
  }
  om::Data data(model);
  om::forwardKinematics(model, data, model.qComfort());
  const om::Vec3 com = om::centerOfMass(model, data);
  std::printf("\ntotal mass: %.3f kg\n", model.totalMass());
  std::printf("CoM in the comfort pose: (%.3f, %.3f, %.3f) m, height %.3f m\n", com.x(), com.y(), com.z(),
              com.z());

  const auto counts = om::ssvTypeCounts(cmodel);
  std::printf("\ncollision model: %s\n", cmodel.source().c_str());
  std::printf("SSVs: %d (%d point, %d line, %d triangle) on %d links\n", cmodel.nparts(), counts[0], counts[1],
              counts[2], [&] {
                int n = 0;
                for (int l = 0; l < model.nlinks(); ++l) n += cmodel.partsOfLink(l).empty() ? 0 : 1;
                return n;
              }());
  std::printf("self-collision pairs: %d\n", cmodel.npairs());
  for (std::size_t g = 0; g < cmodel.pairGroupNames().size(); ++g) {
    int n = 0;
    for (const auto& p : cmodel.selfPairs()) n += p.group == static_cast<int>(g) ? 1 : 0;
    std::printf("  %-14s %d\n", cmodel.pairGroupNames()[g].c_str(), n);
  }
  om::CollisionData cd(cmodel, 0);
  om::updateCollisionGeometry(cmodel, model, data, cd);
  const double dmin = om::computeSelfDistances(cmodel, model, data, cd, false);
  if (cd.self_min_pair >= 0) {
    const auto& p = cmodel.selfPairs()[static_cast<std::size_t>(cd.self_min_pair)];
    std::printf("closest self pair in the comfort pose: %s - %s, %.3f m\n", cmodel.part(p.a).name.c_str(),
                cmodel.part(p.b).name.c_str(), dmin);
  }

  if (!svg_path.empty()) {
    const std::string doc = overstep::viz::collisionModelSvg(cmodel, model, model.qComfort(),
                                                  model.name() + ": SSV collision model, comfort pose");
    std::ofstream out(svg_path);
    if (!out || !(out << doc) || !out.flush()) {
      std::fprintf(stderr, "overstep model: cannot write '%s'\n", svg_path.c_str());
      return 1;
    }
    std::printf("\nwrote %s\n", svg_path.c_str());
  }
  return 0;
}

}  // namespace

OVERSTEP_COMMAND("model", "robot summary (joints, mass, CoM, SSV collision model); --svg draws it", runModel);
