#pragma once
// Least-squares similarity (or rigid) alignment of corresponding point sets
// (Umeyama 1991): the R, s, t minimising sum |s R src_i + t - dst_i|^2.
#include "facetensor/core/similarity.h"
#include "facetensor/core/types.h"

namespace facetensor {

struct ProcrustesFit {
  Similarity transform;  // s R src + t ~ dst
  double rms = 0;        // of the residuals after alignment
};

// src, dst: L x 3, L >= 3 points, not all collinear. with_scale false fixes s = 1.
ProcrustesFit procrustes(const Eigen::Ref<const RowMatrixXd>& src, const Eigen::Ref<const RowMatrixXd>& dst,
                      bool with_scale = true);

}  // namespace facetensor
