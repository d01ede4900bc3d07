#pragma once
// Triangle meshes as plain arrays: vertices (n x 3 doubles) and triangles
// (m x 3 vertex indices), the form every stage after reading works on.
#include <Eigen/Core>

#include "facetensor/core/types.h"

namespace facetensor {

// m x 3 vertex indices, row-major like numpy's (m, 3) int32 arrays.
using TriangleIndices = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;

// Throws InputError (message starting with where) unless vertices are n x 3 finite, n >= 1, m >= 1 and
// every index lies in [0, n).
void validate_triangle_mesh(const Eigen::Ref<const RowMatrixXd>& vertices,
                            const Eigen::Ref<const TriangleIndices>& triangles, const char* where);

// Area-weighted vertex normals (the sum of the adjacent triangles' cross products, normalised):
// n x 3, unit, or zero for a vertex on no (non-degenerate) triangle. triangles: m x 3 indices < n.
RowMatrixXd vertex_normals(const Eigen::Ref<const RowMatrixXd>& vertices,
                           const Eigen::Ref<const TriangleIndices>& triangles);

}  // namespace facetensor
