// core/rasterise: the z-buffer shared by the depth render and the texture bake.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>

#include "facetensor/core/errors.h"
#include "facetensor/core/rasterise.h"

using namespace facetensor;

namespace {

TriangleIndices one_triangle(int a, int b, int c) {
  TriangleIndices t(1, 3);
  t << a, b, c;
  return t;
}

}  // namespace

TEST_CASE("rasterise_depth: a triangle covers the pixels whose centres lie in it") {
  // The right triangle (0, 0), (4, 0), (0, 4): centre (x + 0.5, y + 0.5) is inside when x + y + 1 <= 4.
  RowMatrixXd pixels(3, 2);
  pixels << 0, 0, 4, 0, 0, 4;
  const Eigen::VectorXd depths = Eigen::Vector3d(1.0, 2.0, 3.0);
  const DepthRaster r = rasterise_depth(pixels, depths, one_triangle(0, 1, 2), 6, 5);
  REQUIRE(r.width == 6);
  REQUIRE(r.height == 5);
  REQUIRE(r.depth.size() == 30);
  REQUIRE(r.triangle.size() == 30);
  REQUIRE(r.barycentric.size() == 90);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 6; ++x) {
      const size_t k = size_t(y) * 6 + x;
      CAPTURE(x);
      CAPTURE(y);
      if (x + y + 1 <= 4) {
        CHECK(r.triangle[k] == 0);
        // barycentric of (x + 0.5, y + 0.5): w1 = px / 4, w2 = py / 4, w0 the rest
        const double w1 = (x + 0.5) / 4, w2 = (y + 0.5) / 4, w0 = 1 - w1 - w2;
        CHECK(r.barycentric[3 * k] == doctest::Approx(w0));
        CHECK(r.barycentric[3 * k + 1] == doctest::Approx(w1));
        CHECK(r.barycentric[3 * k + 2] == doctest::Approx(w2));
        CHECK(r.depth[k] == doctest::Approx(w0 * 1 + w1 * 2 + w2 * 3));
      } else {
        CHECK(r.triangle[k] == -1);
        CHECK(std::isinf(r.depth[k]));
      }
    }

  // Depth only: the same depths, no triangles kept.
  const DepthRaster d = rasterise_depth(pixels, depths, one_triangle(0, 1, 2), 6, 5, false);
  CHECK(d.depth == r.depth);
  CHECK(d.triangle.empty());
  CHECK(d.barycentric.empty());
}

TEST_CASE("rasterise_depth: of two overlapping triangles the nearer wins, in either order") {
  // Two copies of one square-covering triangle pair region: far (depth 5) and near (depth 1).
  RowMatrixXd pixels(6, 2);
  pixels << -1, -1, 9, -1, -1, 9,  // far
      -1, -1, 9, -1, -1, 9;        // near, the same place
  Eigen::VectorXd depths(6);
  depths << 5, 5, 5, 1, 1, 1;
  TriangleIndices far_first(2, 3), near_first(2, 3);
  far_first << 0, 1, 2, 3, 4, 5;
  near_first << 3, 4, 5, 0, 1, 2;
  const DepthRaster a = rasterise_depth(pixels, depths, far_first, 4, 4);
  const DepthRaster b = rasterise_depth(pixels, depths, near_first, 4, 4);
  for (size_t k = 0; k < 16; ++k) {
    CHECK(a.depth[k] == 1.0f);
    CHECK(a.triangle[k] == 1);
    CHECK(b.depth[k] == 1.0f);
    CHECK(b.triangle[k] == 0);
  }
  // Partly overlapping: a near triangle over the top-left corner only, over a far one everywhere.
  RowMatrixXd pixels2(6, 2);
  pixels2 << -1, -1, 9, -1, -1, 9, 0, 0, 2, 0, 0, 2;
  const DepthRaster c = rasterise_depth(pixels2, depths, far_first, 4, 4);
  CHECK(c.triangle[0] == 1);  // centre (0.5, 0.5) is in the near triangle
  CHECK(c.depth[0] == 1.0f);
  CHECK(c.triangle[size_t(1) * 4 + 1] == 0);  // centre (1.5, 1.5) is not
  CHECK(c.depth[size_t(1) * 4 + 1] == 5.0f);
}

