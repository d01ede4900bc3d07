#pragma once
// Optimal-step non-rigid ICP (Amberg, Romdhani & Vetter, CVPR 2007).
//
// Every template vertex i carries its own affine transform X_i (4 x 3, acting
// on [x_i 1]). For a fixed set of correspondences u_i (the closest points of
// the scan surface to the deformed vertices) and a stiffness alpha, the
// transforms minimise, exactly, in one sparse linear solve:
//
//   alpha^2 sum_edges |G (X_i - X_j)|^2 + sum_i w_i^2 |X_i^T [x_i 1] - u_i|^2
//     + beta^2 sum_landmarks |X_l^T [x_l 1] - p_l|^2,        G = diag(1, 1, 1, gamma)
//
// Correspondences are re-found after each solve; a stage stops when the
// vertices move less than a tolerance, and the stages run from stiff (nearly
// one global affine map) to soft. A correspondence is dropped (w_i = 0) when
// its scan point lies on the scan's boundary, when the normals disagree by more
// than an angle, or when it is too far. The system matrix keeps one sparsity
// pattern throughout, so its symbolic factorisation (AMD ordering and
// elimination tree) is computed once and only the numeric one is repeated.
//
// Coordinates are centred and scaled to unit RMS radius inside, so the
// weights do not depend on the data's units.
#include <limits>
#include <utility>
#include <vector>

#include "facetensor/core/types.h"
#include "facetensor/register/closest_point.h"

namespace facetensor {

struct NonrigidStage {
  double stiffness = 1;        // alpha
  double landmark_weight = 0;  // beta (used only with landmarks)
  int max_iterations = 5;
};

// The default schedule: stiffness from 100 down to 0.5, landmark weight fading with it.
std::vector<NonrigidStage> default_nonrigid_stages();

// How each step's sparse system is solved. Direct: CHOLMOD's supernodal Cholesky of the 4n x 4n
// system (symbolic factorisation once, numeric whenever the weights change). Iterative: conjugate
// gradients from the previous transforms on the exact system, preconditioned by the four n x n
// per-component systems (CHOLMOD, symbolic factorisation once, numeric when the stiffness has fallen
// 2.5x since the last); 64x fewer flops per factorisation, one or two CG steps per ICP iteration.
enum class NonrigidSolver { Direct, Iterative };

struct NonrigidIcpOptions {
  NonrigidSolver solver = NonrigidSolver::Iterative;
  double cg_tolerance = 3e-3;  // relative residual of each column (the ICP loop re-solves anyway)
  int cg_max_iterations = 500;
  std::vector<NonrigidStage> stages;  // empty: default_nonrigid_stages()
  double gamma = 1;                   // weight of the translation part in the stiffness term
  // A stage ends when the RMS vertex move of an iteration is below tolerance x the mean template edge.
  double tolerance = 0.02;
  // Within a stage the matrix changes only with the inlier set: it is factorised again when more than
  // this fraction of the pairs changed status since the last factorisation, else only the targets move.
  double refactor_fraction = 0.05;
  // A correspondence prior against sliding: each vertex's target u_i (its closest scan point) gives up
  // this fraction (0..1) of its offset from the vertex's start x0_i that is tangential to the start's
  // surface, u_i - w (I - n0_i n0_i^T)(u_i - x0_i). 0: plain closest points; 1: a vertex moves only
  // along its start normal, so the start (a model fit) fixes where on the surface it lands.
  double tangential_weight = 0;
  // A colour cue (0: off): each vertex's partner is searched in the joint space
  // |x - y|^2 + colour_weight^2 |c_x - c_y|^2 (nearest_neighbours_with_colour), so the scan vertex that
  // is near and of the vertex's colour picks the triangles its closest point lies on. colour_weight:
  // the data's units per unit colour; template_colours: n x c, scan_colours: the scan's vertices x c,
  // both finite (checked whenever either is given or the weight is > 0).
  double colour_weight = 0;
  RowMatrixXd template_colours;
  RowMatrixXd scan_colours;
  CorrespondenceRules rules;          // normals: the deformed template's; threads: for the queries only
};

struct NonrigidStageReport {
  double stiffness = 0, landmark_weight = 0;
  int iterations = 0;
  double rms = 0;             // of the inlier distances after the stage (the data's units)
  Eigen::Index n_inliers = 0;
};

struct NonrigidIcp {
  RowMatrixXd vertices;          // n x 3, the deformed template
  Eigen::VectorXd residuals;     // n: distance of each vertex to the scan surface
  std::vector<bool> inlier_mask;  // n: its correspondence was kept by the rejection rules (final state)
  RowMatrixXd closest;           // n x 3: the closest scan surface points
  std::vector<NonrigidStageReport> stages;
  int iterations = 0;            // solves in all
  int factorisations = 0;        // numeric factorisations (the weights changed)
  int cg_iterations = 0;         // conjugate-gradient steps in all (iterative solver)
  double landmark_rms = 0;       // of |deformed landmark - target landmark|, 0 without landmarks
};

// The steps of nonrigid_icp that stand alone.

// The unique edges (a, b) with a > b of a triangle mesh, sorted: the stiffness term's graph.
std::vector<std::pair<int, int>> template_edges(const Eigen::Ref<const TriangleIndices>& triangles);

// The frame the transforms act in: the template's centroid and its RMS distance from it, so that
// the normalised vertices (V - centre) / radius are centred with unit RMS radius. Throws InputError
// when the vertices all coincide.
struct NormalisedFrame {
  Eigen::RowVector3d centre = Eigen::RowVector3d::Zero();
  double radius = 1;
};
NormalisedFrame normalised_frame(const Eigen::Ref<const RowMatrixXd>& vertices);

// The deformed template: each normalised vertex x_i (n x 3) moved by its affine transform
// X[4i .. 4i + 3] (4n x 3, [x 1] X_i), back in the original frame: ([x_i 1] X_i) radius + centre.
RowMatrixXd deform_template(const RowMatrixXd& normalised, const RowMatrixXd& transforms, const NormalisedFrame& frame);

// template_vertices n x 3 (already rigidly aligned to the scan), template_triangles m x 3;
// scan: a prepared SurfaceIndex; landmark_vertices: L template vertex indices with landmark_points
// L x 3 on the scan (L may be 0). Throws InputError for bad shapes, indices, non-finite values, bad
// options, or when too few correspondences survive the rejection to fix the transforms.
NonrigidIcp nonrigid_icp(const Eigen::Ref<const RowMatrixXd>& template_vertices,
                         const Eigen::Ref<const TriangleIndices>& template_triangles, const SurfaceIndex& scan,
                         const std::vector<int64_t>& landmark_vertices,
                         const Eigen::Ref<const RowMatrixXd>& landmark_points,
                         const NonrigidIcpOptions& options = NonrigidIcpOptions());

}  // namespace facetensor
