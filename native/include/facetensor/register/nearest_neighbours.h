#pragma once
// Exact k-nearest-neighbour search in 3D: a kd-tree over an n x 3 point set,
// built once, then queried for many points at a time.
//
// Neighbours come nearest first; equal distances are ordered by the smaller
// point index, so the answer is the same as a brute-force stable sort and does
// not depend on the number of threads.
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "facetensor/core/types.h"

namespace facetensor {

using IndexMatrix = Eigen::Matrix<int64_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct NearestNeighbours {
  struct Node {
    double split = 0;      // the splitting coordinate (inner nodes)
    int32_t dim = -1;      // the splitting axis, -1 for a leaf
    int32_t left = -1, right = -1;  // children (inner nodes)
    int32_t begin = 0, end = 0;     // the leaf's points: order[begin, end)
  };
  std::vector<Node> nodes;          // nodes[0] is the root
  std::vector<double> xyz;          // the points in leaf order, 3 doubles each
  std::vector<int32_t> order;       // the original index of each of them
  Eigen::Index size() const { return Eigen::Index(order.size()); }
};

struct Neighbours {
  IndexMatrix indices;           // q x k, into the tree's points; -1 where fewer than k lie within the radius
  RowMatrixXd squared_distances; // q x k, infinity where the index is -1
};

// points: n x 3, n >= 1, finite. leaf_size: points per leaf (>= 1).
NearestNeighbours build_nearest_neighbours(const Eigen::Ref<const RowMatrixXd>& points, int leaf_size = 12);

// The k >= 1 nearest points of the tree to each row of queries (q x 3, finite), among those within
// max_distance (not squared; infinity for no limit). threads share the queries (0: all this process
// may use, core/threads.h); results are identical for any count.
Neighbours nearest_neighbours(const NearestNeighbours& tree, const Eigen::Ref<const RowMatrixXd>& queries, int k = 1,
                              double max_distance = std::numeric_limits<double>::infinity(), int threads = 0);

// The same search in a joint space: the cost of point j for query r is
//   |x_j - q_r|^2 + colour_weight^2 |colours_j - query_colours_r|^2,
// reported in squared_distances (max_distance bounds its square root). colours: n x c for the
// tree's points (its original order), query_colours: q x c, both finite; colour_weight finite, >= 0
// (the data's units per unit colour). The kd-tree prunes by the spatial part alone, a lower bound.
Neighbours nearest_neighbours_with_colour(const NearestNeighbours& tree, const Eigen::Ref<const RowMatrixXd>& colours,
                                          const Eigen::Ref<const RowMatrixXd>& queries,
                                          const Eigen::Ref<const RowMatrixXd>& query_colours, double colour_weight,
                                          int k = 1, double max_distance = std::numeric_limits<double>::infinity(),
                                          int threads = 0);

// Throws InputError(where: what must be rows x c ...) unless colours has rows rows, c >= 1 columns, all finite.
void check_colours(const Eigen::Ref<const RowMatrixXd>& colours, Eigen::Index rows, const char* what,
                   const std::string& where);

}  // namespace facetensor
