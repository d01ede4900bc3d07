#include "facetensor/register/nearest_neighbours.h"

#include "facetensor/core/threads.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>
#include <thread>

#include "facetensor/core/checks.h"

namespace facetensor {

namespace {

struct Item {
  double x[3];
  int32_t index;
};

// Splits at the median of the widest axis of the points' bounding box; the items are sorted
// in place, so the leaves end up as contiguous runs.
struct Builder {
  std::vector<Item>& items;
  std::vector<NearestNeighbours::Node>& nodes;
  int leaf_size;

  int32_t build(int32_t begin, int32_t end) {
    const int32_t id = int32_t(nodes.size());
    nodes.emplace_back();
    if (end - begin <= leaf_size) {
      nodes[size_t(id)].begin = begin;
      nodes[size_t(id)].end = end;
      return id;
    }
    double lo[3] = {items[size_t(begin)].x[0], items[size_t(begin)].x[1], items[size_t(begin)].x[2]};
    double hi[3] = {lo[0], lo[1], lo[2]};
    for (int32_t i = begin + 1; i < end; ++i)
      for (int c = 0; c < 3; ++c) {
        lo[c] = std::min(lo[c], items[size_t(i)].x[c]);
        hi[c] = std::max(hi[c], items[size_t(i)].x[c]);
      }
    int dim = 0;
    for (int c = 1; c < 3; ++c)
      if (hi[c] - lo[c] > hi[dim] - lo[dim]) dim = c;
    const int32_t mid = begin + (end - begin) / 2;
    std::nth_element(items.begin() + begin, items.begin() + mid, items.begin() + end,
                     [dim](const Item& a, const Item& b) { return a.x[dim] < b.x[dim]; });
    const double split = items[size_t(mid)].x[dim];
    const int32_t left = build(begin, mid);
    const int32_t right = build(mid, end);
    NearestNeighbours::Node& n = nodes[size_t(id)];
    n.dim = dim;
    n.split = split;
    n.left = left;
    n.right = right;
    n.begin = begin;
    n.end = end;
    return id;
  }
};

// The k best (squared distance, index) pairs so far, sorted, (d, i) lexicographically.
struct Best {
  double* d;
  int64_t* i;
  int k;