TEST_CASE("rasterise_depth: triangles far outside the image cover nothing and do not overflow") {
  const double big = 1e300;
  RowMatrixXd pixels(9, 2);
  pixels << big, big, 2 * big, big, big, 2 * big,  // far beyond the bottom right
      -2 * big, -big, -big, -big, -big, -2 * big,    // far beyond the top left
      -big, 0.5, -big, 0.75, -0.5 * big, 0.6;        // a sliver to the left, on the image's rows
  Eigen::VectorXd depths = Eigen::VectorXd::Ones(9);
  TriangleIndices t(3, 3);
  t << 0, 1, 2, 3, 4, 5, 6, 7, 8;
  const DepthRaster r = rasterise_depth(pixels, depths, t, 8, 8);
  for (size_t k = 0; k < 64; ++k) {
    CHECK(r.triangle[k] == -1);
    CHECK(std::isinf(r.depth[k]));
  }
  // A huge triangle around the whole image covers it all (1e12 pixels: its area is still a finite double).
  RowMatrixXd around(3, 2);
  around << -1e12, -1e12, 1e12, -1e12, -1e12, 1e12;
  const DepthRaster all = rasterise_depth(around, Eigen::VectorXd::Zero(3), one_triangle(0, 1, 2), 8, 8);
  for (size_t k = 0; k < 64; ++k) CHECK(all.triangle[k] == 0);
  // A vertex that is not a number draws nothing.
  RowMatrixXd nan_vertex(3, 2);
  nan_vertex << 0, 0, 8, 0, std::numeric_limits<double>::quiet_NaN(), 8;
  const DepthRaster none = rasterise_depth(nan_vertex, Eigen::VectorXd::Zero(3), one_triangle(0, 1, 2), 8, 8);
  for (size_t k = 0; k < 64; ++k) CHECK(none.triangle[k] == -1);
  // Nor does an infinite one (its weights are NaN).
  RowMatrixXd inf_vertex(3, 2);
  inf_vertex << 0, 0, std::numeric_limits<double>::infinity(), 0, 0, 4;
  const DepthRaster inf = rasterise_depth(inf_vertex, Eigen::VectorXd::Zero(3), one_triangle(0, 1, 2), 8, 8);
  for (size_t k = 0; k < 64; ++k) {
    CHECK(inf.triangle[k] == -1);
    CHECK(std::isinf(inf.depth[k]));
  }
}

TEST_CASE("rasterise_depth: bad arguments are refused") {
  RowMatrixXd pixels(3, 2);
  pixels << 0, 0, 4, 0, 0, 4;
  const Eigen::VectorXd depths = Eigen::Vector3d::Zero();
  CHECK_THROWS_AS(rasterise_depth(pixels, depths, one_triangle(0, 1, 3), 4, 4), InputError);
  CHECK_THROWS_AS(rasterise_depth(pixels, depths, one_triangle(0, 1, -1), 4, 4), InputError);
  CHECK_THROWS_AS(rasterise_depth(pixels, Eigen::VectorXd::Zero(2), one_triangle(0, 1, 2), 4, 4), InputError);
  CHECK_THROWS_AS(rasterise_depth(pixels, depths, one_triangle(0, 1, 2), 0, 4), InputError);
  CHECK_THROWS_AS(rasterise_depth(RowMatrixXd::Zero(3, 3), depths, one_triangle(0, 1, 2), 4, 4), InputError);
  // no triangles: an empty buffer
  const DepthRaster empty = rasterise_depth(pixels, depths, TriangleIndices(0, 3), 2, 2);
  CHECK(empty.triangle == std::vector<std::int32_t>(4, -1));
}
