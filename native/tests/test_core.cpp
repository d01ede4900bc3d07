// core/: symmetric eigen-decompositions, parallel_tasks, triangle meshes, the correspondence rule, and
// rasterise (the z-buffer shared by the depth render and the texture bake).
#include <doctest/doctest.h>

#include <Eigen/QR>
#include <atomic>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "facetensor/core/blas_threads.h"
#include "facetensor/core/correspondence_rules.h"
#include "facetensor/core/errors.h"
#include "facetensor/core/rasterise.h"
#include "facetensor/core/symmetric_eigen.h"
#include "facetensor/core/triangle_mesh.h"

using namespace facetensor;

namespace {

// A random symmetric matrix Q diag(values) Q^T, Q a random rotation.
Eigen::MatrixXd with_spectrum(const Eigen::VectorXd& values, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal;
  const Eigen::Index n = values.size();
  Eigen::MatrixXd G(n, n);
  for (Eigen::Index i = 0; i < G.size(); ++i) G.data()[i] = normal(rng);
  const Eigen::MatrixXd Q = Eigen::HouseholderQR<Eigen::MatrixXd>(G).householderQ();
  const Eigen::MatrixXd A = Q * values.asDiagonal() * Q.transpose();
  return (A + A.transpose()) / 2;
}

}  // namespace

TEST_CASE("symmetric_eigen_leading: every eigenvalue, and vectors for the leading ones only") {
  const int n = 60;
  Eigen::VectorXd spectrum(n);
  for (int i = 0; i < n; ++i) spectrum(i) = 10.0 - 0.25 * i - (i % 3) * 0.01;  // descending, distinct, some < 0
  const Eigen::MatrixXd A = with_spectrum(spectrum, 1);
  Eigen::Index seen = -1;
  const SymmetricEigen e = symmetric_eigen_leading(A, [&](const Eigen::VectorXd& values) {
    seen = values.size();
    for (Eigen::Index i = 1; i < values.size(); ++i) REQUIRE(values(i - 1) >= values(i));
    return Eigen::Index(7);
  });
  CHECK(seen == n);
  REQUIRE(e.values.size() == n);
  CHECK((e.values - spectrum).cwiseAbs().maxCoeff() < 1e-10);
  REQUIRE(e.vectors.rows() == n);
  REQUIRE(e.vectors.cols() == 7);
  CHECK((e.vectors.transpose() * e.vectors - Eigen::MatrixXd::Identity(7, 7)).cwiseAbs().maxCoeff() < 1e-10);
  for (int j = 0; j < 7; ++j)
    CHECK((A * e.vectors.col(j) - e.values(j) * e.vectors.col(j)).norm() < 1e-10);
  // The same vectors as the full decomposition (up to sign).
  const SymmetricEigen full = symmetric_eigen(A);
  for (int j = 0; j < 7; ++j) CHECK(std::abs(full.vectors.col(j).dot(e.vectors.col(j))) == doctest::Approx(1.0));
}

TEST_CASE("symmetric_eigen_leading: how_many is clamped to [0, n]") {
  Eigen::VectorXd spectrum(5);
  spectrum << 5, 4, 3, 2, 1;
  const Eigen::MatrixXd A = with_spectrum(spectrum, 2);
  CHECK(symmetric_eigen_leading(A, [](const Eigen::VectorXd&) { return Eigen::Index(0); }).vectors.cols() == 0);
  CHECK(symmetric_eigen_leading(A, [](const Eigen::VectorXd&) { return Eigen::Index(-3); }).vectors.cols() == 0);
  const SymmetricEigen all = symmetric_eigen_leading(A, [](const Eigen::VectorXd&) { return Eigen::Index(99); });
  REQUIRE(all.vectors.cols() == 5);
  CHECK((A * all.vectors - all.vectors * all.values.asDiagonal()).cwiseAbs().maxCoeff() < 1e-12);
  const SymmetricEigen empty = symmetric_eigen_leading(Eigen::MatrixXd(0, 0), [](const Eigen::VectorXd&) {
    return Eigen::Index(1);
  });
  CHECK(empty.values.size() == 0);
  CHECK_THROWS_AS(symmetric_eigen_leading(Eigen::MatrixXd(3, 4), [](const Eigen::VectorXd&) { return Eigen::Index(1); }),
                  InputError);
}

