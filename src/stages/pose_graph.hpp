#pragma once
// A 2D pose graph of keyframes solved with Ceres (docs/loop-closure.md).
//
// Nodes are keyframe poses T_world_node (x, y, yaw). An edge i -> j measures T_i_j with a covariance Sigma; its
// residual is r = L^T [R_i^T (t_j - t_i) - t_ij ; wrap(yaw_j - yaw_i - yaw_ij)], with L L^T = Sigma^-1 (the
// information's Cholesky factor, so |r|^2 is the Mahalanobis distance).
// - Odometry edges join consecutive keyframes, with the registration's covariance (registration_covariance in
//   loop_verification.hpp) widened by a drift model: the variances (odometry_sigma_per_m x the edge length)^2
//   on x and y and (odometry_sigma_deg_per_m x the edge length)^2 on the yaw are added (a registration's
//   covariance reflects its local fit, not the slow bias that makes odometry drift).
// - Loop edges are switchable constraints (Suenderhauf and Protzel, IROS 2012): each has a switch s in [0, 1]
//   that scales its residual, s r, with the prior residual (1 - s) / switch_sigma; a loop that contradicts the
//   rest of the graph costs less switched off than kept. The switched residual also sits under a Cauchy loss
//   (scale loop_loss_scale, in sigmas). After the solve a loop with s < min_switch is reported as rejected;
//   when `reject_and_resolve`, the graph is then solved again without the rejected loops, so a rejected loop
//   leaves no residual pull on the trajectory at all.
// The first node is held fixed (the world frame of the odometry). Incremental: add nodes and edges as the
// voyage goes; `optimise()` solves from the current estimates (the previous solution, new nodes at the
// odometry's composition) whenever asked. Memory is a few hundred bytes per keyframe and per edge.
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "model/config.hpp"
#include "model/pose.hpp"

namespace lodestar {


struct PoseGraphSolveReport {
    bool converged = false;
    int iterations = 0;
    double initial_cost = 0.0, final_cost = 0.0;
    int loops_active = 0, loops_rejected = 0;
    std::string message;
};

class PoseGraph {
public:
    explicit PoseGraph(const PoseGraphConfig& config = {});

    /// Adds a node at its odometry pose; returns its index (0, 1, ...). `id` is the caller's (e.g. frame seq).
    std::size_t add_node(std::uint64_t id, const Pose2& T_world_node);
    /// Odometry edge between nodes i and j (usually j = i + 1) measuring T_i_j. Throws std::invalid_argument
    /// for an unknown node or a covariance that is not symmetric positive definite.
    void add_odometry(std::size_t i, std::size_t j, const Pose2& T_i_j, const Eigen::Matrix3d& covariance);
    /// Loop edge measuring T_i_j; returns its index. Same checks.
    std::size_t add_loop(std::size_t i, std::size_t j, const Pose2& T_i_j, const Eigen::Matrix3d& covariance);

    /// Solves with Ceres from the current estimates; updates the estimates and the loops' switches.
    PoseGraphSolveReport optimise();

    std::size_t nodes() const { return nodes_.size(); }
    std::size_t loops() const { return loops_.size(); }
    Pose2 pose(std::size_t node) const;
    std::uint64_t id(std::size_t node) const { return nodes_.at(node).id; }
    /// Switch of loop k after the last optimise() (1 before).
    double loop_switch(std::size_t k) const { return loops_.at(k).switch_value; }
    /// Whether loop k was rejected by the last optimise().
    bool loop_rejected(std::size_t k) const { return loops_.at(k).rejected; }
    /// Optimised trajectory of the nodes.
    std::vector<Pose2> poses() const;

    /// Pose of a frame between keyframes: T_world_node(optimised) x T_node_frame with T_node_frame from the
    /// odometry (T_world_node(odometry)^-1 x T_world_frame(odometry)).
    Pose2 correct(std::size_t node, const Pose2& T_world_frame_odometry) const;

private:
    struct Node {
        std::uint64_t id = 0;
        Pose2 odometry;
        double state[3] = {0.0, 0.0, 0.0};
    };
    struct Edge {
        std::size_t i = 0, j = 0;
        Pose2 T_i_j;
        Eigen::Matrix3d sqrt_information = Eigen::Matrix3d::Identity();  ///< L^T
        double switch_value = 1.0;
        bool rejected = false;
    };
    Edge make_edge(std::size_t i, std::size_t j, const Pose2& T_i_j, const Eigen::Matrix3d& covariance) const;
    PoseGraphSolveReport solve(bool with_rejected);
    PoseGraphConfig config_;
    std::vector<Node> nodes_;
    std::vector<Edge> odometry_;
    std::vector<Edge> loops_;
};

}  // namespace lodestar