  bool better(double dist, int64_t idx) const {
    return dist < d[k - 1] || (dist == d[k - 1] && idx < i[k - 1]);
  }
  void insert(double dist, int64_t idx) {
    int j = k - 1;
    while (j > 0 && (dist < d[j - 1] || (dist == d[j - 1] && idx < i[j - 1]))) {
      d[j] = d[j - 1];
      i[j] = i[j - 1];
      --j;
    }
    d[j] = dist;
    i[j] = idx;
  }
};

// extra(j, dist): the added cost of leaf-order point j whose squared distance is dist (for the joint
// search with colour; >= 0, so the spatial bounds below stay lower bounds). The plain search adds none.
struct NoExtra {
  static constexpr bool adds = false;
  double operator()(int32_t, double) const { return 0; }
};

// The joint search's added cost: colour_weight^2 |colour of point j - the query's colour|^2.
struct ColourCost {
  static constexpr bool adds = true;
  const NearestNeighbours& tree;
  const Eigen::Ref<const RowMatrixXd>& colours;
  const Eigen::Ref<const RowMatrixXd>& query_colours;
  Eigen::Index r, c;
  double w2;
  double operator()(int32_t j, double) const {
    const Eigen::Index point = tree.order[size_t(j)];
    double sum = 0;
    for (Eigen::Index k = 0; k < c; ++k) {
      const double d = colours(point, k) - query_colours(r, k);
      sum += d * d;
    }
    return w2 * sum;
  }
};

template <class Extra>
void search(const NearestNeighbours& tree, int32_t id, const double q[3], double off[3], double bound, Best& best,
            const Extra& extra) {
  const NearestNeighbours::Node& n = tree.nodes[size_t(id)];
  if (n.dim < 0) {
    const double* x = tree.xyz.data() + 3 * size_t(n.begin);
    for (int32_t j = n.begin; j < n.end; ++j, x += 3) {
      const double a = x[0] - q[0], b = x[1] - q[1], c = x[2] - q[2];
      double dist = a * a + b * b + c * c;
      if constexpr (Extra::adds)
        if (dist <= best.d[best.k - 1]) dist += extra(j, dist);
      if (dist <= best.d[best.k - 1]) {
        const int64_t idx = tree.order[size_t(j)];
        if (best.better(dist, idx)) best.insert(dist, idx);
      }
    }
    return;
  }
  const double diff = q[n.dim] - n.split;
  const int32_t near = diff < 0 ? n.left : n.right, far = diff < 0 ? n.right : n.left;
  search(tree, near, q, off, bound, best, extra);
  // Lower bound on the far side: the query's offset from the cell, with this axis' term replaced.
  const double old = off[n.dim];
  const double far_bound = bound - old * old + diff * diff;
  if (far_bound <= best.d[best.k - 1]) {
    off[n.dim] = diff;
    search(tree, far, q, off, far_bound, best, extra);
    off[n.dim] = old;
  }
}

// The queries' searches, shared by threads; results identical for any count. per_query(r, best) runs one.
template <class PerQuery>
Neighbours run_queries(Eigen::Index q, int k, double r2, int threads, const PerQuery& per_query) {
  Neighbours out;
  out.indices.setConstant(q, k, std::numeric_limits<int64_t>::max());
  out.squared_distances.setConstant(q, k, r2);
  auto run = [&](Eigen::Index from, Eigen::Index to) {
    for (Eigen::Index r = from; r < to; ++r) {
      Best best{out.squared_distances.row(r).data(), out.indices.row(r).data(), k};
      per_query(r, best);
      for (int j = 0; j < k; ++j)
        if (best.i[j] == std::numeric_limits<int64_t>::max()) {
          best.i[j] = -1;
          best.d[j] = std::numeric_limits<double>::infinity();
        }
    }
  };
  const Eigen::Index per_thread = 512;  // below this a thread costs more than it saves
  const int used = int(std::max<Eigen::Index>(1, std::min<Eigen::Index>(threads, q / per_thread)));
  if (used == 1) {
    run(0, q);
  } else {
    std::vector<std::thread> pool;
    const Eigen::Index chunk = (q + used - 1) / used;
    for (int t = 1; t < used; ++t)
      pool.emplace_back(run, std::min(q, t * chunk), std::min(q, (t + 1) * chunk));
    run(0, std::min(q, chunk));
    for (auto& th : pool) th.join();
  }
  return out;
}

void check_queries(const NearestNeighbours& tree, const Eigen::Ref<const RowMatrixXd>& queries, int k,
                   double max_distance) {
  if (tree.size() < 1) throw InputError("nearest neighbours: the kd-tree is empty");
  if (queries.cols() != 3)
    throw InputError("nearest neighbours: the queries must be q x 3, got " + std::to_string(queries.rows()) +
                     " x " + std::to_string(queries.cols()));
  if (k < 1) throw InputError("nearest neighbours: k must be at least 1, got " + std::to_string(k));
  if (!(max_distance >= 0)) throw InputError("nearest neighbours: max_distance must be >= 0 (or infinity)");
}

}  // namespace

NearestNeighbours build_nearest_neighbours(const Eigen::Ref<const RowMatrixXd>& points, int leaf_size) {
  if (points.cols() != 3) throw InputError("nearest neighbours: the points must be n x 3, got " +
                                           std::to_string(points.rows()) + " x " + std::to_string(points.cols()));
  if (points.rows() < 1) throw InputError("nearest neighbours: the point set is empty");
  if (points.rows() > std::numeric_limits<int32_t>::max() / 2)
    throw InputError("nearest neighbours: too many points (" + std::to_string(points.rows()) + ")");
  if (leaf_size < 1) throw InputError("nearest neighbours: leaf_size must be at least 1");
  require_finite(points, "the kd-tree's points");
  NearestNeighbours tree;
  const int32_t n = int32_t(points.rows());
  std::vector<Item> items(static_cast<size_t>(n));
  for (int32_t j = 0; j < n; ++j) items[size_t(j)] = Item{{points(j, 0), points(j, 1), points(j, 2)}, j};
  tree.nodes.reserve(size_t(4 * (n / leaf_size + 1)));
  Builder{items, tree.nodes, leaf_size}.build(0, n);
  tree.order.resize(size_t(n));
  tree.xyz.resize(3 * size_t(n));
  for (int32_t j = 0; j < n; ++j) {
    tree.order[size_t(j)] = items[size_t(j)].index;
    for (int c = 0; c < 3; ++c) tree.xyz[3 * size_t(j) + size_t(c)] = items[size_t(j)].x[c];
  }
  return tree;
}

Neighbours nearest_neighbours(const NearestNeighbours& tree, const Eigen::Ref<const RowMatrixXd>& queries, int k,
                              double max_distance, int threads) {
  check_queries(tree, queries, k, max_distance);
  threads = resolve_threads(threads, "nearest neighbours");
  require_finite(queries, "the query points");
  const double r2 = std::isinf(max_distance) ? max_distance : max_distance * max_distance;
  return run_queries(queries.rows(), k, r2, threads, [&](Eigen::Index r, Best& best) {
    const double p[3] = {queries(r, 0), queries(r, 1), queries(r, 2)};
    double off[3] = {0, 0, 0};
    search(tree, 0, p, off, 0.0, best, NoExtra{});
  });
}

void check_colours(const Eigen::Ref<const RowMatrixXd>& colours, Eigen::Index rows, const char* what,
                   const std::string& where) {
  if (colours.rows() != rows || colours.cols() < 1)
    throw InputError(where + ": " + what + " must be " + std::to_string(rows) + " x c (c >= 1), got " +
                     std::to_string(colours.rows()) + " x " + std::to_string(colours.cols()));
  require_finite(colours, where + ": " + what);
}

Neighbours nearest_neighbours_with_colour(const NearestNeighbours& tree, const Eigen::Ref<const RowMatrixXd>& colours,
                                          const Eigen::Ref<const RowMatrixXd>& queries,
                                          const Eigen::Ref<const RowMatrixXd>& query_colours, double colour_weight,
                                          int k, double max_distance, int threads) {
  check_queries(tree, queries, k, max_distance);
  check_colours(colours, tree.size(), "the points' colours", "nearest neighbours");
  check_colours(query_colours, queries.rows(), "the queries' colours", "nearest neighbours");
  if (query_colours.cols() != colours.cols())
    throw InputError("nearest neighbours: the queries' colours have " + std::to_string(query_colours.cols()) +
                     " channels, the points' " + std::to_string(colours.cols()));
  if (!(colour_weight >= 0) || !std::isfinite(colour_weight))
    throw InputError("nearest neighbours: colour_weight must be finite and >= 0");
  threads = resolve_threads(threads, "nearest neighbours");
  require_finite(queries, "the query points");
  const double r2 = std::isinf(max_distance) ? max_distance : max_distance * max_distance;
  const double w2 = colour_weight * colour_weight;
  const Eigen::Index c = colours.cols();
  return run_queries(queries.rows(), k, r2, threads, [&](Eigen::Index r, Best& best) {
    const double p[3] = {queries(r, 0), queries(r, 1), queries(r, 2)};
    double off[3] = {0, 0, 0};
    search(tree, 0, p, off, 0.0, best, ColourCost{tree, colours, query_colours, r, c, w2});
  });
}

}  // namespace facetensor
