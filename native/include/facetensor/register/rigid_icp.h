#pragma once
// Rigid (optionally similarity) point-to-plane ICP with outlier rejection
// (Chen & Medioni 1992; the linearised step of Low 2004).
//
// Each iteration pairs every transformed source point with its nearest target
// point (a kd-tree built once), rejects pairs that are too far or whose normals
// disagree, and minimises sum ((p_i - q_i) . n_i)^2 over a small rotation about
// the inliers' centroid, a translation (and a scale change): a 6 x 6 (7 x 7)
// solve. The small rotation is applied as the exact rotation of its axis-angle,
// so R stays orthonormal.
#include <limits>
#include <vector>

#include "facetensor/core/triangle_mesh.h"  // TriangleIndices, vertex_normals (their home before core/)
#include "facetensor/core/types.h"
#include "facetensor/register/procrustes.h"

namespace facetensor {

struct RigidIcpOptions {
  int max_iterations = 50;
  // Stop when a step moves the source points by less than tolerance x their RMS radius (RMS over the points).
  double tolerance = 1e-6;
  // The rejection rules, applied by select_inliers (core/correspondence_rules.h) without a boundary test.
  // Reject pairs farther apart than this (absolute, the data's units) ...
  double reject_distance = std::numeric_limits<double>::infinity();
  // ... or than reject_factor x the median pair distance of the iteration.
  double reject_factor = std::numeric_limits<double>::infinity();
  // With source normals: reject pairs whose normals differ by more than this many degrees.
  double reject_angle_degrees = 180;
  bool with_scale = false;  // also solve for a uniform scale (the initial one is kept otherwise)
  int threads = 0;          // for the nearest-neighbour queries (0: all this process may use)
};

struct RigidIcp {
  Similarity transform;       // s R source + t ~ target
  double final_rms = 0;       // the point-to-plane RMS of the inliers at the final transform
  std::vector<double> rms;    // per iteration: the point-to-plane RMS of its inlier pairs, before its step
  int iterations = 0;         // steps taken
  bool converged = false;     // the last step was below the tolerance
  Eigen::Index n_inliers = 0;   // at the final transform
  Eigen::VectorXd residuals;  // n: each source point's distance to its nearest target point at the final transform
  std::vector<bool> inlier_mask;  // n: kept by the rejection rules at the final transform
};

// source: n x 3; target, target_normals: m x 3 (unit normals; a zero normal marks a target point never
// paired); source_normals: n x 3 or 0 x 3 (no normal test). initial: the starting transform (R a rotation,
// s > 0). Throws InputError for empty or non-finite input, mismatched shapes, or when fewer pairs than
// unknowns (6, or 7 with scale) survive the rejection.
RigidIcp rigid_icp(const Eigen::Ref<const RowMatrixXd>& source, const Eigen::Ref<const RowMatrixXd>& target,
                   const Eigen::Ref<const RowMatrixXd>& target_normals,
                   const Eigen::Ref<const RowMatrixXd>& source_normals, const Similarity& initial = Similarity(),
                   const RigidIcpOptions& options = RigidIcpOptions());

}  // namespace facetensor
