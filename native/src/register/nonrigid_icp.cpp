#include "facetensor/register/nonrigid_icp.h"

#include <Eigen/CholmodSupport>
#include <algorithm>
#include <array>
#include <limits>
#include <memory>
#include <cmath>
#include <string>
#include <utility>

#include "facetensor/core/checks.h"
#include "facetensor/core/triangle_mesh.h"

namespace facetensor {

std::vector<NonrigidStage> default_nonrigid_stages() {
  std::vector<NonrigidStage> stages;
  for (double a : {100.0, 50.0, 20.0, 10.0, 5.0, 2.0, 1.0, 0.5}) stages.push_back({a, a / 10, 5});
  return stages;
}

namespace {

// relative to the stiffness term, whose null space it closes
constexpr double kAnchor = 1e-9;

using SparseMatrix = Eigen::SparseMatrix<double, Eigen::ColMajor, int>;
using RowSparse = Eigen::SparseMatrix<double, Eigen::RowMajor, int>;

// The system K = alpha^2 S + sum_i w_i^2 d_i d_i^T + beta^2 sum_l d_l d_l^T, d_i = [x_i 1] in block i,
// stored as its lower triangle with one pattern for every iteration. S = (graph Laplacian) kron G^2.
struct System {
  SparseMatrix K;
  std::vector<double> stiffness_values;        // S, aligned with K's values
  std::vector<std::array<int, 10>> block;      // per vertex: the value slots of its 4 x 4 lower block
  std::vector<std::array<int, 4>> edge;        // per edge (a > b): the slots of (4a + r, 4b + r)
};

// The slot of component c's diagonal entry within a vertex block (columns c, rows c..3 in order).
constexpr int kDiagonal[4] = {0, 4, 7, 9};

int slot(const SparseMatrix& K, int row, int col) {
  const int* begin = K.innerIndexPtr() + K.outerIndexPtr()[col];
  const int* end = K.innerIndexPtr() + K.outerIndexPtr()[col + 1];
  const int* it = std::lower_bound(begin, end, row);
  return int(it - K.innerIndexPtr());
}

System build_system(Eigen::Index n, const std::vector<std::pair<int, int>>& edges, double gamma) {
  const double g2[4] = {1, 1, 1, gamma * gamma};
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(size_t(n) * 10 + edges.size() * 4);
  for (Eigen::Index i = 0; i < n; ++i)
    for (int c = 0; c < 4; ++c)
      for (int r = c; r < 4; ++r) entries.emplace_back(int(4 * i + r), int(4 * i + c), 0.0);
  for (const auto& [a, b] : edges)  // a > b: the lower triangle holds (4a + r, 4b + r)
    for (int r = 0; r < 4; ++r) entries.emplace_back(4 * a + r, 4 * b + r, 0.0);
  System s;
  s.K.resize(int(4 * n), int(4 * n));
  s.K.setFromTriplets(entries.begin(), entries.end());
  s.K.makeCompressed();
  s.stiffness_values.assign(size_t(s.K.nonZeros()), 0.0);
  std::vector<double> degree(size_t(n), 0.0);
  for (const auto& [a, b] : edges) {
    degree[size_t(a)] += 1;
    degree[size_t(b)] += 1;
  }
  s.edge.resize(edges.size());
  for (size_t e = 0; e < edges.size(); ++e)
    for (int r = 0; r < 4; ++r) {
      const int at = slot(s.K, 4 * edges[e].first + r, 4 * edges[e].second + r);
      s.edge[e][size_t(r)] = at;
      s.stiffness_values[size_t(at)] = -g2[r];
    }
  s.block.resize(size_t(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    int k = 0;
    for (int c = 0; c < 4; ++c)
      for (int r = c; r < 4; ++r) {
        const int at = slot(s.K, int(4 * i + r), int(4 * i + c));
        s.block[size_t(i)][size_t(k++)] = at;
        if (r == c) s.stiffness_values[size_t(at)] = degree[size_t(i)] * g2[r];
      }
  }
  return s;
}

// Preconditioned conjugate gradients on K X = B (3 columns at once, each its own CG), from X as
// given. The preconditioner: K without the couplings between the four components of each vertex's
// transform (the x, y, z and translation rows), i.e. four n x n sparse matrices, each a weighted graph
// Laplacian plus a diagonal, factorised exactly (their symbolic factorisation is done once). It holds
// all of the stiffness term, where the conditioning is hard, and most of the data term.
class ComponentPreconditioner {
 public:
  ComponentPreconditioner(Eigen::Index n, const std::vector<std::pair<int, int>>& edges) : n_(n) {
    std::vector<Eigen::Triplet<double>> entries;
    for (Eigen::Index i = 0; i < n; ++i) entries.emplace_back(int(i), int(i), 1.0);
    for (const auto& [a, b] : edges) entries.emplace_back(a, b, 1.0);
    M_.resize(int(n), int(n));
    M_.setFromTriplets(entries.begin(), entries.end());
    M_.makeCompressed();
    diagonal_.resize(size_t(n));
    for (Eigen::Index i = 0; i < n; ++i) diagonal_[size_t(i)] = slot(M_, int(i), int(i));
    edge_.resize(edges.size());
    for (size_t e = 0; e < edges.size(); ++e) edge_[e] = slot(M_, edges[e].first, edges[e].second);
    for (auto& c : chol_) {
      c.cholmod().print = 0;
      c.analyzePattern(M_);
    }
    part_.resize(n, 3);
  }

  void factorise(const System& sys) {
    const double* K = sys.K.valuePtr();
    for (int c = 0; c < 4; ++c) {
      double* m = M_.valuePtr();
      for (Eigen::Index i = 0; i < n_; ++i) m[diagonal_[size_t(i)]] = K[sys.block[size_t(i)][size_t(kDiagonal[c])]];
      for (size_t e = 0; e < edge_.size(); ++e) m[edge_[e]] = K[sys.edge[e][size_t(c)]];
      chol_[size_t(c)].factorize(M_);
      if (chol_[size_t(c)].info() != Eigen::Success) throw InputError("nonrigid_icp: the preconditioner is singular");
    }
  }

  void apply(const RowMatrixXd& R, RowMatrixXd& Z) const {
    for (int c = 0; c < 4; ++c) {
      for (Eigen::Index i = 0; i < n_; ++i) part_.row(i) = R.row(4 * i + c);
      part_ = chol_[size_t(c)].solve(part_);
      for (Eigen::Index i = 0; i < n_; ++i) Z.row(4 * i + c) = part_.row(i);
    }
  }

 private:
  Eigen::Index n_;
  SparseMatrix M_;
  std::vector<int> diagonal_, edge_;
  mutable Eigen::MatrixXd part_;  // n x 3 scratch
  std::array<Eigen::CholmodSimplicialLLT<SparseMatrix, Eigen::Lower>, 4> chol_;
};

// A: the full symmetric matrix (both triangles: a plain product is faster than a self-adjoint view).
int conjugate_gradients(const RowSparse& A, const ComponentPreconditioner& M, const RowMatrixXd& B, RowMatrixXd& X,
                        double tolerance, int max_iterations) {
  RowMatrixXd R = B - A * X, Z(B.rows(), 3), P, Q;
  M.apply(R, Z);
  P = Z;
  Eigen::Array3d rz = (R.array() * Z.array()).colwise().sum().transpose();
  const Eigen::Array3d limit = tolerance * B.colwise().norm().transpose().array();
  int it = 0;
  for (; it < max_iterations; ++it) {
    if ((R.colwise().norm().transpose().array() <= limit).all()) break;
    Q = A * P;
    const Eigen::Array3d pq = (P.array() * Q.array()).colwise().sum().transpose();
    const Eigen::Array3d step = (pq > 0).select(rz / pq, 0.0);
    X += P * step.matrix().asDiagonal();
    R -= Q * step.matrix().asDiagonal();
    M.apply(R, Z);
    const Eigen::Array3d rz_next = (R.array() * Z.array()).colwise().sum().transpose();
    const Eigen::Array3d beta = (rz > 0).select(rz_next / rz, 0.0);
    P = Z + P * beta.matrix().asDiagonal();
    rz = rz_next;
  }
  return it;
}

// Position and colour together, at most 3 + kMaxColourChannels values (no heap allocation).
constexpr Eigen::Index kMaxColourChannels = 4;
using JointVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 3 + kMaxColourChannels, 1>;

// The closest scan points in the joint space of position and colour: for vertex i, the triangles
// around its k joint-nearest scan vertices are searched for the point y minimising
// |x_i - y|^2 + w^2 |c_i - c(y)|^2, the colour c(y) linear over each triangle (the closest point to
// (x_i, w c_i) of the triangle lifted to (y, w c(y))). distances: the spatial ones.
void joint_closest_points(const SurfaceIndex& scan, const RowMatrixXd& scan_colours, const RowMatrixXd& V,
                          const RowMatrixXd& colours, double w, int k, int threads, ClosestPoints& out) {
  const Eigen::Index n = V.rows(), c = colours.cols();
  k = int(std::min<Eigen::Index>(k, scan.tree.size()));
  const Neighbours nn = nearest_neighbours_with_colour(scan.tree, scan_colours, V, colours, w, k,
                                                       std::numeric_limits<double>::infinity(), threads);
  auto lifted = [&](const Eigen::RowVector3d& x, const auto& colour) {
    JointVector v(3 + c);
    v.head<3>() = x.transpose();
    v.tail(c) = w * colour.transpose();
    return v;
  };
  out.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    closest_on_nearby_triangles(scan, nn, i, k, lifted(V.row(i), colours.row(i)),
                                [&](int v) { return lifted(scan.vertices.row(v), scan_colours.row(v)); }, out);
    out.distances(i) = (out.points.row(i) - V.row(i)).norm();
  }
}

void check_stages(const std::vector<NonrigidStage>& stages) {
  if (stages.empty()) throw InputError("nonrigid_icp: the stage list is empty");
  for (size_t k = 0; k < stages.size(); ++k) {
    const auto& st = stages[k];
    if (!(st.stiffness > 0) || !std::isfinite(st.stiffness))
      throw InputError("nonrigid_icp: stage " + std::to_string(k) + " has stiffness " + std::to_string(st.stiffness) +
                       " (must be > 0)");
    if (!(st.landmark_weight >= 0) || !std::isfinite(st.landmark_weight))
      throw InputError("nonrigid_icp: stage " + std::to_string(k) + " has a landmark weight below 0");
    if (st.max_iterations < 1)
      throw InputError("nonrigid_icp: stage " + std::to_string(k) + " has max_iterations < 1");
  }
}

void check_options(const NonrigidIcpOptions& o) {
  if (!(o.gamma > 0) || !std::isfinite(o.gamma)) throw InputError("nonrigid_icp: gamma must be > 0");
  if (!(o.tolerance >= 0)) throw InputError("nonrigid_icp: the tolerance must be >= 0");
  if (!(o.refactor_fraction >= 0)) throw InputError("nonrigid_icp: refactor_fraction must be >= 0");
  if (!(o.tangential_weight >= 0 && o.tangential_weight <= 1))
    throw InputError("nonrigid_icp: tangential_weight must be in [0, 1]");
  if (!(o.colour_weight >= 0) || !std::isfinite(o.colour_weight))
    throw InputError("nonrigid_icp: colour_weight must be finite and >= 0");
  check_rules(o.rules, "nonrigid_icp");
}

// The colour cue's inputs, whenever it is asked for or either colour set is given.
void check_colour_options(const NonrigidIcpOptions& o, Eigen::Index n, Eigen::Index n_scan) {
  const bool colour = o.colour_weight > 0 || o.template_colours.size() > 0 || o.scan_colours.size() > 0;
  if (!colour) return;
  check_colours(o.template_colours, n, "the template's colours", "nonrigid_icp");
  if (o.template_colours.cols() > kMaxColourChannels)
    throw InputError("nonrigid_icp: the colours have " + std::to_string(o.template_colours.cols()) +
                     " channels, at most " + std::to_string(kMaxColourChannels) + " are supported");
  check_colours(o.scan_colours, n_scan, "the scan's colours", "nonrigid_icp");
  if (o.template_colours.cols() != o.scan_colours.cols())
    throw InputError("nonrigid_icp: the template's colours have " + std::to_string(o.template_colours.cols()) +
                     " channels, the scan's " + std::to_string(o.scan_colours.cols()));
}

double mean_edge_length(const Eigen::Ref<const RowMatrixXd>& V, const std::vector<std::pair<int, int>>& edges) {
  double edge_sum = 0;
  for (const auto& [a, b] : edges) edge_sum += (V.row(a) - V.row(b)).norm();
  return edge_sum / double(std::max<size_t>(1, edges.size()));
}

// The linear solve of each iteration, direct (CHOLMOD supernodal) or iterative (preconditioned CG),
// with what it keeps between iterations: the symbolic factorisation, or the preconditioner and the
// stiffness it was made for.
class StepSolver {
 public:
  StepSolver(bool direct, const System& sys, Eigen::Index n, const std::vector<std::pair<int, int>>& edges)
      : direct_(direct) {
    if (direct_) {
      solver_.cholmod().print = 0;  // failures become exceptions below, not messages on stdout
      solver_.analyzePattern(sys.K);  // once: the pattern never changes
    } else {
      preconditioner_ = std::make_unique<ComponentPreconditioner>(n, edges);
    }
  }

