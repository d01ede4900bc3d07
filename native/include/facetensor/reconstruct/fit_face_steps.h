#pragma once
// fit_face's steps (fit_face.h), each on its own so that each can be tested: the model gathered at
// the vertices the fit reads, (1) the sliding landmarks' choice, (2) the camera, (3) the
// coefficients' normal equations and their box-constrained solve, and the reprojection error.
#include <cstdint>
#include <unordered_map>
#include <vector>

#include "facetensor/core/types.h"
#include "facetensor/reconstruct/fit_face.h"

namespace facetensor::fit_face_steps {

// Throws InputError unless the inputs are as fit_face (fit_face.h) takes them.
void check_inputs(const Eigen::Ref<const RowMatrixXd>& points, const std::vector<int64_t>& landmark_vertices,
                  const LandmarkContour& contour, const Eigen::Ref<const RowMatrixXd>& mean,
                  const Eigen::Ref<const RowMatrixXf>& identity, const Eigen::Ref<const RowMatrixXf>& expression,
                  const FaceFitOptions& options);

// The landmark vertices and every contour candidate (repeats kept); InputError for one not in the mean.
std::vector<int64_t> used_vertices(const std::vector<int64_t>& landmark_vertices, const LandmarkContour& contour,
                                   Eigen::Index n_vertices);

// The model restricted to the vertices a fit uses: their mean (3 per vertex) and basis rows
// (3 per vertex x K coefficients, identity then expression), gathered once.
struct LocalModel {
  std::unordered_map<int64_t, Eigen::Index> slot;
  Eigen::VectorXd mean;
  Eigen::MatrixXd basis;
  Eigen::Vector3d point(int64_t v, const Eigen::VectorXd& x) const {
    const Eigen::Index s = slot.at(v);
    return mean.segment<3>(3 * s) + basis.middleRows<3>(3 * s).lazyProduct(x);  // lazy: no BLAS call per vertex
  }
};

// k identity rows then every row of `expression`, at `vertices` (sorted, repeats dropped).
LocalModel gather(const std::vector<int64_t>& vertices, const Eigen::Ref<const RowMatrixXd>& mean,
                  const Eigen::Ref<const RowMatrixXf>& identity, Eigen::Index k,
                  const Eigen::Ref<const RowMatrixXf>& expression);

// L x 3: the shape x at each landmark's vertex.
RowMatrixXd landmark_points(const LocalModel& local, const std::vector<int64_t>& landmark_vertices,
                            const Eigen::VectorXd& x);

// Step 1 for landmark l: the occluding contour along its row (LandmarkContour), the candidate
// farthest out among the grazing ones, else among those facing the camera; -1 when the row is empty,
// the outward direction is seen end-on, or no candidate qualifies.
int64_t outline_vertex(const LandmarkContour& contour, Eigen::Index l, const LocalModel& local,
                       const Eigen::VectorXd& x, const Eigen::Matrix3d& R);

// Step 1 for every sliding landmark: landmark_vertices[l] moves to its outline vertex where there is one.
void slide(const LandmarkContour& contour, const LocalModel& local, const Eigen::VectorXd& x, const Eigen::Matrix3d& R,
           std::vector<int64_t>& landmark_vertices);

// Step 2: fit's cameras from the pairs: orthographic, and camera (refined to a perspective one when
// options.perspective, else the orthographic one).
void fit_camera(const Eigen::Ref<const RowMatrixXd>& points, const RowMatrixXd& model_points,
                const FaceFitOptions& options, FaceFit& fit);

// The rotation of fit's current camera.
const Eigen::Matrix3d& camera_rotation(const FaceFit& fit);

// Pixels (L x 2) of the model points through fit's current camera.
RowMatrixXd project_landmarks(const FaceFit& fit, const RowMatrixXd& model_points);

// Step 3's normal equations: H = J^T W J + diag(ridge), g = J^T W b, where A_l = P R B_l and b_l is
// the landmark mapped back to model units minus P R m_l, with the camera of `fit` and the landmark
// vertices fit.landmark_vertices (model_points: their current positions, for the perspective depth).
void coefficient_system(const Eigen::Ref<const RowMatrixXd>& points, const RowMatrixXd& model_points,
                        const LocalModel& local, const FaceFit& fit, const Eigen::VectorXd& weight,
                        const Eigen::VectorXd& ridge, double focal, Eigen::MatrixXd& H, Eigen::VectorXd& g);

// Step 3's solve: the coefficients' box-constrained least squares with the unbounded identity block
// (the first k) eliminated: c(e) = Hcc^-1 (gc - Hce e), leaving a small QP in the bounded expression
// weights alone (the Schur complement), solved exactly by box_quadratic from start's tail.
Eigen::VectorXd solve_coefficients(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, Eigen::Index k,
                                   const Eigen::VectorXd& start);

// The reprojection RMS in pixels.
double reprojection_rms(const Eigen::Ref<const RowMatrixXd>& points, const RowMatrixXd& projected);

}  // namespace facetensor::fit_face_steps
