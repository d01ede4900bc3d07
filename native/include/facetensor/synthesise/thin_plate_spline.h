#pragma once
// Thin-plate spline interpolation in 3D (Bookstein 1989; the biharmonic
// kernel phi(r) = r plus an affine part) of values given at L control points,
// evaluated at n query points.
//
// Everything that depends on the points is prepared once: the field at the
// queries is a fixed linear map of the control values, weights (n x L), so each
// new set of values (a new source expression) costs one n x L x 3 product.
#include "facetensor/core/types.h"

namespace facetensor {

struct ThinPlateSpline {
  RowMatrixXd weights;   // n x L: field = weights * values
  double condition = 0;  // of the (L + 4) square system
};

// controls: L x 3, at least 4 points not all in one plane, no two equal; queries: n x 3.
// regularisation >= 0 trades exact interpolation for smoothness (added to the kernel diagonal).
// Throws InputError naming the problem: duplicates, coplanar points, a singular system.
ThinPlateSpline fit_thin_plate_spline(const Eigen::Ref<const RowMatrixXd>& controls,
                                      const Eigen::Ref<const RowMatrixXd>& queries, double regularisation = 0);

// The interpolated field at the queries: n x 3, times `scale` (an intensity t).
RowMatrixXf apply_thin_plate_spline(const ThinPlateSpline& tps, const Eigen::Ref<const RowMatrixXd>& values,
                                    double scale = 1);

}  // namespace facetensor