  bool direct() const { return direct_; }

  // Factorise what needs it: the direct solver's matrix whenever it was rebuilt (refactor); the
  // iterative solver's preconditioner at a stage's start, while the stiffness is within a factor 2.5
  // of the one it was made for (the eigenvalues of M^-1 K stay within about that factor).
  void factorise(const System& sys, double stiffness, bool refactor, bool stage_start, NonrigidIcp& out) {
    const bool precondition = !direct_ && stage_start && !(stiffness * 2.5 > preconditioned_stiffness_);
    if (precondition) preconditioned_stiffness_ = stiffness;
    if (!(direct_ && refactor) && !precondition) return;
    ++out.factorisations;
    if (!direct_) return preconditioner_->factorise(sys);
    solver_.factorize(sys.K);
    if (solver_.info() != Eigen::Success)
      throw InputError("nonrigid_icp: the system is singular at stiffness " + std::to_string(stiffness) +
                       " (too few correspondences, or all on a plane)");
  }

  // K X = rhs, X updated (the iterative solver starts from X as given).
  void solve(const System& sys, const RowMatrixXd& rhs, const NonrigidIcpOptions& o, RowMatrixXd& X, NonrigidIcp& out) {
    if (direct_) {
      X = solver_.solve(rhs);
      return;
    }
    full_ = sys.K.selfadjointView<Eigen::Lower>();
    out.cg_iterations += conjugate_gradients(full_, *preconditioner_, rhs, X, o.cg_tolerance, o.cg_max_iterations);
  }

