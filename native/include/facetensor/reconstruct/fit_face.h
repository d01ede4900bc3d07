#pragma once
// The shape of a face from its 2D landmarks (reconstruction stage, step 4: shape estimation), on a
// linear model (the ICT Face Model: mean + identity modes + expression blend shapes).
//
// Each iteration (1) re-chooses the vertex of every sliding (jaw contour) landmark: the model's
// silhouette along that landmark's candidate row, seen by the current camera; (2) fits the camera to
// the 2D-3D pairs (scaled orthographic, camera.h; optionally refined to a perspective one);
// (3) solves the identity and expression coefficients together, linear with the camera fixed:
//
//   min  sum_l w_l |A_l x - b_l|^2 + lambda_id |c|^2 + lambda_exp |e|^2,   x = (c, e),  0 <= e <= 1
//
// residuals in model units (pixels / the camera's scale, per landmark under perspective), a convex
// box-constrained quadratic solved exactly by an active-set method. The identity weights' prior is
// N(0, 1) (the model's modes are scaled so), the expression weights are bounded to [0, 1] as the
// model defines them and pulled towards 0 (neutral), so that a neutral photo gives a neutral face.
#include <cstdint>
#include <vector>

#include "facetensor/core/types.h"
#include "facetensor/reconstruct/camera.h"
#include "facetensor/register/rigid_icp.h"  // TriangleIndices

namespace facetensor {

// The landmarks that slide: per landmark, the vertices it may move among (empty: a fixed landmark),
// their unit normals on the mean shape, and the model-frame direction that points out of the face
// there (zero for a fixed landmark).
//
// The outline a person marks is the occluding contour: where the surface turns from facing the
// camera to facing away. Along a row it is the candidate farthest out (along the outward direction
// as the camera sees it) among those whose normal is within grazing_cosine of perpendicular to the
// viewing direction; where none is, the farthest out of those facing the camera.
struct LandmarkContour {
  std::vector<std::vector<int64_t>> candidates;
  std::vector<RowMatrixXd> normals;  // per landmark, candidates x 3
  RowMatrixXd outward;               // L x 3
  double grazing_cosine = 1.0;
};

struct ContourOptions {
  double half_width = 0.35;    // model units: a vertex belongs to a landmark's row within this of its plane
  double radius = 1.5;         // ... and within this of the landmark's vertex (chosen on the real photos, docs/photo.md)
  double inward = 1.5;         // ... and at most this far inside it (towards the face's centre)
  int64_t max_vertex = 9409;   // only vertices below this index (ICT: the face area)
  double grazing_cosine = 1.0; // |cos| of the normal to the view below which a vertex is on the outline (1: any)
};

// The rows of the sliding landmarks (sliding[l]): the vertices of `mean` (n x 3, triangles for its
// normals) near the plane through the landmark's vertex that holds the outward direction (the vertex
// normal without its z part) and the viewing (z) axis. Landmarks not sliding stay fixed.
LandmarkContour landmark_contour(const Eigen::Ref<const RowMatrixXd>& mean, const Eigen::Ref<const TriangleIndices>& triangles,
                                 const std::vector<int64_t>& landmark_vertices, const std::vector<bool>& sliding,
                                 const ContourOptions& options = ContourOptions());

struct FaceFitOptions {
  int iterations = 8;
  double identity_regularisation = 0.03;     // lambda_id, model units squared (chosen by make eval-photo, docs/photo.md)
  double expression_regularisation = 8.0;    // lambda_exp, model units squared (ditto)
  int n_identity = -1;                       // identity modes used (-1: all)
  bool fit_identity = true;
  bool fit_expression = true;
  double contour_weight = 1.0;               // w_l of a sliding landmark (fixed ones: 1)
  bool perspective = false;                  // refine the camera to a pinhole one (focal, principal_point)
  double focal = 0;                          // pixels (> 0 when perspective)
  Eigen::Vector2d principal_point = Eigen::Vector2d::Zero();
  bool compose = true;                       // fill FaceFit::vertices (the whole mesh)
};

struct FaceFit {
  Eigen::VectorXd identity;                  // k (zeros past n_identity)
  Eigen::VectorXd expression;                // m, in [0, 1]
  Camera camera;                             // the fit's: perspective when options.perspective
  Camera orthographic;                       // the scaled-orthographic one (the perspective one's start)
  std::vector<int64_t> landmark_vertices;    // L: the vertex each landmark ended on (after sliding)
  RowMatrixXd landmark_model_points;         // L x 3: those vertices of the fitted shape, model frame
  RowMatrixXd projected;                     // L x 2: their projections, pixels
  Eigen::VectorXd residuals;                 // L: pixels
  std::vector<double> rms;                   // per iteration, pixels, after its solve
  RowMatrixXd vertices;                      // n x 3 fitted shape, model frame (when options.compose)
  int iterations = 0;
};

// points: L x 2 pixels (finite; L >= 6); landmark_vertices: L model vertices (the fixed
// correspondences; a sliding landmark's start); contour: empty, or as from landmark_contour for these
// L landmarks; mean: n x 3; identity: k x 3n, expression: m x 3n (row j: shape j's displacement, x y z
// per vertex). Throws InputError on bad input.
FaceFit fit_face(const Eigen::Ref<const RowMatrixXd>& points, const std::vector<int64_t>& landmark_vertices,
                 const LandmarkContour& contour, const Eigen::Ref<const RowMatrixXd>& mean,
                 const Eigen::Ref<const RowMatrixXf>& identity, const Eigen::Ref<const RowMatrixXf>& expression,
                 const FaceFitOptions& options = FaceFitOptions());

// mean + identity^T c + expression^T e, n x 3.
RowMatrixXd compose_face(const Eigen::Ref<const RowMatrixXd>& mean, const Eigen::Ref<const RowMatrixXf>& identity,
                         const Eigen::Ref<const RowMatrixXf>& expression, const Eigen::Ref<const Eigen::VectorXd>& c,
                         const Eigen::Ref<const Eigen::VectorXd>& e);

// min 1/2 x^T H x - g^T x subject to lower <= x <= upper (entries may be +-inf), H symmetric positive
// definite: a primal active-set method, exact at the end. x: the start (clamped into the box);
// iterations (optional) receives the active-set steps taken.
Eigen::VectorXd box_quadratic(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Eigen::VectorXd& lower,
                              const Eigen::VectorXd& upper, Eigen::VectorXd x, int* iterations = nullptr);

}  // namespace facetensor
