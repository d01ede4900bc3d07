#include "facetensor/core/rasterise.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "facetensor/core/errors.h"

namespace facetensor {

namespace {

template <bool kKeepTriangles>
void draw(const Eigen::Ref<const RowMatrixXd>& pixels, const Eigen::Ref<const Eigen::VectorXd>& depths,
          const Eigen::Ref<const TriangleIndices>& triangles, DepthRaster& out) {
  const int width = out.width, height = out.height;
  float* depth = out.depth.data();
  std::int32_t* triangle = out.triangle.data();
  float* barycentric = out.barycentric.data();
  for (Eigen::Index f = 0; f < triangles.rows(); ++f) {
    const int a = triangles(f, 0), b = triangles(f, 1), c = triangles(f, 2);
    const Eigen::Vector2d pa = pixels.row(a), pb = pixels.row(b), pc = pixels.row(c);
    const double area2 = signed_area2(pa, pb, pc);
    if (!(std::abs(area2) >= 1e-12)) continue;  // degenerate, or a vertex not finite (NaN)
    // the pixels whose centres x + 0.5, y + 0.5 lie in the triangle's bounding box
    const int x0 = pixel_bound(std::floor(std::min({pa.x(), pb.x(), pc.x()}) - 0.5), 0, width);
    const int x1 = pixel_bound(std::ceil(std::max({pa.x(), pb.x(), pc.x()}) - 0.5), -1, width - 1);
    const int y0 = pixel_bound(std::floor(std::min({pa.y(), pb.y(), pc.y()}) - 0.5), 0, height);
    const int y1 = pixel_bound(std::ceil(std::max({pa.y(), pb.y(), pc.y()}) - 0.5), -1, height - 1);
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const Eigen::Vector3d w = barycentric2({x + 0.5, y + 0.5}, pa, pb, pc, area2);
        // branch-free on the weights (faster on the many small triangles); a NaN weight (an infinite
        // vertex) gives a NaN depth, which the depth test refuses
        if (w.minCoeff() < -1e-9) continue;
        const float d = float(w[0] * depths[a] + w[1] * depths[b] + w[2] * depths[c]);
        const size_t k = size_t(y) * width + x;
        if (!(d < depth[k])) continue;  // nearer only: of equal depths the earlier triangle stays
        depth[k] = d;
        if constexpr (kKeepTriangles) {
          triangle[k] = std::int32_t(f);
          for (int j = 0; j < 3; ++j) barycentric[3 * k + j] = float(w[j]);
        }
      }
  }
}

}  // namespace

DepthRaster rasterise_depth(const Eigen::Ref<const RowMatrixXd>& pixels, const Eigen::Ref<const Eigen::VectorXd>& depths,
                            const Eigen::Ref<const TriangleIndices>& triangles, int width, int height,
                            bool keep_triangles) {
  if (pixels.cols() != 2 || depths.size() != pixels.rows())
    throw InputError("rasterise_depth: pixels must be n x 2 and depths n, got " + std::to_string(pixels.rows()) +
                     " x " + std::to_string(pixels.cols()) + " and " + std::to_string(depths.size()));
  if (width < 1 || height < 1)
    throw InputError("rasterise_depth: width and height must be >= 1, got " + std::to_string(width) + " x " +
                     std::to_string(height));
  if (triangles.size() && (triangles.minCoeff() < 0 || triangles.maxCoeff() >= pixels.rows()))
    throw InputError("rasterise_depth: triangle indices must be in [0, " + std::to_string(pixels.rows()) + ")");

  DepthRaster out;
  out.width = width;
  out.height = height;
  const size_t n_pixels = size_t(width) * size_t(height);
  out.depth.assign(n_pixels, std::numeric_limits<float>::infinity());
  if (keep_triangles) {
    out.triangle.assign(n_pixels, -1);
    out.barycentric.assign(3 * n_pixels, 0.0f);
  }
  if (keep_triangles)
    draw<true>(pixels, depths, triangles, out);
  else
    draw<false>(pixels, depths, triangles, out);
  return out;
}

}  // namespace facetensor
