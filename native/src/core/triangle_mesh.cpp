#include "facetensor/core/triangle_mesh.h"

#include <Eigen/Geometry>
#include <cstdint>
#include <limits>
#include <string>

#include "facetensor/core/checks.h"
#include "facetensor/core/errors.h"

namespace facetensor {

void validate_triangle_mesh(const Eigen::Ref<const RowMatrixXd>& V, const Eigen::Ref<const TriangleIndices>& T,
                            const char* where) {
  const std::string w(where);
  if (V.cols() != 3) throw InputError(w + ": vertices must be n x 3");
  if (V.rows() == 0) throw InputError(w + ": the mesh has no vertices");
  if (T.rows() == 0) throw InputError(w + ": the mesh has no triangles");
  if (V.rows() > std::numeric_limits<int32_t>::max()) throw InputError(w + ": too many vertices");
  require_finite(V, w + ": vertices");
  for (Eigen::Index f = 0; f < T.rows(); ++f)
    for (int c = 0; c < 3; ++c)
      if (T(f, c) < 0 || T(f, c) >= V.rows())
        throw InputError(w + ": triangle " + std::to_string(f) + " has vertex index " + std::to_string(T(f, c)) +
                         ", outside [0, " + std::to_string(V.rows()) + ")");
}

RowMatrixXd vertex_normals(const Eigen::Ref<const RowMatrixXd>& vertices,
                           const Eigen::Ref<const TriangleIndices>& triangles) {
  if (vertices.cols() != 3)
    throw InputError("vertex_normals: the vertices must be n x 3, got " + std::to_string(vertices.rows()) + " x " +
                     std::to_string(vertices.cols()));
  require_finite(vertices, "the vertices");
  const Eigen::Index n = vertices.rows();
  RowMatrixXd N = RowMatrixXd::Zero(n, 3);
  for (Eigen::Index f = 0; f < triangles.rows(); ++f) {
    for (int c = 0; c < 3; ++c)
      if (triangles(f, c) < 0 || triangles(f, c) >= n)
        throw InputError("vertex_normals: triangle " + std::to_string(f) + " has vertex index " +
                         std::to_string(triangles(f, c)) + ", outside [0, " + std::to_string(n) + ")");
    const Eigen::Vector3d a = vertices.row(triangles(f, 0)), b = vertices.row(triangles(f, 1)),
                          c = vertices.row(triangles(f, 2));
    const Eigen::RowVector3d cross = (b - a).cross(c - a).transpose();  // twice the area, along the normal
    for (int k = 0; k < 3; ++k) N.row(triangles(f, k)) += cross;
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    const double len = N.row(i).norm();
    if (len > 0) N.row(i) /= len;
  }
  return N;
}

}  // namespace facetensor
