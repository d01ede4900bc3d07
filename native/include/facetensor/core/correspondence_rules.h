#pragma once
// Which point pairs a registration keeps: the one rejection rule of both ICPs
// (rigid point-to-plane against points, and the surface ICPs against a scan).
#include <Eigen/Core>
#include <limits>
#include <vector>

#include "facetensor/core/types.h"

namespace facetensor {

// Which closest-point pairs a registration keeps.
struct CorrespondenceRules {
  double reject_distance = std::numeric_limits<double>::infinity();  // absolute, the data's units
  double reject_factor = std::numeric_limits<double>::infinity();    // x the median pair distance
  double reject_angle_degrees = 60;  // between the query's normal and the scan vertex normal (>= 180: off)
  bool reject_boundary = true;       // drop pairs whose nearest scan vertex is on the scan's boundary
  // Scan vertices whose triangles are searched: the nearest one is enough on scan-like meshes
  // (the same registration error to 0.02 mm, 20% faster than 3); more guard against slivers.
  int neighbours = 1;
  int threads = 1;  // of the closest-point queries (0: all this process may use); batches run one registration per core
};

// Throws InputError for rules out of range (where names the caller).
void check_rules(const CorrespondenceRules& rules, const char* where);

// The rule. Query i is paired with a match at distances(i) (not finite: no match, e.g. none within
// the search radius); the pair is an inlier when
//   - its distance is at most reject_distance, and at most reject_factor x the median distance of the
//     pairs within reject_distance;
//   - its match's normal is not zero (zero marks a point on no triangle, never paired);
//   - with reject_boundary, its match is not on the boundary (match_on_boundary: n flags, or empty for none);
//   - with query normals and reject_angle_degrees < 180, the two normals are at most that angle apart.
// query_normals: n x 3 (not necessarily unit; a zero one fails the angle test) or 0 x 3 (no angle test);
// match_normals: n x 3, the match's unit (or zero) normal. neighbours and threads are the search's, unused here.
// inlier_mask: n flags out; scratch: reusable memory. Returns n_inliers.
Eigen::Index select_inliers(const CorrespondenceRules& rules, const Eigen::Ref<const Eigen::VectorXd>& distances,
                            const Eigen::Ref<const RowMatrixXd>& query_normals,
                            const Eigen::Ref<const RowMatrixXd>& match_normals,
                            const std::vector<bool>& match_on_boundary, std::vector<bool>& inlier_mask,
                            std::vector<double>& scratch);

}  // namespace facetensor
