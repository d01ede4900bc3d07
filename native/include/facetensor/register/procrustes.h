#pragma once
// Least-squares similarity (or rigid) alignment of corresponding point sets
// (Umeyama 1991): the R, s, t minimising sum |s R src_i + t - dst_i|^2.
#include "facetensor/core/types.h"

namespace facetensor {

struct Similarity {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // a rotation (det +1)
  double s = 1;
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  double rms = 0;  // of the residuals after alignment

  Eigen::Vector3d apply(const Eigen::Vector3d& p) const { return s * R * p + t; }
};

// s R x + t for every row x of X (n x 3).
RowMatrixXd apply(const Similarity& T, const Eigen::Ref<const RowMatrixXd>& X);

// src, dst: L x 3, L >= 3 points, not all collinear. with_scale false fixes s = 1.
Similarity procrustes(const Eigen::Ref<const RowMatrixXd>& src, const Eigen::Ref<const RowMatrixXd>& dst,
                      bool with_scale = true);

}  // namespace facetensor