TEST_CASE("symmetric_eigen_leading: a repeated eigenvalue gives an orthonormal basis of its space") {
  Eigen::VectorXd spectrum(8);
  spectrum << 3, 3, 3, 1, 0.5, 0.25, 0, -1;
  const Eigen::MatrixXd A = with_spectrum(spectrum, 3);
  const SymmetricEigen e = symmetric_eigen_leading(A, [](const Eigen::VectorXd&) { return Eigen::Index(3); });
  REQUIRE(e.vectors.cols() == 3);
  CHECK((e.vectors.transpose() * e.vectors - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-10);
  CHECK((A * e.vectors - 3 * e.vectors).cwiseAbs().maxCoeff() < 1e-10);
}

TEST_CASE("parallel_tasks: every task once, BLAS single-threaded meanwhile, the thread count restored") {
  const int before = blas_threads();
  set_blas_threads(2);
  REQUIRE(blas_threads() == 2);
  const int n = 101;
  std::vector<std::atomic<int>> runs(n);
  std::atomic<int> blas_inside_max{0};
  parallel_tasks(n, [&](int i) {
    ++runs[size_t(i)];
    int seen = blas_threads();
    int old = blas_inside_max.load();
    while (seen > old && !blas_inside_max.compare_exchange_weak(old, seen)) {}
  });
  for (int i = 0; i < n; ++i) CHECK(runs[size_t(i)] == 1);
  CHECK(blas_inside_max == 1);
  CHECK(blas_threads() == 2);

  int count = 0;
  parallel_tasks(0, [&](int) { ++count; });
  CHECK(count == 0);

  set_blas_threads(1);  // one thread: the tasks run in order on the caller's thread
  std::vector<int> order;
  parallel_tasks(5, [&](int i) { order.push_back(i); });
  CHECK(order == std::vector<int>{0, 1, 2, 3, 4});
  set_blas_threads(before);
}

TEST_CASE("parallel_tasks: a task's exception reaches the caller, the thread count restored") {
  const int before = blas_threads();
  for (int threads : {1, 2}) {
    set_blas_threads(threads);
    std::atomic<int> ran{0};
    CHECK_THROWS_WITH_AS(parallel_tasks(20,
                                        [&](int i) {
                                          ++ran;
                                          if (i == 3) throw std::runtime_error("task 3 failed");
                                        }),
                         "task 3 failed", std::runtime_error);
    CHECK(ran >= 4);
    CHECK(blas_threads() == threads);
  }
  set_blas_threads(before);
}

TEST_CASE("validate_triangle_mesh names the caller and the problem") {
  RowMatrixXd V(3, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  TriangleIndices T(1, 3);
  T << 0, 1, 2;
  CHECK_NOTHROW(validate_triangle_mesh(V, T, "here"));
  TriangleIndices bad = T;
  bad(0, 2) = 3;
  CHECK_THROWS_WITH_AS(validate_triangle_mesh(V, bad, "here"), "here: triangle 0 has vertex index 3, outside [0, 3)",
                       InputError);
  bad(0, 2) = -1;
  CHECK_THROWS_AS(validate_triangle_mesh(V, bad, "here"), InputError);
  CHECK_THROWS_WITH_AS(validate_triangle_mesh(V, TriangleIndices(0, 3), "here"), "here: the mesh has no triangles",
                       InputError);
  CHECK_THROWS_WITH_AS(validate_triangle_mesh(RowMatrixXd(0, 3), T, "here"), "here: the mesh has no vertices",
                       InputError);
  RowMatrixXd nan = V;
  nan(1, 2) = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(validate_triangle_mesh(nan, T, "here"), InputError);
  CHECK_THROWS_AS(validate_triangle_mesh(RowMatrixXd(3, 2), T, "here"), InputError);
}

TEST_CASE("vertex_normals: area-weighted, unit, zero on unused vertices, outward on a tetrahedron") {
  // A unit right tetrahedron with outward-facing (counter-clockwise from outside) triangles, plus vertex 4 unused.
  RowMatrixXd V(5, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 5, 5, 5;
  TriangleIndices T(4, 3);
  T << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  const RowMatrixXd N = vertex_normals(V, T);
  REQUIRE(N.rows() == 5);
  for (int i = 0; i < 4; ++i) CHECK(N.row(i).norm() == doctest::Approx(1.0));
  CHECK(N.row(4).norm() == 0);
  const Eigen::RowVector3d centre(0.25, 0.25, 0.25);
  for (int i = 0; i < 4; ++i) CHECK(N.row(i).dot(V.row(i) - centre) > 0);
  // Vertex 0: three right triangles of area 1/2 with normals -x, -y, -z.
  CHECK((N.row(0) - Eigen::RowVector3d(-1, -1, -1) / std::sqrt(3.0)).norm() < 1e-15);
  // Vertex 1: -y and -z (area 1/2 each) and the slanted face (area sqrt(3)/2, normal (1,1,1)/sqrt(3)).
  const Eigen::RowVector3d n1 = (Eigen::RowVector3d(0, -1, 0) + Eigen::RowVector3d(0, 0, -1) +
                                 Eigen::RowVector3d(1, 1, 1)).normalized();
  CHECK((N.row(1) - n1).norm() < 1e-15);
  TriangleIndices out_of_range = T;
  out_of_range(2, 1) = 5;
  CHECK_THROWS_AS(vertex_normals(V, out_of_range), InputError);
}

namespace {

struct Pairs {
  Eigen::VectorXd distances;
  RowMatrixXd query_normals, match_normals;
  std::vector<bool> boundary;
};

// Ten pairs at distances 1..10 with equal normals (+z), none on the boundary.
Pairs ten_pairs() {
  Pairs p;
  p.distances = Eigen::VectorXd::LinSpaced(10, 1, 10);
  p.query_normals = p.match_normals = RowMatrixXd::Zero(10, 3);
  p.query_normals.col(2).setOnes();
  p.match_normals.col(2).setOnes();
  p.boundary.assign(10, false);
  return p;
}

std::vector<bool> select(const CorrespondenceRules& rules, const Pairs& p, Eigen::Index* count = nullptr) {
  std::vector<bool> mask;
  std::vector<double> scratch;
  const Eigen::Index n =
      select_inliers(rules, p.distances, p.query_normals, p.match_normals, p.boundary, mask, scratch);
  Eigen::Index set = 0;
  for (bool b : mask) set += b;
  CHECK(n == set);  // the count returned is the mask's
  if (count) *count = n;
  return mask;
}

std::vector<bool> first(int k, int n = 10) {
  std::vector<bool> mask(size_t(n), false);
  for (int i = 0; i < k; ++i) mask[size_t(i)] = true;
  return mask;
}

}  // namespace

TEST_CASE("select_inliers: distance, factor x median, normals, boundary") {
  CorrespondenceRules rules;
  rules.reject_angle_degrees = 180;
  rules.reject_boundary = false;
  Pairs p = ten_pairs();
  CHECK(select(rules, p) == first(10));

  rules.reject_distance = 4;  // inclusive
  CHECK(select(rules, p) == first(4));

  // reject_factor x the median of the pairs within reject_distance: median of 1..8 (element 4 of 8) is 5.
  rules.reject_distance = 8;
  rules.reject_factor = 1.2;
  CHECK(select(rules, p) == first(6));
  rules.reject_distance = std::numeric_limits<double>::infinity();  // median of 1..10 is 6
  CHECK(select(rules, p) == first(7));

  // A query without a match (infinite distance) is never an inlier, nor counted in the median
  // (of 1..9: 5, limit 6; counted, the median would be 6 and the limit 7.2).
  p.distances(9) = std::numeric_limits<double>::infinity();
  CHECK(select(rules, p) == first(6));
  rules.reject_factor = std::numeric_limits<double>::infinity();
  CHECK(select(rules, p) == first(9));
  p = ten_pairs();

  // A zero match normal marks a point on no triangle: never paired, even without the angle test.
  p.match_normals.row(2).setZero();
  std::vector<bool> expected = first(10);
  expected[2] = false;
  CHECK(select(rules, p) == expected);
  p = ten_pairs();

  // The boundary test, only when asked for and given flags.
  p.boundary[5] = true;
  CHECK(select(rules, p) == first(10));
  rules.reject_boundary = true;
  expected = first(10);
  expected[5] = false;
  CHECK(select(rules, p) == expected);
  p.boundary.clear();
  CHECK(select(rules, p) == first(10));
}

TEST_CASE("select_inliers: the angle test, with query normals of any length") {
  CorrespondenceRules rules;
  rules.reject_boundary = false;
  rules.reject_angle_degrees = 45;
  Pairs p = ten_pairs();
  // Query normals tilted from +z by 0, 10, ..., 90 degrees, and scaled by 3 (the length must not matter).
  for (int i = 0; i < 10; ++i) {
    const double a = i * 10 * M_PI / 180;
    p.query_normals.row(i) = 3 * Eigen::RowVector3d(std::sin(a), 0, std::cos(a));
  }
  CHECK(select(rules, p) == first(5));  // 0..40 degrees
  rules.reject_angle_degrees = 180;     // off
  CHECK(select(rules, p) == first(10));
  rules.reject_angle_degrees = 45;
  p.query_normals.row(1).setZero();  // a zero query normal fails the test
  std::vector<bool> expected = first(5);
  expected[1] = false;
  CHECK(select(rules, p) == expected);
  p.query_normals.resize(0, 3);  // no query normals: no angle test
  CHECK(select(rules, p) == first(10));
}

TEST_CASE("select_inliers and check_rules refuse bad input") {
  CorrespondenceRules rules;
  Pairs p = ten_pairs();
  std::vector<bool> mask;
  std::vector<double> scratch;
  CHECK_THROWS_AS(select_inliers(rules, p.distances, p.query_normals, RowMatrixXd::Zero(9, 3), p.boundary, mask,
                                 scratch),
                  InputError);
  CHECK_THROWS_AS(select_inliers(rules, p.distances, RowMatrixXd::Zero(4, 3), p.match_normals, p.boundary, mask,
                                 scratch),
                  InputError);
  CHECK_THROWS_AS(select_inliers(rules, p.distances, p.query_normals, p.match_normals, std::vector<bool>(3), mask,
                                 scratch),
                  InputError);
  CHECK_NOTHROW(check_rules(rules, "here"));
  rules.reject_distance = 0;
  CHECK_THROWS_WITH_AS(check_rules(rules, "here"), "here: reject_distance must be > 0 (or infinity)", InputError);
  rules = CorrespondenceRules();
  rules.reject_factor = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(check_rules(rules, "here"), InputError);
  rules = CorrespondenceRules();
  rules.reject_angle_degrees = -1;
  CHECK_THROWS_AS(check_rules(rules, "here"), InputError);
  rules = CorrespondenceRules();
  rules.threads = 0;  // all this process may use
  CHECK_NOTHROW(check_rules(rules, "here"));
  rules.threads = -1;
  CHECK_THROWS_AS(check_rules(rules, "here"), InputError);
}

// --- core/rasterise ---------------------------------------------------------------------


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
