// register/: closest points on triangles, the kd-tree against brute force, and non-rigid ICP's steps.
#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <utility>
#include <vector>

#include "facetensor/core/errors.h"
#include "facetensor/register/closest_point.h"
#include "facetensor/register/nearest_neighbours.h"
#include "facetensor/register/nonrigid_icp.h"

using namespace facetensor;

namespace {

Eigen::Vector3d closest_on_segment(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return a + t * ab;
}

// The reference: the projection onto the triangle's plane if it lies inside, else the nearest of the
// closest points on the three edges.
Eigen::Vector3d reference_closest(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                  const Eigen::Vector3d& c) {
  const Eigen::Vector3d n = (b - a).cross(c - a);
  if (n.squaredNorm() > 0) {
    const Eigen::Vector3d q = p - (p - a).dot(n) / n.squaredNorm() * n;
    // q's barycentric coordinates from signed sub-areas
    const double u = (c - b).cross(q - b).dot(n), v = (a - c).cross(q - c).dot(n), w = (b - a).cross(q - a).dot(n);
    if (u >= 0 && v >= 0 && w >= 0) return q;
  }
  Eigen::Vector3d best = closest_on_segment(p, a, b);
  for (const Eigen::Vector3d& x : {closest_on_segment(p, b, c), closest_on_segment(p, c, a)})
    if ((x - p).squaredNorm() < (best - p).squaredNorm()) best = x;
  return best;
}

Eigen::Vector3d random_point(std::mt19937& rng, double scale) {
  std::normal_distribution<double> normal(0, scale);
  return {normal(rng), normal(rng), normal(rng)};
}

}  // namespace

TEST_CASE("closest_point_barycentric: the closest point of random triangles, against an independent construction") {
  std::mt19937 rng(7);
  int inside = 0, on_edge_or_vertex = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    const Eigen::Vector3d a = random_point(rng, 1), b = random_point(rng, 1), c = random_point(rng, 1);
    const Eigen::Vector3d p = random_point(rng, 2);
    const Eigen::Vector3d bary = closest_point_barycentric(p, a, b, c);
    REQUIRE(bary.sum() == doctest::Approx(1.0).epsilon(1e-12));
    REQUIRE(bary.minCoeff() >= -1e-12);
    const Eigen::Vector3d x = bary(0) * a + bary(1) * b + bary(2) * c;
    const Eigen::Vector3d ref = reference_closest(p, a, b, c);
    // The closest point of a triangle is unique: the points themselves agree.
    CHECK((x - ref).norm() < 1e-9 * (1 + (p - ref).norm()));
    (bary.minCoeff() > 1e-9 ? inside : on_edge_or_vertex)++;
  }
  // Both kinds of region were exercised.
  CHECK(inside > 100);
  CHECK(on_edge_or_vertex > 100);
}

TEST_CASE("closest_point_barycentric: vertex, edge and face regions exactly") {
  const Eigen::Vector3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  CHECK(closest_point_barycentric({-1, -1, 3}, a, b, c) == Eigen::Vector3d(1, 0, 0));
  CHECK(closest_point_barycentric({2, -0.5, -1}, a, b, c) == Eigen::Vector3d(0, 1, 0));
  CHECK(closest_point_barycentric({-0.1, 5, 0}, a, b, c) == Eigen::Vector3d(0, 0, 1));
  CHECK(closest_point_barycentric({0.25, -2, 1}, a, b, c).isApprox(Eigen::Vector3d(0.75, 0.25, 0)));
  CHECK(closest_point_barycentric({-3, 0.5, 0}, a, b, c).isApprox(Eigen::Vector3d(0.5, 0, 0.5)));
  CHECK(closest_point_barycentric({1, 1, 0.5}, a, b, c).isApprox(Eigen::Vector3d(0, 0.5, 0.5)));
  CHECK(closest_point_barycentric({0.2, 0.3, -4}, a, b, c).isApprox(Eigen::Vector3d(0.5, 0.2, 0.3)));
}

