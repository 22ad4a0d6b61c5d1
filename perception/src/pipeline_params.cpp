// YAML for PipelineParams: one declaration (describe) drives parsing, printing and the documented
// defaults, so they can never disagree.
#include <yaml-cpp/yaml.h>

#include <sstream>
#include <stdexcept>

#include "overstep/model/binder.hpp"
#include "overstep/perception/pipeline.hpp"

namespace overstep::perception {

namespace {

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
  chk(p.fit.noise_sigmas >= 0, "fit.noise_sigmas", "must be >= 0");
  chk(p.fit.rank_points >= 1, "fit.rank_points", "must be >= 1");
  chk(p.fit.primitive_rms >= 0 && p.fit.primitive_rms_sigmas >= 0 && p.fit.primitive_rms_rel >= 0, "fit.primitive_rms",
      "primitive_rms, primitive_rms_sigmas and primitive_rms_rel must be >= 0");
  chk(p.fit.rod_elongation >= 1, "fit.rod_elongation", "must be >= 1");
  chk(p.fit.max_depth >= 0 && p.fit.max_depth <= 6, "fit.max_depth", "must be in 0..6");
  chk(p.tracking.confirm_hits >= 1, "tracking.confirm_hits", "must be >= 1");
  chk(p.tracking.keep_volume_slack >= 0, "tracking.keep_volume_slack", "must be >= 0");
  chk(p.tracking.keep_shrink >= 0 && p.tracking.keep_shrink <= 1, "tracking.keep_shrink", "must be in 0..1");
  chk(p.tracking.keep_margin >= 0, "tracking.keep_margin", "must be >= 0");
  chk(p.fusion.resolution > 0.005, "fusion.resolution", "must be > 0.005 m");
  chk(p.fusion.every_n_frames >= 1, "fusion.every_n_frames", "must be >= 1");
}

}  // namespace

