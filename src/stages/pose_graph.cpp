#include "stages/pose_graph.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

#include <ceres/ceres.h>

namespace lodestar {

namespace {

/// r = L^T [R_i^T (t_j - t_i) - t_ij ; wrap(yaw_j - yaw_i - yaw_ij)] (see the header).
struct EdgeError {
    Pose2 T_i_j;
    Eigen::Matrix3d sqrt_information;

    template <typename T>
    void error(const T* a, const T* b, T* r) const {
        using std::atan2, std::cos, std::sin;
        const T c = cos(a[2]), s = sin(a[2]);
        const T dx = b[0] - a[0], dy = b[1] - a[1];
        const T d_yaw = b[2] - a[2] - T(T_i_j.yaw);
        const T e[3] = {c * dx + s * dy - T(T_i_j.x), -s * dx + c * dy - T(T_i_j.y), atan2(sin(d_yaw), cos(d_yaw))};
        for (int k = 0; k < 3; ++k)
            r[k] = T(sqrt_information(k, 0)) * e[0] + T(sqrt_information(k, 1)) * e[1] +
                   T(sqrt_information(k, 2)) * e[2];
    }
};

struct OdometryResidual : EdgeError {
    template <typename T>
    bool operator()(const T* a, const T* b, T* r) const {
        error(a, b, r);
        return true;
    }
};

/// Switchable loop constraint: s * r (Suenderhauf and Protzel).
struct SwitchableResidual : EdgeError {
    template <typename T>
    bool operator()(const T* a, const T* b, const T* s, T* r) const {
        error(a, b, r);
        for (int k = 0; k < 3; ++k) r[k] *= s[0];
        return true;
    }
};

struct SwitchPrior {
    double inverse_sigma;
    template <typename T>
    bool operator()(const T* s, T* r) const {
        r[0] = T(inverse_sigma) * (T(1.0) - s[0]);
        return true;
    }
};

}  // namespace

PoseGraph::PoseGraph(const PoseGraphConfig& config) : config_(config) {
    if (!(config.odometry_sigma_per_m >= 0.0) || !(config.odometry_sigma_deg_per_m >= 0.0))
        throw std::invalid_argument("pose graph: the drift model's sigmas must be >= 0");
    if (!(config.switch_sigma > 0.0)) throw std::invalid_argument("pose graph: switch_sigma must be > 0");
    if (!(config.loop_loss_scale >= 0.0)) throw std::invalid_argument("pose graph: loop_loss_scale must be >= 0");
    if (!(config.min_switch >= 0.0 && config.min_switch <= 1.0))
        throw std::invalid_argument("pose graph: min_switch must be in [0, 1]");
    if (config.max_iterations < 1) throw std::invalid_argument("pose graph: max_iterations must be >= 1");
}

std::size_t PoseGraph::add_node(std::uint64_t id, const Pose2& T_world_node) {
    Node n;
    n.id = id;
    n.odometry = T_world_node;
    // Start from the previous node's current estimate and the odometry's relative motion, so that a node added
    // after an optimisation joins the corrected trajectory.
    Pose2 start = T_world_node;
    if (!nodes_.empty()) {
        const Node& last = nodes_.back();
        start = pose(nodes_.size() - 1) * (last.odometry.inverse() * T_world_node);
    }
    n.state[0] = start.x;
    n.state[1] = start.y;
    n.state[2] = start.yaw;
    nodes_.push_back(n);
    return nodes_.size() - 1;
}

PoseGraph::Edge PoseGraph::make_edge(std::size_t i, std::size_t j, const Pose2& T_i_j,
                                     const Eigen::Matrix3d& covariance) const {
    if (i >= nodes_.size() || j >= nodes_.size() || i == j)
        throw std::invalid_argument("pose graph: edge " + std::to_string(i) + " -> " + std::to_string(j) +
                                    " names an unknown node (or a node twice)");
    if (!covariance.allFinite() || (covariance - covariance.transpose()).cwiseAbs().maxCoeff() >
                                       1e-9 * std::max(1.0, covariance.cwiseAbs().maxCoeff()))
        throw std::invalid_argument("pose graph: edge covariance is not finite and symmetric");
    const Eigen::LLT<Eigen::Matrix3d> llt_cov(covariance);
    if (llt_cov.info() != Eigen::Success) throw std::invalid_argument("pose graph: edge covariance is not positive definite");
    const Eigen::Matrix3d information = covariance.inverse();
    const Eigen::LLT<Eigen::Matrix3d> llt(0.5 * (information + information.transpose()));
    if (llt.info() != Eigen::Success) throw std::invalid_argument("pose graph: edge information is not positive definite");
    Edge e;
    e.i = i;
    e.j = j;
    e.T_i_j = T_i_j;
    e.sqrt_information = llt.matrixL().transpose();
    return e;
}

void PoseGraph::add_odometry(std::size_t i, std::size_t j, const Pose2& T_i_j, const Eigen::Matrix3d& covariance) {
    Eigen::Matrix3d widened = covariance;
    const double length = T_i_j.distance();
    const double st = config_.odometry_sigma_per_m * length, sr = deg_to_rad(config_.odometry_sigma_deg_per_m) * length;
    widened(0, 0) += st * st;
    widened(1, 1) += st * st;
    widened(2, 2) += sr * sr;
    odometry_.push_back(make_edge(i, j, T_i_j, widened));
}

std::size_t PoseGraph::add_loop(std::size_t i, std::size_t j, const Pose2& T_i_j, const Eigen::Matrix3d& covariance) {
    loops_.push_back(make_edge(i, j, T_i_j, covariance));
    return loops_.size() - 1;
}

Pose2 PoseGraph::pose(std::size_t node) const {
    const Node& n = nodes_.at(node);
    return {n.state[0], n.state[1], wrap_angle(n.state[2])};
}

std::vector<Pose2> PoseGraph::poses() const {
    std::vector<Pose2> out;
    out.reserve(nodes_.size());
    for (std::size_t i = 0; i < nodes_.size(); ++i) out.push_back(pose(i));
    return out;
}

Pose2 PoseGraph::correct(std::size_t node, const Pose2& T_world_frame_odometry) const {
    return pose(node) * (nodes_.at(node).odometry.inverse() * T_world_frame_odometry);
}

PoseGraphSolveReport PoseGraph::solve(bool with_rejected) {
    PoseGraphSolveReport report;
    if (nodes_.size() < 2) {
        report.converged = true;
        report.message = "fewer than two nodes";
        return report;
    }
    ceres::Problem::Options problem_options;
    problem_options.loss_function_ownership = ceres::TAKE_OWNERSHIP;
    ceres::Problem problem(problem_options);
    for (Node& n : nodes_) problem.AddParameterBlock(n.state, 3);
    problem.SetParameterBlockConstant(nodes_.front().state);
    for (const Edge& e : odometry_) {
        auto* cost = new ceres::AutoDiffCostFunction<OdometryResidual, 3, 3, 3>(new OdometryResidual{{e.T_i_j, e.sqrt_information}});
        problem.AddResidualBlock(cost, nullptr, nodes_[e.i].state, nodes_[e.j].state);
    }
    for (Edge& e : loops_) {
        if (e.rejected && !with_rejected) continue;
        e.switch_value = 1.0;
        auto* cost = new ceres::AutoDiffCostFunction<SwitchableResidual, 3, 3, 3, 1>(
            new SwitchableResidual{{e.T_i_j, e.sqrt_information}});
        ceres::LossFunction* loss = config_.loop_loss_scale > 0.0 ? new ceres::CauchyLoss(config_.loop_loss_scale) : nullptr;
        problem.AddResidualBlock(cost, loss, nodes_[e.i].state, nodes_[e.j].state, &e.switch_value);
        problem.SetParameterLowerBound(&e.switch_value, 0, 0.0);
        problem.SetParameterUpperBound(&e.switch_value, 0, 1.0);
        auto* prior = new ceres::AutoDiffCostFunction<SwitchPrior, 1, 1>(new SwitchPrior{1.0 / config_.switch_sigma});
        problem.AddResidualBlock(prior, nullptr, &e.switch_value);
    }
    ceres::Solver::Options options;
    options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    options.max_num_iterations = config_.max_iterations;
    options.num_threads = 1;  // results must not depend on the thread count
    options.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(options, &problem, &summary);
    report.converged = summary.termination_type == ceres::CONVERGENCE;
    report.iterations = static_cast<int>(summary.iterations.size());
    report.initial_cost = summary.initial_cost;
    report.final_cost = summary.final_cost;
    report.message = summary.message;
    return report;
}

PoseGraphSolveReport PoseGraph::optimise() {
    std::vector<std::array<double, 3>> start(nodes_.size());
    for (std::size_t i = 0; i < nodes_.size(); ++i) std::copy(nodes_[i].state, nodes_[i].state + 3, start[i].begin());
    for (Edge& e : loops_) e.rejected = false;
    PoseGraphSolveReport report = solve(true);
    int rejected = 0;
    for (Edge& e : loops_)
        if (e.switch_value < config_.min_switch) {
            e.rejected = true;
            ++rejected;
        }
    if (rejected > 0 && config_.reject_and_resolve) {
        for (std::size_t i = 0; i < nodes_.size(); ++i) std::copy(start[i].begin(), start[i].end(), nodes_[i].state);
        const double switched_cost = report.final_cost;
        report = solve(false);
        for (Edge& e : loops_)
            if (e.rejected) e.switch_value = 0.0;
        report.message += " (re-solved without the rejected loops; with them the cost was " +
                          std::to_string(switched_cost) + ")";
    }
    report.loops_rejected = rejected;
    report.loops_active = static_cast<int>(loops_.size()) - rejected;
    return report;
}

}  // namespace lodestar
