#pragma once
// Fitting a linear morphable model (mean + basis^T c, e.g. the ICT identity and
// expression shapes) and a similarity pose to a scan: a model-based ICP.
//
// Each iteration finds the closest scan points to the posed model (with the
// same rejection rules as the non-rigid ICP), re-estimates the pose by
// Procrustes on the kept pairs and landmarks, then solves for the
// coefficients in closed form (ridge regression in the model's frame):
//
//   min_c  sum_i |m_i + B_i c - u'_i|^2 + beta^2 sum_l |m_l + B_l c - p'_l|^2 + lambda sum_j (c_j / sd_j)^2
//
// where u' and p' are the scan points mapped back by the inverse pose. lambda
// falls geometrically from regularisation_start to regularisation_end over the
// iterations, so the large, well-determined modes settle first. The fitted
// shape is a good start for the non-rigid ICP: it already slides the template's
// vertices to where the model puts them, which curvature alone cannot.
#include <cstdint>
#include <vector>

#include "facetensor/core/types.h"
#include "facetensor/register/closest_point.h"
#include "facetensor/register/procrustes.h"

namespace facetensor {

struct MorphableModelFitOptions {
  int iterations = 12;
  double regularisation_start = 1.0;   // lambda at the first iteration (model units squared)
  double regularisation_end = 1e-3;    // ... and at the last
  double landmark_weight = 1.0;        // beta
  bool with_scale = true;
  Eigen::Index max_points = 3000;      // template vertices used for the fit (an even subsample)
  CorrespondenceRules rules = [] {
    CorrespondenceRules r;
    r.reject_factor = 3.0;  // pairs farther than 3 x the median distance are dropped
    return r;
  }();
};

struct MorphableModelFit {
  Eigen::VectorXd coefficients;   // k
  Similarity pose;                // model frame -> scan frame
  RowMatrixXd model_vertices;     // n x 3: mean + basis^T c, model frame
  RowMatrixXd vertices;           // n x 3: posed into the scan frame
  std::vector<double> rms;        // per iteration: RMS distance of the kept pairs (scan units)
  int iterations = 0;
};

// mean: n x 3; basis: k x 3n (row j is shape j's displacement, x y z per vertex); sd: k prior standard
// deviations (> 0); triangles: the template's (for normals); scan: prepared; landmarks as in
// nonrigid_icp; initial: a pose that brings the mean near the scan. Throws InputError on bad input.
MorphableModelFit fit_morphable_model(const Eigen::Ref<const RowMatrixXd>& mean, const Eigen::Ref<const RowMatrixXf>& basis,
                              const Eigen::Ref<const Eigen::VectorXd>& sd,
                              const Eigen::Ref<const TriangleIndices>& triangles, const SurfaceIndex& scan,
                              const std::vector<int64_t>& landmark_vertices,
                              const Eigen::Ref<const RowMatrixXd>& landmark_points, const Similarity& initial,
                              const MorphableModelFitOptions& options = MorphableModelFitOptions());

}  // namespace facetensor
