#pragma once
// Triangles rasterised into a z-buffer: for every pixel centre, the nearest triangle covering it,
// its barycentric coordinates there and its depth. The one rasteriser of the depth render and the
// texture bake's visibility test.
//
// Pixel (x, y) covers [x, x+1) x [y, y+1); its centre is at (x + 0.5, y + 0.5). A centre is covered
// when all three barycentric coordinates are >= -1e-9 (so edges shared by two triangles leave no
// gaps); triangles of 2D area below 1e-12 square pixels are skipped. Depths are interpolated
// linearly in screen space; smaller is nearer, and of equal depths the earlier triangle stays.
#include <algorithm>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "facetensor/core/triangle_mesh.h"
#include "facetensor/core/types.h"

namespace facetensor {

struct DepthRaster {
  int width = 0;
  int height = 0;
  std::vector<float> depth;            // height x width, the nearest depth, +inf where no triangle is drawn
  std::vector<std::int32_t> triangle;  // height x width, the triangle drawn, or -1 (empty unless asked for)
  std::vector<float> barycentric;      // height x width x 3, its barycentric coordinates (idem)
};

// A pixel (or texel) bound as an int within [lo, hi], clamped as a double first: a far-off vertex (a
// huge camera scale, a stray UV) must not overflow the cast. v must not be NaN.
inline int pixel_bound(double v, int lo, int hi) { return int(std::clamp(v, double(lo), double(hi))); }

// Twice the signed area of the 2D triangle (a, b, c): > 0 when it turns counter-clockwise.
inline double signed_area2(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
  return (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();  // lazy: scalar arithmetic, no vector temporaries
}

// Barycentric coordinates of p in the 2D triangle (a, b, c), given area2 = signed_area2(a, b, c) != 0.
inline Eigen::Vector3d barycentric2(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                                    const Eigen::Vector2d& c, double area2) {
  const double w0 = signed_area2(p, b, c) / area2;
  const double w1 = signed_area2(p, c, a) / area2;
  return {w0, w1, 1 - w0 - w1};
}

// pixels: n x 2 vertex positions in pixels (x right, y down); depths: n; triangles: m x 3 indices < n
// (m may be 0); width, height >= 1. With keep_triangles the raster's triangle and barycentric are
// filled, otherwise only its depth (a visibility test needs no more). Vertices may lie anywhere,
// far outside the image too. Throws InputError for arrays of the wrong shape or a bad index.
DepthRaster rasterise_depth(const Eigen::Ref<const RowMatrixXd>& pixels, const Eigen::Ref<const Eigen::VectorXd>& depths,
                            const Eigen::Ref<const TriangleIndices>& triangles, int width, int height,
                            bool keep_triangles = true);

}  // namespace facetensor