 private:
  bool direct_;
  Eigen::CholmodSupernodalLLT<SparseMatrix, Eigen::Lower> solver_;
  std::unique_ptr<ComponentPreconditioner> preconditioner_;
  RowSparse full_;  // both triangles of K, for the products of the iterative solver
  double preconditioned_stiffness_ = std::numeric_limits<double>::infinity();
};

// One registration's state between the steps of nonrigid_icp: the per-vertex affine transforms X
// (4n x 3, acting on normalised template coordinates), the deformed template V (original units), the
// correspondences of V and the system.
class NonrigidRun {
 public:
  NonrigidRun(const Eigen::Ref<const RowMatrixXd>& V0, const Eigen::Ref<const TriangleIndices>& F,
              const SurfaceIndex& scan, const std::vector<int64_t>& landmark_vertices,
              const Eigen::Ref<const RowMatrixXd>& landmark_points, const NonrigidIcpOptions& o)
      : V0_(V0), F_(F), scan_(scan), landmark_vertices_(landmark_vertices), landmark_points_(landmark_points), o_(o),
        n_(V0.rows()), L_(landmark_vertices.size()), edges_(template_edges(F)), mean_edge_(mean_edge_length(V0, edges_)),
        frame_(normalised_frame(V0)), Vn_((V0.rowwise() - frame_.centre) / frame_.radius),
        sys_(build_system(n_, edges_, o.gamma)), solver_(o.solver == NonrigidSolver::Direct, sys_, n_, edges_),
        X_(identity_transforms(n_)), V_(V0), rhs_(4 * n_, 3),
        start_normals_(o.tangential_weight > 0 ? vertex_normals(V0, F) : RowMatrixXd()) {}

