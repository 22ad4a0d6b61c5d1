// YAML for PipelineParams: one table of (section, key, field) drives parsing and printing, so the
// two can never disagree.
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <fstream>
#include <functional>
#include <sstream>
#include <stdexcept>
#include <variant>

#include "overstep/model/text.hpp"
#include "overstep/perception/pipeline.hpp"

namespace overstep::perception {

namespace {

using FieldPtr = std::variant<double*, int*, bool*>;
struct Field {
  std::string key;
  FieldPtr ptr;
};
struct Section {
  std::string name;
  std::vector<Field> fields;
};

std::vector<Section> table(PipelineParams& p) {
  auto& pr = p.projection;
  auto& n = p.normals;
  auto& s = p.surfaces;
  auto& o = p.obstacles;
  auto& f = p.fit;
  auto& t = p.tracking;
  auto& u = p.fusion;
  return {
      {"projection", {{"stride", &pr.stride}, {"min_range", &pr.min_range}, {"max_range", &pr.max_range}}},
      {"normals", {{"smoothing_radius", &n.smoothing_radius}, {"step", &n.step}, {"edge_threshold", &n.edge_threshold}}},
      {"surfaces",
       {{"max_tilt_deg", &s.max_tilt_deg}, {"normal_similarity_deg", &s.normal_similarity_deg},
        {"min_plane_distance", &s.min_plane_distance}, {"noise_sigmas", &s.noise_sigmas},
        {"max_plane_distance", &s.max_plane_distance}, {"neighbour_gap", &s.neighbour_gap},
        {"min_points", &s.min_points}, {"min_area", &s.min_area}, {"merge_angle_deg", &s.merge_angle_deg},
        {"merge_offset", &s.merge_offset}, {"merge_gap", &s.merge_gap},
        {"simplify_tolerance", &s.simplify_tolerance}, {"noise_a", &s.noise.a}, {"noise_b", &s.noise.b},
        {"noise_z0", &s.noise.z0},
        {"noise_disparity_step", &s.noise.disparity_step}, {"noise_baseline", &s.noise.baseline}}},
      {"obstacles",
       {{"min_keep_height", &o.min_keep_height}, {"noise_sigmas", &o.noise_sigmas},
        {"max_height", &o.max_height}, {"support_margin", &o.support_margin}, {"riser_margin", &o.riser_margin},
        {"cluster_distance", &o.cluster_distance}, {"neighbourhood", &o.neighbourhood},
        {"min_points", &o.min_points}, {"max_points", &o.max_points}, {"noise_a", &o.noise.a},
        {"noise_b", &o.noise.b}, {"noise_z0", &o.noise.z0},
        {"noise_disparity_step", &o.noise.disparity_step}, {"noise_baseline", &o.noise.baseline}}},
      {"fit",
       {{"margin", &f.margin}, {"split_ratio", &f.split_ratio}, {"split_fill", &f.split_fill}, {"split_gain", &f.split_gain},
        {"max_depth", &f.max_depth}, {"min_split_extent", &f.min_split_extent},
        {"extend_to_support", &f.extend_to_support}, {"support_gap", &f.support_gap},
        {"footprint_cell", &f.footprint_cell}, {"max_pca_points", &f.max_pca_points}}},
      {"tracking",
       {{"gate", &t.gate}, {"max_centroid_distance", &t.max_centroid_distance}, {"confirm_hits", &t.confirm_hits},
        {"max_misses", &t.max_misses}, {"tentative_max_misses", &t.tentative_max_misses},
        {"max_age_s", &t.max_age_s}, {"surface_angle_deg", &t.surface_angle_deg},
        {"surface_offset", &t.surface_offset}, {"surface_gap", &t.surface_gap},
        {"surface_confirm_hits", &t.surface_confirm_hits}, {"surface_max_age_s", &t.surface_max_age_s}}},
      {"fusion",
       {{"enabled", &u.enabled}, {"threaded", &u.threaded}, {"every_n_frames", &u.every_n_frames},
        {"resolution", &u.resolution}, {"max_range", &u.max_range}, {"point_stride", &u.point_stride},
        {"prob_hit", &u.prob_hit}, {"prob_miss", &u.prob_miss}, {"clamp_min", &u.clamp_min},
        {"clamp_max", &u.clamp_max}, {"min_free_voxels", &u.min_free_voxels}}},
  };
}

using overstep::model::editDistance;

template <class Names>
std::string nearest(const std::string& key, const Names& names) {
  std::string best;
  std::size_t bd = 1000;
  for (const auto& n : names) {
    const std::size_t d = editDistance(key, n);
    if (d < bd) { bd = d; best = n; }
  }
  return best;
}

[[noreturn]] void fail(const std::string& name, const YAML::Node& node, const std::string& key, const std::string& msg) {
  const YAML::Mark m = node.Mark();
  std::ostringstream os;
  os << name << ":" << (m.line + 1) << ":" << (m.column + 1) << ": " << key << ": " << msg;
  throw std::runtime_error(os.str());
}

void checkRange(const std::string& name, const YAML::Node& node, const std::string& key, bool ok, const char* what) {
  if (!ok) fail(name, node, key, what);
}

void validate(const PipelineParams& p, const std::string& name, const YAML::Node& root) {
  auto chk = [&](bool ok, const char* key, const char* what) { checkRange(name, root, key, ok, what); };
  chk(p.projection.stride >= 1 && p.projection.stride <= 8, "projection.stride", "must be in 1..8");
  chk(p.projection.min_range >= 0 && p.projection.max_range > p.projection.min_range, "projection.max_range",
      "must be greater than min_range >= 0");
  chk(p.surfaces.max_tilt_deg > 0 && p.surfaces.max_tilt_deg < 90, "surfaces.max_tilt_deg", "must be in (0, 90)");
  chk(p.surfaces.max_plane_distance > 0, "surfaces.max_plane_distance", "must be > 0");
  chk(p.obstacles.min_keep_height >= 0, "obstacles.min_keep_height", "must be >= 0");
  chk(p.obstacles.noise.disparity_step >= 0 && p.obstacles.noise.baseline > 0, "obstacles.noise_baseline",
      "must be > 0 (and noise_disparity_step >= 0)");
  chk(p.obstacles.cluster_distance > 0, "obstacles.cluster_distance", "must be > 0");
  chk(p.obstacles.min_points >= 1, "obstacles.min_points", "must be >= 1");
  chk(p.fit.margin >= 0, "fit.margin", "must be >= 0");
  chk(p.fit.max_depth >= 0 && p.fit.max_depth <= 6, "fit.max_depth", "must be in 0..6");
  chk(p.tracking.confirm_hits >= 1, "tracking.confirm_hits", "must be >= 1");
  chk(p.fusion.resolution > 0.005, "fusion.resolution", "must be > 0.005 m");
  chk(p.fusion.every_n_frames >= 1, "fusion.every_n_frames", "must be >= 1");
}

}  // namespace

PipelineParams parsePipelineParams(std::string_view yaml, const std::string& name) {
  PipelineParams p;
  YAML::Node root;
  try {
    root = YAML::Load(std::string(yaml));
  } catch (const YAML::Exception& e) {
    std::ostringstream os;
    os << name << ":" << (e.mark.line + 1) << ":" << (e.mark.column + 1) << ": " << e.msg;
    throw std::runtime_error(os.str());
  }
  if (root.IsNull()) return p;
  if (!root.IsMap()) fail(name, root, "<root>", "expected a mapping of sections");
  auto sections = table(p);
  std::vector<std::string> section_names;
  for (const auto& s : sections) section_names.push_back(s.name);
  for (const auto& kv : root) {
    const std::string sec = kv.first.as<std::string>();
    auto it = std::find_if(sections.begin(), sections.end(), [&](const Section& s) { return s.name == sec; });
    if (it == sections.end())
      fail(name, kv.first, sec, "unknown section (did you mean '" + nearest(sec, section_names) + "'?)");
    if (!kv.second.IsMap()) fail(name, kv.second, sec, "expected a mapping");
    std::vector<std::string> keys;
    for (const auto& f : it->fields) keys.push_back(f.key);
    for (const auto& e : kv.second) {
      const std::string key = e.first.as<std::string>();
      const std::string path = sec + "." + key;
      auto fit = std::find_if(it->fields.begin(), it->fields.end(), [&](const Field& f) { return f.key == key; });
      if (fit == it->fields.end())
        fail(name, e.first, path, "unknown key (did you mean '" + nearest(key, keys) + "'?)");
      try {
        std::visit([&](auto* ptr) { *ptr = e.second.as<std::remove_pointer_t<decltype(ptr)>>(); }, fit->ptr);
      } catch (const YAML::Exception&) {
        const char* want = std::holds_alternative<double*>(fit->ptr) ? "a number"
                           : std::holds_alternative<int*>(fit->ptr)  ? "an integer"
                                                                     : "true or false";
        fail(name, e.second, path, std::string("expected ") + want);
      }
    }
  }
  validate(p, name, root);
  return p;
}

PipelineParams loadPipelineParams(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(file.string() + ": cannot open");
  std::stringstream ss;
  ss << in.rdbuf();
  return parsePipelineParams(ss.str(), file.string());
}

std::string toYaml(const PipelineParams& params) {
  PipelineParams p = params;
  std::ostringstream os;
  os.precision(10);
  for (const auto& s : table(p)) {
    os << s.name << ":\n";
    for (const auto& f : s.fields) {
      os << "  " << f.key << ": ";
      std::visit(
          [&](auto* ptr) {
            if constexpr (std::is_same_v<decltype(ptr), bool*>) os << (*ptr ? "true" : "false");
            else os << *ptr;
          },
          f.ptr);
      os << "\n";
    }
  }
  return os.str();
}

}  // namespace overstep::perception