void describe(model::Binder& b, PipelineParams& p) {
  b.section("projection", "Depth image to organised cloud.", [&](model::Binder& s) {
    s.integer("stride", p.projection.stride).range(1, 8).describe("Decimation of the grid used for segmentation (1 = every pixel).");
    s.number("min_range", p.projection.min_range).inUnit("m").describe("Nearer depth is ignored.");
    s.number("max_range", p.projection.max_range).inUnit("m").describe("Background cut (lepp3: 4.2 m).");
  });
  b.section("normals", "Normals on the image grid.", [&](model::Binder& s) {
    s.integer("smoothing_radius", p.normals.smoothing_radius).inUnit("grid cells").describe("Edge-aware box filter of depth before differencing.");
    s.integer("step", p.normals.step).inUnit("grid cells").describe("Between the neighbours that span the tangent plane.");
    s.number("edge_threshold", p.normals.edge_threshold).inUnit("m").describe("At 1 m depth, grows with z^2: larger jumps are depth edges.");
  });
  b.section("surfaces", "Step surfaces (convex polygons) grown from the cloud.", [&](model::Binder& s) {
    s.number("max_tilt_deg", p.surfaces.max_tilt_deg).describe("A step surface's normal is within this of vertical.");
    s.number("normal_similarity_deg", p.surfaces.normal_similarity_deg).describe("A cell joins a region when its normal is this close.");
    s.number("min_plane_distance", p.surfaces.min_plane_distance).inUnit("m").describe("Inlier band is max(this, noise_sigmas σ(z) |cos|).");
    s.number("noise_sigmas", p.surfaces.noise_sigmas).describe("Band in units of the depth noise along the normal.");
    s.number("max_plane_distance", p.surfaces.max_plane_distance).inUnit("m").describe("Band cap: stays below the obstacle keep height.");
    s.number("neighbour_gap", p.surfaces.neighbour_gap).inUnit("m").describe("At 1 m depth (×z, ×stride): larger gaps break regions.");
    s.integer("min_points", p.surfaces.min_points).describe("Cells (of the decimated grid) for a surface.");
    s.number("min_area", p.surfaces.min_area).inUnit("m²").describe("Polygon area for a surface.");
    s.number("merge_angle_deg", p.surfaces.merge_angle_deg).describe("Coplanar regions merge (lepp3: 4°).");
    s.number("merge_offset", p.surfaces.merge_offset).inUnit("m").describe("And within this height (lepp3: 1 cm).");
    s.number("merge_gap", p.surfaces.merge_gap).inUnit("m").describe("Only when their polygons are this close.");
    s.number("simplify_tolerance", p.surfaces.simplify_tolerance).inUnit("m").describe("Hull vertices this close to a chord are dropped.");
    s.number("noise_a", p.surfaces.noise.a).inUnit("m").describe("Depth noise σ(z) = a + b (z - z0)² (Nguyen 2012): a.");
    s.number("noise_b", p.surfaces.noise.b).inUnit("1/m").describe("Depth noise: b.");
    s.number("noise_z0", p.surfaces.noise.z0).inUnit("m").describe("Depth noise: z0.");
    s.number("noise_disparity_step", p.surfaces.noise.disparity_step).inUnit("px").describe("0 = no quantisation.");
    s.number("noise_baseline", p.surfaces.noise.baseline).inUnit("m").describe("Projector to camera.");
  });
  b.section("obstacles", "Obstacle points outside the floor's noise band, clustered.", [&](model::Binder& s) {
    s.number("min_keep_height", p.obstacles.min_keep_height).inUnit("m").describe("Points lower than this are never obstacle points.");
    s.number("noise_sigmas", p.obstacles.noise_sigmas).describe("Cut height = max(min_keep, k σ(z) |cos|).");
    s.number("max_height", p.obstacles.max_height).inUnit("m").describe("Above the support; higher points are ignored.");
    s.number("support_margin", p.obstacles.support_margin).inUnit("m").describe("A surface supports points this far outside its polygon.");
    s.number("riser_margin", p.obstacles.riser_margin).inUnit("m").describe("When > 0, points this close to a higher surface and below its top count as that surface's riser, not as obstacle points. 0 (default): raised surfaces are obstacles too, as in the scenes' ground truth (a platform is both a step surface and an obstacle).");
    s.number("cluster_distance", p.obstacles.cluster_distance).inUnit("m").describe("(lepp3: 3 cm); grows to 2.5 grid cells' footprint.");
    s.integer("neighbourhood", p.obstacles.neighbourhood).inUnit("grid cells").describe("Searched around each point when clustering.");
    s.integer("min_points", p.obstacles.min_points).atLeast(1).describe("Cells (decimated grid) per cluster.");
    s.integer("max_points", p.obstacles.max_points).describe("Larger clusters are kept, but split by the SSV fitter.");
    s.number("noise_a", p.obstacles.noise.a).inUnit("m").describe("Depth noise σ(z) = a + b (z - z0)² (Nguyen 2012): a.");
    s.number("noise_b", p.obstacles.noise.b).inUnit("1/m").describe("Depth noise: b.");
    s.number("noise_z0", p.obstacles.noise.z0).inUnit("m").describe("Depth noise: z0.");
    s.number("noise_disparity_step", p.obstacles.noise.disparity_step).inUnit("px").describe("0 = no quantisation.");
    s.number("noise_baseline", p.obstacles.noise.baseline).inUnit("m").describe("Projector to camera.");
  });
  b.section("fit", "SSV fitting of each obstacle cluster.", [&](model::Binder& s) {
    s.number("margin", p.fit.margin).inUnit("m").describe("Added to every radius (numerical safety).");
    s.number("split_ratio", p.fit.split_ratio).describe("Split when best volume > this × oriented-box volume.");
    s.number("split_fill", p.fit.split_fill).describe("Or when the points fill less than this of its major plane.");
    s.number("split_gain", p.fit.split_gain).describe("Keep a split when the parts' volume < this × the whole's.");
    s.integer("max_depth", p.fit.max_depth).range(0, 6).describe("At most 2^max_depth SSVs per cluster.");
    s.number("min_split_extent", p.fit.min_split_extent).inUnit("m").describe("Pieces shorter than this along an axis are not split across it.");
    s.boolean("extend_to_support", p.fit.extend_to_support).describe("Obstacles standing on a surface extend down to it.");
    s.number("support_gap", p.fit.support_gap).inUnit("m").describe("\"standing\" = lowest point at most this above the surface.");
    s.number("footprint_cell", p.fit.footprint_cell).inUnit("m").describe("Grid of the projected footprint points.");
    s.number("noise_sigmas", p.fit.noise_sigmas).describe("Radii grow by this × the depth noise σ at the cluster's nearest range.");
    s.integer("rank_points", p.fit.rank_points).describe("Points sampled to rank the candidate shapes (radii use all points).");
    s.integer("max_pca_points", p.fit.max_pca_points).describe("Points sampled for the axes (radii always use all points).");
    s.boolean("fit_primitives", p.fit.fit_primitives).describe("Fit a sphere and cylinders to the points; one that fits competes with the decomposition.");
    s.number("primitive_rms", p.fit.primitive_rms).inUnit("m").describe("A primitive fits when the points' rms distance to its surface is at most this ...");
    s.number("primitive_rms_sigmas", p.fit.primitive_rms_sigmas).describe("... plus this × the depth noise σ at the cluster's mean range ...");
    s.number("primitive_rms_rel", p.fit.primitive_rms_rel).describe("... plus this × its radius.");
    s.number("primitive_reach", p.fit.primitive_reach).inUnit("m").describe("A fitted sphere or lying cylinder whose lowest point is this (+ 3σ) near its support stands on it (no footprint).");
    s.number("rod_elongation", p.fit.rod_elongation).describe("A cylinder is also fitted along the principal axis when it is this many times the middle extent.");
  });
  b.section("tracking", "Tracking of obstacles and surfaces over frames.", [&](model::Binder& s) {
    s.number("gate", p.tracking.gate).inUnit("m").describe("Detection and track associate when their boxes grown by this overlap.");
    s.number("split_gate", p.tracking.split_gate).inUnit("m").describe("A detection left without a track joins a track updated this frame whose previous box, grown by this, holds it (one object seen as several clusters); < 0: never.");
    s.number("max_centroid_distance", p.tracking.max_centroid_distance).inUnit("m").describe("And their centroids are at most this far apart.");
    s.integer("confirm_hits", p.tracking.confirm_hits).atLeast(1).describe("Detections before an obstacle is published (lepp3: 8).");
    s.integer("max_misses", p.tracking.max_misses).describe("Frames looked at but not detected before removal (lepp3: 12).");
    s.integer("tentative_max_misses", p.tracking.tentative_max_misses).describe("Same, for tracks not yet confirmed.");
    s.boolean("keep_parts", p.tracking.keep_parts).describe("A track keeps its SSVs while they enclose the new points (steady volumes).");
    s.number("keep_volume_slack", p.tracking.keep_volume_slack).describe("And while they are at most this fraction larger than the new fit.");
    s.number("keep_shrink", p.tracking.keep_shrink).describe("Kept SSVs follow the points: a part's radius grows to what its points need at once and moves this fraction of the way down when they need less (0: never shrink).");
    s.number("keep_margin", p.tracking.keep_margin).inUnit("m").describe("Added to the radius a kept part's points need (as fit.margin).");
    s.boolean("keep_unseen_parts", p.tracking.keep_unseen_parts).describe("An obstacle track remembers the points it saw while a later frame's field of view does not hold them and its detection reaches the image's edge; the remembered points get SSVs of their own next to the new fit's (an object the robot walks up to keeps its near edge).");
    s.boolean("keep_unseen_surfaces", p.tracking.keep_unseen_surfaces).describe("A surface keeps its old polygon's vertices out of a later frame's field of view while its new polygon reaches the image's edge (a platform's near edge below the image stays); only a new region at the surface's level there (3 height sigmas, at least 1 cm) takes them over.");
    s.integer("view_border", p.tracking.view_border).atLeast(0).describe("Grid cells; points this close to the image edge are out of view.");
    s.number("memory_cell", p.tracking.memory_cell).inUnit("m").describe("Remembered points are thinned to one per cube of this edge.");
    s.number("max_age_s", p.tracking.max_age_s).inUnit("s").describe("Unseen (out of view) before a track is forgotten.");
    s.number("surface_angle_deg", p.tracking.surface_angle_deg).describe("Surfaces associate when normals are this close.");
    s.number("surface_offset", p.tracking.surface_offset).inUnit("m").describe("And heights this close.");
    s.number("surface_gap", p.tracking.surface_gap).inUnit("m").describe("And polygons this close (or overlapping).");
    s.integer("surface_confirm_hits", p.tracking.surface_confirm_hits).describe("Detections before a surface is published.");
    s.number("surface_max_age_s", p.tracking.surface_max_age_s).inUnit("s").describe("Unseen before a surface is forgotten.");
  });
  b.section("fusion", "OctoMap fusion.", [&](model::Binder& s) {
    s.boolean("enabled", p.fusion.enabled);
    s.boolean("threaded", p.fusion.threaded).describe("False: integrate synchronously in the caller (tests, replay).");
    s.integer("every_n_frames", p.fusion.every_n_frames).atLeast(1).describe("Submit one frame in n.");
    s.number("resolution", p.fusion.resolution).inUnit("m").describe("Voxel edge.");
    s.number("max_range", p.fusion.max_range).inUnit("m").describe("Rays longer than this are truncated (no occupied end).");
    s.integer("point_stride", p.fusion.point_stride).inUnit("grid cells").describe("Between the inserted points.");
    s.number("prob_hit", p.fusion.prob_hit);
    s.number("prob_miss", p.fusion.prob_miss);
    s.number("clamp_min", p.fusion.clamp_min);
    s.number("clamp_max", p.fusion.clamp_max);
    s.integer("min_free_voxels", p.fusion.min_free_voxels).describe("\"seen free\": no occupied voxel and at least this many free.");
  });
}

PipelineParams parsePipelineParams(std::string_view yaml, const std::string& name) {
  const YAML::Node root = model::loadYaml(yaml, name);
  PipelineParams p;
  model::readInto(root, name, p, describe);
  validate(p, name, root);
  return p;
}

PipelineParams loadPipelineParams(const std::filesystem::path& file) {
  return parsePipelineParams(model::readTextFile(file, "perception parameters"), file.string());
}

std::string toYaml(const PipelineParams& params) { return model::renderValues(params, describe); }

}  // namespace overstep::perception