TEST_CASE("closest_point_barycentric: degenerate triangles give a point of the triangle, never NaN") {
  const Eigen::Vector3d a(0, 0, 0), b(1, 1, 1), p(0.3, 0.9, -0.2);
  for (const auto& tri : {std::vector<Eigen::Vector3d>{a, a, a}, std::vector<Eigen::Vector3d>{a, b, 2 * b},
                          std::vector<Eigen::Vector3d>{a, b, b}}) {
    const Eigen::Vector3d bary = closest_point_barycentric(p, tri[0], tri[1], tri[2]);
    REQUIRE(bary.allFinite());
    CHECK(bary.sum() == doctest::Approx(1.0));
    CHECK(bary.minCoeff() >= 0);
  }
  // On the segment a-b (c = b): the closest point of the segment.
  const Eigen::Vector3d bary = closest_point_barycentric(p, a, b, b);
  const Eigen::Vector3d x = bary(0) * a + (bary(1) + bary(2)) * b;
  CHECK((x - closest_on_segment(p, a, b)).norm() < 1e-12);
}

namespace {

// Brute force: all points by (squared distance, index), within max_distance, the first k.
std::vector<std::pair<double, int64_t>> brute_knn(const RowMatrixXd& P, const Eigen::RowVector3d& q, int k,
                                                  double max_distance) {
  std::vector<std::pair<double, int64_t>> all;
  const double r2 = std::isinf(max_distance) ? max_distance : max_distance * max_distance;
  for (Eigen::Index j = 0; j < P.rows(); ++j) {
    const double a = P(j, 0) - q(0), b = P(j, 1) - q(1), c = P(j, 2) - q(2);
    const double d = a * a + b * b + c * c;  // summed like the tree, so equal distances are equal
    if (d <= r2) all.emplace_back(d, j);
  }
  std::sort(all.begin(), all.end());
  if (all.size() > size_t(k)) all.resize(size_t(k));
  return all;
}

void check_against_brute_force(const RowMatrixXd& P, const RowMatrixXd& Q, int k, double max_distance,
                               int leaf_size) {
  const NearestNeighbours tree = build_nearest_neighbours(P, leaf_size);
  REQUIRE(tree.size() == P.rows());
  const Neighbours nn = nearest_neighbours(tree, Q, k, max_distance, 1);
  REQUIRE(nn.indices.rows() == Q.rows());
  REQUIRE(nn.indices.cols() == k);
  int mismatches = 0;
  for (Eigen::Index r = 0; r < Q.rows(); ++r) {
    const auto ref = brute_knn(P, Q.row(r), k, max_distance);
    for (int j = 0; j < k; ++j) {
      if (j < int(ref.size())) {
        mismatches += nn.indices(r, j) != ref[size_t(j)].second || nn.squared_distances(r, j) != ref[size_t(j)].first;
      } else {
        mismatches += nn.indices(r, j) != -1 || !std::isinf(nn.squared_distances(r, j));
      }
    }
  }
  CHECK(mismatches == 0);
  // The threads share the queries and change nothing.
  const Neighbours nn2 = nearest_neighbours(tree, Q, k, max_distance, 2);
  CHECK(nn2.indices == nn.indices);
  CHECK(nn2.squared_distances == nn.squared_distances);
}

}  // namespace

TEST_CASE("NearestNeighbours (kd-tree): k nearest neighbours equal brute force on random points") {
  std::mt19937 rng(11);
  std::normal_distribution<double> normal;
  RowMatrixXd P(3000, 3), Q(1500, 3);
  for (Eigen::Index i = 0; i < P.size(); ++i) P.data()[i] = normal(rng);
  for (Eigen::Index i = 0; i < Q.size(); ++i) Q.data()[i] = 1.5 * normal(rng);
  P.row(17) = P.row(2000);  // a duplicated point: the smaller index comes first
  Q.row(0) = P.row(17);
  for (int k : {1, 4, 9}) {
    CAPTURE(k);
    check_against_brute_force(P, Q, k, std::numeric_limits<double>::infinity(), 12);
    check_against_brute_force(P, Q, k, 0.3, 12);  // a radius: some queries have fewer than k
  }
  const Neighbours nn = nearest_neighbours(build_nearest_neighbours(P), Q.topRows(1), 2);
  CHECK(nn.indices(0, 0) == 17);
  CHECK(nn.indices(0, 1) == 2000);
  CHECK(nn.squared_distances(0, 0) == 0);
}