  // A stage's iterations, until the vertices move less than tolerance x the mean edge; then its fit.
  void run_stage(const NonrigidStage& stage) {
    NonrigidStageReport report;
    report.stiffness = stage.stiffness;
    report.landmark_weight = L_ > 0 ? stage.landmark_weight : 0;
    factored_.clear();  // the inlier set of the current factorisation
    for (int it = 0; it < stage.max_iterations; ++it) {
      ++report.iterations;
      if (iterate(stage, report.landmark_weight)) break;
    }
    report.n_inliers = matched_ = correspondences();  // the stage's fit, at its final vertices
    double sum = 0;
    for (Eigen::Index i = 0; i < n_; ++i)
      if (keep_[size_t(i)]) sum += cp_.distances(i) * cp_.distances(i);
    report.rms = report.n_inliers > 0 ? std::sqrt(sum / double(report.n_inliers)) : 0;
    out_.stages.push_back(report);
  }

  NonrigidIcp finish() {
    out_.vertices = V_;
    out_.residuals = cp_.distances;
    out_.inlier_mask = keep_;
    out_.closest = cp_.points;
    if (L_ > 0) {
      double sum = 0;
      for (size_t l = 0; l < L_; ++l)
        sum += (V_.row(landmark_vertices_[l]) - landmark_points_.row(Eigen::Index(l))).squaredNorm();
      out_.landmark_rms = std::sqrt(sum / double(L_));
    }
    return std::move(out_);
  }

