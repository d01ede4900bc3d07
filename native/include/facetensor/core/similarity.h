#pragma once
// A similarity transform (a pose): x -> s R x + t, with R a rotation and s > 0.
// The one pose type of the core and, bound, of Python: registrations return
// one, the scan simulator applies one, nobody writes s R x + t by hand.
#include "facetensor/core/types.h"

namespace facetensor {

struct Similarity {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // a rotation (det +1)
  double s = 1;
  Eigen::Vector3d t = Eigen::Vector3d::Zero();

  Eigen::Vector3d apply(const Eigen::Vector3d& p) const { return s * R * p + t; }
  // The inverse map: x -> R^T (x - t) / s.
  Similarity inverse() const;
  // This after `first`: x -> this(first(x)).
  Similarity compose(const Similarity& first) const;
};

// s R x + t for every row x of X (n x 3).
RowMatrixXd apply(const Similarity& T, const Eigen::Ref<const RowMatrixXd>& X);

// Throws InputError (naming `where`) unless R is a rotation (orthonormal to 1e-6, det +1), t is finite
// and s > 0 finite.
void check_similarity(const Similarity& T, const char* where);

}  // namespace facetensor