TEST_CASE("NearestNeighbours (kd-tree): exact ties on an integer grid are ordered by index, the radius is inclusive") {
  // Integer coordinates: squared distances are exact, so many neighbours tie.
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> coord(-6, 6);
  RowMatrixXd P(800, 3), Q(400, 3);
  for (Eigen::Index i = 0; i < P.size(); ++i) P.data()[i] = coord(rng);
  for (Eigen::Index i = 0; i < Q.size(); ++i) Q.data()[i] = coord(rng);
  for (int leaf : {1, 3, 12}) {
    CAPTURE(leaf);
    check_against_brute_force(P, Q, 6, std::numeric_limits<double>::infinity(), leaf);
    check_against_brute_force(P, Q, 6, 2.0, leaf);  // points at exactly distance 2 are included
  }
}

TEST_CASE("NearestNeighbours (kd-tree): bad input throws InputError") {
  RowMatrixXd P = RowMatrixXd::Zero(4, 3);
  CHECK_THROWS_AS(build_nearest_neighbours(RowMatrixXd(0, 3)), InputError);
  CHECK_THROWS_AS(build_nearest_neighbours(RowMatrixXd::Zero(4, 2)), InputError);
  CHECK_THROWS_AS(build_nearest_neighbours(P, 0), InputError);
  RowMatrixXd nan = P;
  nan(2, 1) = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(build_nearest_neighbours(nan), InputError);
  const NearestNeighbours tree = build_nearest_neighbours(P);
  CHECK_THROWS_AS(nearest_neighbours(tree, RowMatrixXd::Zero(2, 3), 0), InputError);
  CHECK_THROWS_AS(nearest_neighbours(tree, RowMatrixXd::Zero(2, 3), 1, -1.0), InputError);
  CHECK_THROWS_AS(nearest_neighbours(tree, RowMatrixXd::Zero(2, 3), 1, 1.0, -1), InputError);
  CHECK_THROWS_AS(nearest_neighbours(tree, nan.topRows(3), 1), InputError);
  CHECK_THROWS_AS(nearest_neighbours(NearestNeighbours(), RowMatrixXd::Zero(2, 3), 1), InputError);
}

// The steps of nonrigid_icp on their own.

TEST_CASE("template_edges: each edge once as (larger, smaller), sorted, degenerate sides dropped") {
  TriangleIndices F(3, 3);
  F << 0, 1, 2, 2, 1, 3, 3, 3, 1;
  CHECK(template_edges(F) == std::vector<std::pair<int, int>>{{1, 0}, {2, 0}, {2, 1}, {3, 1}, {3, 2}});
}

TEST_CASE("normalised_frame and deform_template: identity transforms give the template back") {
  RowMatrixXd V(4, 3);
  V << 1, 2, 3, 3, 2, 3, 1, 4, 3, 1, 2, 5;
  const NormalisedFrame frame = normalised_frame(V);
  CHECK((frame.centre - Eigen::RowVector3d(1.5, 2.5, 3.5)).norm() < 1e-12);
  const RowMatrixXd Vn = (V.rowwise() - frame.centre) / frame.radius;
  CHECK(std::sqrt(Vn.rowwise().squaredNorm().mean()) == doctest::Approx(1.0));
  RowMatrixXd X(16, 3);
  for (Eigen::Index i = 0; i < 4; ++i) X.block<4, 3>(4 * i, 0) << Eigen::Matrix3d::Identity(), Eigen::RowVector3d::Zero();
  CHECK((deform_template(Vn, X, frame) - V).cwiseAbs().maxCoeff() < 1e-12);
  // vertex 1's transform: a translation by (0, 0, 1) in normalised units, frame.radius in the original
  X(4 * 1 + 3, 2) = 1;
  const RowMatrixXd moved = deform_template(Vn, X, frame);
  CHECK(moved(1, 2) == doctest::Approx(V(1, 2) + frame.radius));
  CHECK((moved.row(0) - V.row(0)).norm() < 1e-12);
  CHECK_THROWS_AS(normalised_frame(RowMatrixXd::Ones(3, 3)), InputError);
}