 private:
  static RowMatrixXd identity_transforms(Eigen::Index n) {
    RowMatrixXd X(4 * n, 3);
    for (Eigen::Index i = 0; i < n; ++i) X.block<4, 3>(4 * i, 0) << Eigen::Matrix3d::Identity(), Eigen::RowVector3d::Zero();
    return X;
  }

  // V's correspondences into cp and keep; with the colour cue, closest in position and colour together.
  Eigen::Index correspondences() {
    if (!(o_.colour_weight > 0))
      return find_correspondences(scan_, V_, vertex_normals(V_, F_), o_.rules, cp_, keep_, scratch_);
    joint_closest_points(scan_, o_.scan_colours, V_, o_.template_colours, o_.colour_weight, o_.rules.neighbours,
                         o_.rules.threads, cp_);
    return select_correspondences(scan_, vertex_normals(V_, F_), o_.rules, cp_, keep_, scratch_);
  }

  // The target of vertex i: its closest point, less the tangential_weight share of its sliding from the start.
  Eigen::RowVector3d target_of(Eigen::Index i) const {
    const Eigen::RowVector3d u = cp_.points.row(i);
    if (o_.tangential_weight <= 0) return u;
    const Eigen::RowVector3d offset = u - V0_.row(i), normal = start_normals_.row(i);
    return u - o_.tangential_weight * (offset - offset.dot(normal) * normal);
  }

