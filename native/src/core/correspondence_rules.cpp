#include "facetensor/core/correspondence_rules.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "facetensor/core/errors.h"
#include "facetensor/core/threads.h"

namespace facetensor {

void check_rules(const CorrespondenceRules& o, const char* where) {
  const std::string w(where);
  if (!(o.reject_distance > 0)) throw InputError(w + ": reject_distance must be > 0 (or infinity)");
  if (!(o.reject_factor > 0)) throw InputError(w + ": reject_factor must be > 0 (or infinity)");
  if (!(o.reject_angle_degrees > 0)) throw InputError(w + ": the rejection angle must be > 0 degrees");
  if (o.neighbours < 1) throw InputError(w + ": neighbours must be >= 1");
  resolve_threads(o.threads, where);
}

namespace {

bool within_distance(const CorrespondenceRules& o, const Eigen::Ref<const Eigen::VectorXd>& distances, Eigen::Index i) {
  return std::isfinite(distances(i)) && distances(i) <= o.reject_distance;
}

// The distance limit: reject_distance, and reject_factor x the median of the distances within it.
double distance_limit(const CorrespondenceRules& o, const Eigen::Ref<const Eigen::VectorXd>& distances,
                      std::vector<double>& scratch) {
  const Eigen::Index n = distances.size();
  double limit = o.reject_distance;
  if (std::isfinite(o.reject_factor)) {
    scratch.clear();
    for (Eigen::Index i = 0; i < n; ++i)
      if (within_distance(o, distances, i)) scratch.push_back(distances(i));
    if (!scratch.empty()) {
      auto mid = scratch.begin() + scratch.size() / 2;
      std::nth_element(scratch.begin(), mid, scratch.end());
      limit = std::min(limit, o.reject_factor * *mid);
    }
  }
  return limit;
}

// Whether pair i's query normal is non-zero and within the rejection angle of its match's.
bool within_angle(const Eigen::Ref<const RowMatrixXd>& query_normals, const Eigen::Ref<const RowMatrixXd>& match_normals,
                  Eigen::Index i, double cos_limit) {
  const double len = query_normals.row(i).norm();
  return !(len == 0 || query_normals.row(i).dot(match_normals.row(i)) < cos_limit * len);
}

// One row per distance in the match normals, and in the query normals and boundary flags if given.
void check_pair_arrays(Eigen::Index n, const Eigen::Ref<const RowMatrixXd>& query_normals,
                       const Eigen::Ref<const RowMatrixXd>& match_normals, const std::vector<bool>& match_on_boundary) {
  if (match_normals.rows() != n || match_normals.cols() != 3 ||
      (query_normals.rows() != 0 && (query_normals.rows() != n || query_normals.cols() != 3)) ||
      (!match_on_boundary.empty() && Eigen::Index(match_on_boundary.size()) != n))
    throw InputError("select_inliers: " + std::to_string(n) + " distances need " + std::to_string(n) +
                     " x 3 match normals, query normals (or none) and boundary flags (or none)");
}

}  // namespace

Eigen::Index select_inliers(const CorrespondenceRules& o, const Eigen::Ref<const Eigen::VectorXd>& distances,
                            const Eigen::Ref<const RowMatrixXd>& query_normals,
                            const Eigen::Ref<const RowMatrixXd>& match_normals,
                            const std::vector<bool>& match_on_boundary, std::vector<bool>& inlier_mask,
                            std::vector<double>& scratch) {
  const Eigen::Index n = distances.size();
  check_pair_arrays(n, query_normals, match_normals, match_on_boundary);
  const double limit = distance_limit(o, distances, scratch);
  const bool angle_test = query_normals.rows() > 0 && o.reject_angle_degrees < 180;
  const bool boundary_test = o.reject_boundary && !match_on_boundary.empty();
  const double cos_limit = std::cos(o.reject_angle_degrees * M_PI / 180);
  inlier_mask.assign(size_t(n), false);
  Eigen::Index count = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!within_distance(o, distances, i) || distances(i) > limit) continue;
    if (match_normals.row(i).squaredNorm() == 0) continue;
    if (boundary_test && match_on_boundary[size_t(i)]) continue;
    if (angle_test && !within_angle(query_normals, match_normals, i, cos_limit)) continue;
    inlier_mask[size_t(i)] = true;
    ++count;
  }
  return count;
}

}  // namespace facetensor