  Eigen::RowVector3d to_normalised(const Eigen::RowVector3d& p) const { return (p - frame_.centre) / frame_.radius; }

  // Whether the matrix is rebuilt: the iterative solver always takes the exact matrix (building it is
  // cheap); the direct one at a stage's start and when more than refactor_fraction of the pairs changed
  // their inlier status, else it keeps the factorisation (and its weights) and only the targets move.
  bool needs_refactor() const {
    if (factored_.empty()) return true;
    Eigen::Index changed = 0;
    for (Eigen::Index i = 0; i < n_; ++i) changed += keep_[size_t(i)] != factored_[size_t(i)];
    return !solver_.direct() || double(changed) > o_.refactor_fraction * double(n_);
  }

  // One pair's term: weight d d^T into vertex i's block (when the matrix is rebuilt), weight d target into rhs.
  void add(Eigen::Index i, const Eigen::RowVector3d& target, double weight, bool refactor) {
    double* values = sys_.K.valuePtr();
    const double d[4] = {Vn_(i, 0), Vn_(i, 1), Vn_(i, 2), 1.0};
    if (refactor) {
      const auto& b = sys_.block[size_t(i)];
      int k = 0;
      for (int c = 0; c < 4; ++c)
        for (int r = c; r < 4; ++r) values[b[size_t(k++)]] += weight * d[r] * d[c];
    }
    for (int r = 0; r < 4; ++r) rhs_.row(4 * i + r) += weight * d[r] * target;
  }

  // K = alpha^2 S + data blocks; rhs = sum w_i d_i u_i^T (+ landmarks), all in normalised units.
  void assemble(double a2, double b2, bool refactor) {
    double* values = sys_.K.valuePtr();
    if (refactor)
      for (Eigen::Index k = 0; k < sys_.K.nonZeros(); ++k) values[k] = a2 * sys_.stiffness_values[size_t(k)];
    // A tiny pull towards the current transforms keeps K positive definite where data leave a direction
    // free (a flat template says nothing about its normal column); it shrinks a step by about 1e-9 x alpha^2.
    const double anchor = kAnchor * std::max(1.0, a2);
    if (refactor)
      for (Eigen::Index i = 0; i < n_; ++i)
        for (int d = 0, k = 0; d < 4; k += 4 - d, ++d) values[sys_.block[size_t(i)][size_t(k)]] += anchor;
    rhs_ = anchor * X_;
    for (Eigen::Index i = 0; i < n_; ++i)
      if (factored_[size_t(i)]) add(i, to_normalised(target_of(i)), 1.0, refactor);
    if (b2 > 0)
      for (size_t l = 0; l < L_; ++l)
        add(landmark_vertices_[l], to_normalised(landmark_points_.row(Eigen::Index(l))), b2, refactor);
  }

  // One iteration: correspondences, the system, its solve, the deformed template. Returns whether
  // the vertices moved less than tolerance x the mean template edge (the stage ends).
  bool iterate(const NonrigidStage& stage, double landmark_weight) {
    const double a2 = stage.stiffness * stage.stiffness, b2 = landmark_weight * landmark_weight;
    // The correspondences of V: the previous stage's report found them already at a stage's start.
    const Eigen::Index count = matched_ >= 0 ? matched_ : correspondences();
    matched_ = -1;  // V moves below
    const Eigen::Index need = 4;  // points in general position fix one affine map
    if (count + Eigen::Index(b2 > 0 ? L_ : 0) < need)
      throw InputError("nonrigid_icp: only " + std::to_string(count) + " correspondences survive the rejection at " +
                       "stiffness " + std::to_string(stage.stiffness) +
                       "; is the template rigidly aligned to the scan, and the rejection distance large enough?");
    const bool stage_start = factored_.empty();
    const bool refactor = needs_refactor();
    if (refactor) factored_ = keep_;
    assemble(a2, b2, refactor);
    solver_.factorise(sys_, stage.stiffness, refactor, stage_start, out_);
    solver_.solve(sys_, rhs_, o_, X_, out_);
    RowMatrixXd next = deform_template(Vn_, X_, frame_);
    require_finite(next, "nonrigid_icp: the deformed template");
    const double move = std::sqrt((next - V_).rowwise().squaredNorm().mean());
    V_ = std::move(next);
    ++out_.iterations;
    return move < o_.tolerance * mean_edge_;
  }

  const Eigen::Ref<const RowMatrixXd>& V0_;
  const Eigen::Ref<const TriangleIndices>& F_;
  const SurfaceIndex& scan_;
  const std::vector<int64_t>& landmark_vertices_;
  const Eigen::Ref<const RowMatrixXd>& landmark_points_;
  const NonrigidIcpOptions& o_;
  const Eigen::Index n_;
  const size_t L_;
  const std::vector<std::pair<int, int>> edges_;
  const double mean_edge_;
  const NormalisedFrame frame_;
  const RowMatrixXd Vn_;  // normalised template coordinates (the transforms act on them)
  System sys_;
  StepSolver solver_;
  RowMatrixXd X_;
  RowMatrixXd V_;  // deformed, original units
  RowMatrixXd rhs_;
  const RowMatrixXd start_normals_;
  NonrigidIcp out_;
  ClosestPoints cp_;
  std::vector<bool> keep_, factored_;
  std::vector<double> scratch_;
  Eigen::Index matched_ = -1;  // >= 0: cp and keep hold V's correspondences (that many kept)
};

}  // namespace

std::vector<std::pair<int, int>> template_edges(const Eigen::Ref<const TriangleIndices>& F) {
  std::vector<std::pair<int, int>> edges;
  edges.reserve(size_t(3 * F.rows()));
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int c = 0; c < 3; ++c) {
      const int a = F(f, c), b = F(f, (c + 1) % 3);
      if (a != b) edges.emplace_back(std::max(a, b), std::min(a, b));
    }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  return edges;
}

NormalisedFrame normalised_frame(const Eigen::Ref<const RowMatrixXd>& V) {
  NormalisedFrame frame;
  frame.centre = V.colwise().mean();
  frame.radius = std::sqrt((V.rowwise() - frame.centre).rowwise().squaredNorm().mean());
  if (!(frame.radius > 0)) throw InputError("nonrigid_icp: the template's vertices all coincide");
  return frame;
}

RowMatrixXd deform_template(const RowMatrixXd& normalised, const RowMatrixXd& X, const NormalisedFrame& frame) {
  const Eigen::Index n = normalised.rows();
  RowMatrixXd next(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::RowVector4d d(normalised(i, 0), normalised(i, 1), normalised(i, 2), 1.0);
    next.row(i) = (d * X.block<4, 3>(4 * i, 0)) * frame.radius + frame.centre;
  }
  return next;
}

NonrigidIcp nonrigid_icp(const Eigen::Ref<const RowMatrixXd>& V0, const Eigen::Ref<const TriangleIndices>& F,
                         const SurfaceIndex& scan, const std::vector<int64_t>& landmark_vertices,
                         const Eigen::Ref<const RowMatrixXd>& landmark_points, const NonrigidIcpOptions& o) {
  validate_triangle_mesh(V0, F, "nonrigid_icp: the template");
  const std::vector<NonrigidStage> stages = o.stages.empty() ? default_nonrigid_stages() : o.stages;
  check_stages(stages);
  check_options(o);
  check_landmarks(landmark_vertices, landmark_points, V0.rows(), "nonrigid_icp");
  check_colour_options(o, V0.rows(), scan.vertices.rows());
  NonrigidRun run(V0, F, scan, landmark_vertices, landmark_points, o);
  for (const NonrigidStage& stage : stages) run.run_stage(stage);
  return run.finish();
}

}  // namespace facetensor
