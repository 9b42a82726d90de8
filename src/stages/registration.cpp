#include "stages/registration.hpp"

#include <fmt/format.h>

#include <ceres/ceres.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

namespace lodestar {

// ---------------------------------------------------------------------------------------------------------------
// Nearest-neighbour grid of one keyframe

SurfaceIndex::SurfaceIndex(std::vector<SurfacePoint> points_world, double cell_size_m)
    : cell_size_(cell_size_m > 0.0 ? cell_size_m : 1.0) {
    if (points_world.empty()) {
        cell_begin_.assign(1, 0);
        return;
    }
    double x_lo = points_world.front().mean.x(), x_hi = x_lo;
    double y_lo = points_world.front().mean.y(), y_hi = y_lo;
    for (const SurfacePoint& p : points_world) {
        x_lo = std::min(x_lo, p.mean.x());
        x_hi = std::max(x_hi, p.mean.x());
        y_lo = std::min(y_lo, p.mean.y());
        y_hi = std::max(y_hi, p.mean.y());
    }
    // Bounded grid memory whatever the spread of the points: coarser cells give the same answers, only slower.
    constexpr double kMaxCells = 1 << 22;
    while ((std::floor(x_hi / cell_size_) - std::floor(x_lo / cell_size_) + 1.0) *
               (std::floor(y_hi / cell_size_) - std::floor(y_lo / cell_size_) + 1.0) > kMaxCells)
        cell_size_ *= 2.0;
    min_x_ = static_cast<std::int32_t>(std::floor(x_lo / cell_size_));
    min_y_ = static_cast<std::int32_t>(std::floor(y_lo / cell_size_));
    columns_ = static_cast<std::int32_t>(std::floor(x_hi / cell_size_)) - min_x_ + 1;
    rows_ = static_cast<std::int32_t>(std::floor(y_hi / cell_size_)) - min_y_ + 1;
    auto cell_of = [&](const SurfacePoint& p) {
        const auto ix = static_cast<std::int32_t>(std::floor(p.mean.x() / cell_size_)) - min_x_;
        const auto iy = static_cast<std::int32_t>(std::floor(p.mean.y() / cell_size_)) - min_y_;
        return static_cast<std::size_t>(ix) * static_cast<std::size_t>(rows_) + static_cast<std::size_t>(iy);
    };
    // Counting sort by cell (stable: points of one cell keep their input order).
    const std::size_t cells = static_cast<std::size_t>(columns_) * static_cast<std::size_t>(rows_);
    cell_begin_.assign(cells + 1, 0);
    std::vector<std::uint32_t> cell_index(points_world.size());
    for (std::size_t i = 0; i < points_world.size(); ++i) {
        cell_index[i] = static_cast<std::uint32_t>(cell_of(points_world[i]));
        ++cell_begin_[cell_index[i] + 1];
    }
    for (std::size_t c = 0; c < cells; ++c) cell_begin_[c + 1] += cell_begin_[c];
    std::vector<std::uint32_t> fill(cell_begin_.begin(), cell_begin_.end() - 1);
    points_.resize(points_world.size());
    packed_.resize(points_world.size());
    for (std::size_t i = 0; i < points_world.size(); ++i) {
        const std::uint32_t slot = fill[cell_index[i]]++;
        points_[slot] = std::move(points_world[i]);
        const SurfacePoint& q = points_[slot];
        packed_[slot] = {q.mean.x(), q.mean.y(), q.normal.x(), q.normal.y()};
    }
}

int SurfaceIndex::nearest(const Eigen::Vector2d& p, const Eigen::Vector2d& normal, double radius_m,
                          double min_normal_cos) const {
    if (points_.empty()) return -1;
    // Cell ranges clamped to the grid (in double first, so that far-away queries cannot overflow).
    const auto clamp_cell = [](double v, std::int32_t lo, std::int32_t count) {
        return static_cast<std::int32_t>(std::clamp(v - lo, -1.0, static_cast<double>(count)));
    };
    const std::int32_t x0 = clamp_cell(std::floor((p.x() - radius_m) / cell_size_), min_x_, columns_);
    const std::int32_t x1 = clamp_cell(std::floor((p.x() + radius_m) / cell_size_), min_x_, columns_);
    const std::int32_t y0 = clamp_cell(std::floor((p.y() - radius_m) / cell_size_), min_y_, rows_);
    const std::int32_t y1 = clamp_cell(std::floor((p.y() + radius_m) / cell_size_), min_y_, rows_);
    if (x1 < 0 || y1 < 0 || x0 >= columns_ || y0 >= rows_) return -1;
    const std::int32_t row_first = std::max(y0, 0), row_last = std::min(y1, rows_ - 1);
    const double px = p.x(), py = p.y(), nx = normal.x(), ny = normal.y();
    int best = -1;
    double best_d2 = radius_m * radius_m;
    for (std::int32_t ix = std::max(x0, 0); ix <= std::min(x1, columns_ - 1); ++ix) {
        // The cells of one column are one contiguous range of points.
        const std::size_t column = static_cast<std::size_t>(ix) * static_cast<std::size_t>(rows_);
        const std::uint32_t first = cell_begin_[column + static_cast<std::size_t>(row_first)];
        const std::uint32_t last = cell_begin_[column + static_cast<std::size_t>(row_last) + 1];
        for (std::uint32_t i = first; i < last; ++i) {
            const Packed& q = packed_[i];
            const double dx = q.x - px, dy = q.y - py;
            const double d2 = dx * dx + dy * dy;
            if (d2 < best_d2 && q.normal_x * nx + q.normal_y * ny >= min_normal_cos) {
                best_d2 = d2;
                best = static_cast<int>(i);
            }
        }
    }
    return best;
}

void Submap::add(std::vector<SurfacePoint> points_world, const Pose2& T_world_keyframe) {
    keyframes_.emplace_back(std::move(points_world), cell_size_);
    poses_.push_back(T_world_keyframe);
    while (static_cast<int>(keyframes_.size()) > std::max(max_keyframes_, 1)) {
        keyframes_.pop_front();
        poses_.pop_front();
    }
}

void Submap::replace_oldest(std::vector<SurfacePoint> points_world) {
    if (!keyframes_.empty()) keyframes_.front() = SurfaceIndex(std::move(points_world), cell_size_);
}

namespace {

// ---------------------------------------------------------------------------------------------------------------
// Association and weights

struct Match {
    const SurfacePoint* source = nullptr;  ///< body frame
    const SurfacePoint* target = nullptr;  ///< world frame
    double weight = 1.0;                   ///< alpha of Eq. 6
};

/// CFEAR similarity of two positive quantities: 2 min / (a + b), in [0, 1].
double similarity(double a, double b) { return (a + b) > 0.0 ? 2.0 * std::min(a, b) / (a + b) : 0.0; }

/// Eq. 6: the CFEAR combined weight Sim(point counts) + max(n_s . n_t, 0) + Sim(planarity), in [0, 3].
double similarity_weight(const SurfacePoint& source, const Eigen::Vector2d& source_normal_world,
                         const SurfacePoint& target) {
    return similarity(source.point_count, target.point_count) +
           std::max(source_normal_world.dot(target.normal), 0.0) + similarity(source.planarity, target.planarity);
}

/// Source points per chunk of the parallel association, residuals per chunk of the parallel evaluation: a few
/// chunks per frame (thousands of surface points), each long enough to outweigh its scheduling.
constexpr std::size_t kAssociationGrain = 512;
constexpr std::size_t kEvaluationGrain = 1024;

std::vector<Match> associate(const std::vector<SurfacePoint>& source_body, const Submap& submap,
                             const Pose2& T_world_body, double radius_m, const RegistrationConfig& config,
                             const ParallelFor& parallel) {
    const double min_cos = std::cos(deg_to_rad(config.max_normal_angle_deg));
    const Eigen::Matrix2d R = T_world_body.rotation();
    const std::size_t n = source_body.size(), keyframes = submap.size();
    // Every source point's nearest compatible point in every keyframe, each written in its own slot (so the
    // chunks may run in any order or at once), then the matches in keyframe-major, source order.
    std::vector<int> nearest(n * keyframes, -1);
    std::vector<double> weight(n * keyframes, 1.0);
    parallel(n, kAssociationGrain, [&](std::size_t begin, std::size_t end) {
        // The chunk's points in the world frame once, then keyframe by keyframe (one grid in cache at a time).
        std::vector<Eigen::Vector2d> p_world(end - begin), n_world(end - begin);
        for (std::size_t i = begin; i < end; ++i) {
            p_world[i - begin] = T_world_body * source_body[i].mean;
            n_world[i - begin] = R * source_body[i].normal;
        }
        for (std::size_t k = 0; k < keyframes; ++k) {
            const SurfaceIndex& keyframe = submap.keyframe(k);
            for (std::size_t i = begin; i < end; ++i) {
                const Eigen::Vector2d& normal = n_world[i - begin];
                const int j = keyframe.nearest(p_world[i - begin], normal, radius_m, min_cos);
                nearest[k * n + i] = j;
                if (j >= 0 && config.similarity_weight)
                    weight[k * n + i] =
                        similarity_weight(source_body[i], normal, keyframe.points()[static_cast<std::size_t>(j)]);
            }
        }
    });
    std::vector<Match> matches;
    matches.reserve(n * keyframes);
    for (std::size_t k = 0; k < keyframes; ++k) {
        const std::vector<SurfacePoint>& targets = submap.keyframe(k).points();
        for (std::size_t i = 0; i < n; ++i) {
            const int j = nearest[k * n + i];
            if (j >= 0) matches.push_back({&source_body[i], &targets[static_cast<std::size_t>(j)], weight[k * n + i]});
        }
    }
    return matches;
}

// ---------------------------------------------------------------------------------------------------------------
// Residuals (pose = (x, y, theta) of T_world_body)
//
// Every residual is e = A (R(theta) p_s + t - mu_t) with a constant A of one or two rows:
//   point-to-line          A = n_t^T                     n_t . (T p_s - mu_t), the distance to the tangent line
//   point-to-point (Eq. 4) A = I
//   point-to-distribution  A = W = sigma_min C^(-1/2)    the Mahalanobis distance in metres along the normal
// so the Jacobian is analytic: de/d(x, y) = A, de/dtheta = A R' p_s with R' p_s = (-s px - c py, c px - s py).

Eigen::Matrix2d distribution_whitening(const Eigen::Matrix2d& covariance, double regularisation_m2) {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig;
    eig.computeDirect(covariance + regularisation_m2 * Eigen::Matrix2d::Identity());
    const Eigen::Vector2d lambda = eig.eigenvalues().cwiseMax(regularisation_m2);
    const Eigen::Vector2d scale = (lambda(0) / lambda.array()).sqrt().matrix();
    return eig.eigenvectors() * scale.asDiagonal() * eig.eigenvectors().transpose();
}

/// One residual of a round, ready to evaluate.
struct Term {
    double source_x, source_y;  ///< body frame
    double target_x, target_y;  ///< world frame
    double a00, a01, a10, a11;  ///< A (second row unused when rows == 1)
    double weight;              ///< alpha of Eq. 6
};

struct Terms {
    int rows = 1;
    std::vector<Term> terms;
};

Terms make_terms(const std::vector<Match>& matches, const RegistrationConfig& config) {
    Terms out;
    out.rows = config.cost == CostType::PointToLine ? 1 : 2;
    out.terms.reserve(matches.size());
    const double regularisation = 0.25 * config.loss_scale_m * config.loss_scale_m;
    for (const Match& m : matches) {
        Term t{m.source->mean.x(), m.source->mean.y(), m.target->mean.x(), m.target->mean.y(),
               1.0, 0.0, 0.0, 1.0, m.weight};
        if (config.cost == CostType::PointToLine) {
            t.a00 = m.target->normal.x();
            t.a01 = m.target->normal.y();
            t.a10 = t.a11 = 0.0;
        } else if (config.cost == CostType::PointToDistribution) {
            const Eigen::Matrix2d W = distribution_whitening(m.target->covariance, regularisation);
            t.a00 = W(0, 0);
            t.a01 = W(0, 1);
            t.a10 = W(1, 0);
            t.a11 = W(1, 1);
        }
        out.terms.push_back(t);
    }
    return out;
}

/// Robust loss rho of Eq. 5 on the squared residual s (Ceres convention: rho(s) ~ s near 0), scale a in metres:
/// Cauchy b log(1 + s / b), Huber s or 2 sqrt(b s) - b, none s; b = a^2. Returns rho and sets rho'.
struct Loss {
    LossType type;
    double b;
    double operator()(double s, double& derivative) const {
        switch (type) {
            case LossType::Cauchy: {
                const double sum = 1.0 + s / b;
                derivative = 1.0 / sum;
                return b * std::log(sum);
            }
            case LossType::Huber: {
                if (s <= b) {
                    derivative = 1.0;
                    return s;
                }
                const double root = std::sqrt(s);
                derivative = std::sqrt(b) / root;
                return 2.0 * std::sqrt(b) * root - b;
            }
            case LossType::None: break;
        }
        derivative = 1.0;
        return s;
    }
    /// rho'(s) alone (no logarithm).
    double derivative(double s) const {
        switch (type) {
            case LossType::Cauchy: return 1.0 / (1.0 + s / b);
            case LossType::Huber: return s <= b ? 1.0 : std::sqrt(b / s);
            case LossType::None: break;
        }
        return 1.0;
    }
};

/// Residual norm of a match at a pose, metres (the quantity the loss sees).
double residual_norm(const Term& t, int rows, double c, double s, const double* pose) {
    const double dx = c * t.source_x - s * t.source_y + pose[0] - t.target_x;
    const double dy = s * t.source_x + c * t.source_y + pose[1] - t.target_y;
    const double e0 = t.a00 * dx + t.a01 * dy;
    const double e1 = rows > 1 ? t.a10 * dx + t.a11 * dy : 0.0;
    return std::hypot(e0, e1);
}

// ---------------------------------------------------------------------------------------------------------------
// One round: Levenberg-Marquardt over the pose with the round's matches (3 parameters, analytic Jacobians)

struct RoundResult {
    double cost = 0.0;
    int iterations = 0;
    bool usable = false;
};

/// Robust cost 0.5 sum alpha rho(|e|^2) at `pose` (when `with_cost`, else 0) and the iteratively reweighted
/// normal equations H = sum w J^T J, g = sum w J^T e with w = alpha rho'(|e|^2) (g is the cost's gradient).
template <bool with_cost>
double evaluate_round(const Terms& terms, const Loss& loss, const double* pose, Eigen::Matrix3d& H,
                      Eigen::Vector3d& g) {
    const double c = std::cos(pose[2]), s = std::sin(pose[2]);
    double cost = 0.0;
    double h00 = 0, h01 = 0, h02 = 0, h11 = 0, h12 = 0, h22 = 0, g0 = 0, g1 = 0, g2 = 0;
    const bool two_rows = terms.rows > 1;
    for (const Term& t : terms.terms) {
        const double rx = c * t.source_x - s * t.source_y, ry = s * t.source_x + c * t.source_y;
        const double dx = rx + pose[0] - t.target_x, dy = ry + pose[1] - t.target_y;
        // J rows: (a00, a01, j02) and (a10, a11, j12), with d(R p_s)/dtheta = (-ry, rx).
        const double e0 = t.a00 * dx + t.a01 * dy;
        const double j02 = -t.a00 * ry + t.a01 * rx;
        double sq = e0 * e0;
        double e1 = 0.0, j12 = 0.0;
        if (two_rows) {
            e1 = t.a10 * dx + t.a11 * dy;
            j12 = -t.a10 * ry + t.a11 * rx;
            sq += e1 * e1;
        }
        double derivative = 1.0;
        if constexpr (with_cost) {
            cost += t.weight * loss(sq, derivative);
        } else {
            derivative = loss.derivative(sq);
        }
        const double w = t.weight * derivative;
        h00 += w * t.a00 * t.a00;
        h01 += w * t.a00 * t.a01;
        h02 += w * t.a00 * j02;
        h11 += w * t.a01 * t.a01;
        h12 += w * t.a01 * j02;
        h22 += w * j02 * j02;
        g0 += w * t.a00 * e0;
        g1 += w * t.a01 * e0;
        g2 += w * j02 * e0;
        if (two_rows) {
            h00 += w * t.a10 * t.a10;
            h01 += w * t.a10 * t.a11;
            h02 += w * t.a10 * j12;
            h11 += w * t.a11 * t.a11;
            h12 += w * t.a11 * j12;
            h22 += w * j12 * j12;
            g0 += w * t.a10 * e1;
            g1 += w * t.a11 * e1;
            g2 += w * j12 * e1;
        }
    }
    H << h00, h01, h02, h01, h11, h12, h02, h12, h22;
    g << g0, g1, g2;
    return 0.5 * cost;
}

/// Iteratively reweighted Gauss-Newton with Levenberg-Marquardt damping, at most max_solver_iterations
/// iterations; its fixed point is the minimum of Eq. 5. A step larger than the "small" bound (0.5 m, 0.5 deg)
/// is accepted only if it lowers the robust cost (else the damping grows); small steps are the reweighting
/// iteration of a concave loss and lower the cost by construction, so the logarithms of the cost are only
/// computed for large steps. Stops when the step is below 0.1 mm and 1e-6 rad or the gradient vanishes.
RoundResult solve_round(const std::vector<Match>& matches, const RegistrationConfig& config, double* pose) {
    const Terms terms = make_terms(matches, config);
    const Loss loss{config.loss, config.loss_scale_m * config.loss_scale_m};
    RoundResult result;
    Eigen::Matrix3d H;
    Eigen::Vector3d g;
    evaluate_round<false>(terms, loss, pose, H, g);
    double mu = 1e-6;  // damping relative to the diagonal of H
    double cost = -1.0;  // robust cost at `pose`, computed when needed
    const int max_iterations = std::max(config.max_solver_iterations, 1);
    for (int iteration = 0; iteration < max_iterations; ++iteration) {
        ++result.iterations;
        if (!g.allFinite() || !H.allFinite()) return result;
        if (g.cwiseAbs().maxCoeff() <= 1e-10) break;
        Eigen::Matrix3d damped = H;
        damped.diagonal() += mu * H.diagonal().cwiseMax(1e-12);
        const Eigen::Vector3d step = -damped.ldlt().solve(g);
        if (!step.allFinite()) return result;
        const double candidate[3] = {pose[0] + step(0), pose[1] + step(1), pose[2] + step(2)};
        const bool large = std::hypot(step(0), step(1)) > 0.5 || std::abs(step(2)) > deg_to_rad(0.5);
        Eigen::Matrix3d H_new;
        Eigen::Vector3d g_new;
        if (large) {
            if (cost < 0.0) cost = evaluate_round<true>(terms, loss, pose, H_new, g_new);
            const double cost_new = evaluate_round<true>(terms, loss, candidate, H_new, g_new);
            if (!(std::isfinite(cost_new) && cost_new <= cost)) {
                mu = std::max(mu, 1e-4) * 10.0;
                if (mu > 1e12) break;
                continue;
            }
            cost = cost_new;
        } else {
            evaluate_round<false>(terms, loss, candidate, H_new, g_new);
            cost = -1.0;
        }
        std::copy(candidate, candidate + 3, pose);
        H = H_new;
        g = g_new;
        mu = std::max(mu / 10.0, 1e-6);
        if (std::hypot(step(0), step(1)) < 1e-4 && std::abs(step(2)) < 1e-6) break;
    }
    result.cost = evaluate_round<true>(terms, loss, pose, H, g);
    result.usable = std::isfinite(result.cost);
    return result;
}


// ---------------------------------------------------------------------------------------------------------------
// One round with Ceres Solver: the same residuals (Eq. 4 / point-to-line / point-to-distribution), the same
// robust loss (Eq. 5) and weights (Eq. 6), Levenberg-Marquardt over the double[3] (x, y, theta).
//
// All matches of a round are one residual block, so Ceres makes one virtual call per evaluation instead of one
// per match (with one residual block, cost function and loss object per match, the bookkeeping cost ~4x the
// arithmetic). A loss function of Ceres would then act on the whole block, so the robust loss is folded into
// each match's residual instead: r_i = phi(s_i) e_i with s_i = |e_i|^2 and phi(s) = sqrt(alpha_i rho(s) / s),
// hence |r_i|^2 = alpha_i rho(|e_i|^2) and Ceres minimises exactly 0.5 sum alpha rho(|e|^2) of Eqs. 5-6, with
// the exact Jacobian dr/dx = (phi I + 2 phi'(s) e e^T) de/dx.

/// q(s) = rho(s) / s and its derivative q'(s), well defined at s = 0 (q(0) = rho'(0) = 1).
void loss_ratio(const Loss& loss, double s, double& q, double& dq) {
    switch (loss.type) {
        case LossType::Cauchy: {
            const double u = s / loss.b;
            if (u < 1e-6) {  // log1p(u) / u = 1 - u/2 + u^2/3 - ...
                q = 1.0 - 0.5 * u + u * u / 3.0;
                dq = (-0.5 + 2.0 * u / 3.0) / loss.b;
            } else {
                const double l = std::log1p(u);
                q = l / u;
                dq = (u / (1.0 + u) - l) / (u * u) / loss.b;
            }
            return;
        }
        case LossType::Huber: {
            if (s <= loss.b) break;
            const double root_b = std::sqrt(loss.b), root_s = std::sqrt(s);
            q = 2.0 * root_b / root_s - loss.b / s;
            dq = -root_b / (s * root_s) + loss.b / (s * s);
            return;
        }
        case LossType::None: break;
    }
    q = 1.0;
    dq = 0.0;
}

/// The robustified residuals of all matches of a round: ROWS = 1 (point-to-line) or 2 per match.
class RoundResiduals final : public ceres::CostFunction {
public:
    RoundResiduals(const Terms& terms, const Loss& loss, const ParallelFor& parallel)
        : terms_(terms), loss_(loss), parallel_(parallel) {
        set_num_residuals(static_cast<int>(terms.terms.size()) * terms.rows);
        mutable_parameter_block_sizes()->push_back(3);
    }
    bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
        const double* pose = parameters[0];
        const double c = std::cos(pose[2]), s = std::sin(pose[2]);
        double* jacobian = jacobians ? jacobians[0] : nullptr;  // row-major (rows * matches) x 3
        // Each match writes only its own rows of the residuals and of the Jacobian: chunks are independent.
        parallel_(terms_.terms.size(), kEvaluationGrain, [&](std::size_t begin, std::size_t end) {
            evaluate(begin, end, pose, c, s, residuals, jacobian);
        });
        return true;
    }

private:
    void evaluate(std::size_t begin, std::size_t end, const double* pose, double c, double s, double* residuals,
                  double* jacobian) const {
        const bool two_rows = terms_.rows > 1;
        for (std::size_t i = begin; i < end; ++i) {
            const Term& t = terms_.terms[i];
            const double rx = c * t.source_x - s * t.source_y, ry = s * t.source_x + c * t.source_y;
            const double dx = rx + pose[0] - t.target_x, dy = ry + pose[1] - t.target_y;
            const double e0 = t.a00 * dx + t.a01 * dy;
            const double e1 = two_rows ? t.a10 * dx + t.a11 * dy : 0.0;
            const double sq = e0 * e0 + e1 * e1;
            double q = 1.0, dq = 0.0;
            loss_ratio(loss_, sq, q, dq);
            const double phi = std::sqrt(t.weight * q);
            double* r = residuals + i * terms_.rows;
            r[0] = phi * e0;
            if (two_rows) r[1] = phi * e1;
            if (!jacobian) continue;
            // phi'(s) = alpha q'(s) / (2 phi); 2 phi' = alpha q' / phi (phi > 0 unless alpha = 0).
            const double two_dphi = phi > 0.0 ? t.weight * dq / phi : 0.0;
            const double j00 = t.a00, j01 = t.a01, j02 = -t.a00 * ry + t.a01 * rx;
            double* J = jacobian + i * terms_.rows * 3;
            if (!two_rows) {
                const double f = phi + two_dphi * e0 * e0;
                J[0] = f * j00;
                J[1] = f * j01;
                J[2] = f * j02;
            } else {
                const double j10 = t.a10, j11 = t.a11, j12 = -t.a10 * ry + t.a11 * rx;
                // M = phi I + 2 phi' e e^T applied to the 2 x 3 Jacobian of e.
                const double m00 = phi + two_dphi * e0 * e0, m01 = two_dphi * e0 * e1, m11 = phi + two_dphi * e1 * e1;
                J[0] = m00 * j00 + m01 * j10;
                J[1] = m00 * j01 + m01 * j11;
                J[2] = m00 * j02 + m01 * j12;
                J[3] = m01 * j00 + m11 * j10;
                J[4] = m01 * j01 + m11 * j11;
                J[5] = m01 * j02 + m11 * j12;
            }
        }
    }

    const Terms& terms_;
    Loss loss_;
    const ParallelFor& parallel_;
};

RoundResult solve_round_ceres(const std::vector<Match>& matches, const RegistrationConfig& config, double* pose,
                              const ParallelFor& parallel) {
    const Terms terms = make_terms(matches, config);
    const Loss loss{config.loss, config.loss_scale_m * config.loss_scale_m};
    ceres::Problem::Options problem_options;
    problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem problem(problem_options);
    RoundResiduals residuals(terms, loss, parallel);
    problem.AddResidualBlock(&residuals, nullptr, pose);
    ceres::Solver::Options options;
    // Three parameters: the normal equations (a 3 x 3 Cholesky) are cheaper than a QR of the tall Jacobian, and
    // the columns (metres, radians at ranges of hundreds of metres) need no Jacobi scaling for that size.
    options.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
    options.jacobi_scaling = false;
    options.max_num_iterations = std::max(config.max_solver_iterations, 1);
    options.num_threads = 1;  // no Ceres threads: the residual evaluation is split on the pipeline's (ParallelFor)
    options.logging_type = ceres::SILENT;
    options.minimizer_progress_to_stdout = false;
    ceres::Solver::Summary summary;
    ceres::Solve(options, &problem, &summary);
    RoundResult result;
    result.iterations = static_cast<int>(summary.iterations.size());
    result.cost = summary.final_cost;
    result.usable = summary.termination_type != ceres::FAILURE && std::isfinite(summary.final_cost) &&
                    std::isfinite(pose[0]) && std::isfinite(pose[1]) && std::isfinite(pose[2]);
    return result;
}

// ---------------------------------------------------------------------------------------------------------------
// Conditioning of the solution

/// Point-to-line information over (x, y, L theta), whatever residual was optimised: a straight coast
/// constrains neither the along-coast translation nor, with point-to-point, anything the association can see.
void fill_information(const std::vector<Match>& matches, const Pose2& T_world_body, RegistrationResult& out) {
    const Eigen::Matrix2d R = T_world_body.rotation();
    double sum_range2 = 0.0;
    for (const Match& m : matches) sum_range2 += m.source->mean.squaredNorm();
    const double length = matches.empty() ? 1.0 : std::max(std::sqrt(sum_range2 / matches.size()), 1e-6);
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    for (const Match& m : matches) {
        const Eigen::Vector2d rp = R * m.source->mean;
        const Eigen::Vector2d d_theta(-rp.y(), rp.x());
        const Eigen::Vector3d J(m.target->normal.x(), m.target->normal.y(), m.target->normal.dot(d_theta) / length);
        H += m.weight * J * J.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(H);
    const double lambda_max = eig.eigenvalues()(2);
    out.information = H;
    out.information_length_m = length;
    out.information_ratio = lambda_max > 0.0 ? std::max(eig.eigenvalues()(0), 0.0) / lambda_max : 0.0;
}

double inlier_fraction(const std::vector<Match>& matches, const RegistrationConfig& config, const double* pose) {
    if (matches.empty()) return 0.0;
    const Terms terms = make_terms(matches, config);
    const double c = std::cos(pose[2]), s = std::sin(pose[2]);
    int inliers = 0;
    for (const Term& t : terms.terms) inliers += residual_norm(t, terms.rows, c, s, pose) < config.loss_scale_m ? 1 : 0;
    return static_cast<double>(inliers) / static_cast<double>(matches.size());
}

/// Fraction of the source points with at least one match (matches are grouped by keyframe, in source order).
double matched_fraction(const std::vector<Match>& matches, std::size_t source_count) {
    if (source_count == 0) return 0.0;
    std::vector<const SurfacePoint*> sources;
    sources.reserve(matches.size());
    for (const Match& m : matches) sources.push_back(m.source);
    std::sort(sources.begin(), sources.end());
    const auto distinct = std::unique(sources.begin(), sources.end()) - sources.begin();
    return static_cast<double>(distinct) / static_cast<double>(source_count);
}

/// Association gate of a round: the first round at association_radius + extra, halving down to half the
/// association radius (CFEAR: 2 r then r).
double round_radius(int round, const RegistrationConfig& config, double extra_first_radius_m) {
    const double final_radius = 0.5 * config.association_radius_m;
    const double first = config.association_radius_m + std::max(extra_first_radius_m, 0.0);
    return std::max(final_radius, first * std::pow(0.5, round));
}

/// While the gate is wider than the normal first round (an uncertain guess), the loss scale grows with the gate
/// and the residual is point-to-line whatever the configured one: point-to-point ICP converges only linearly
/// from far away, point-to-line captures large offsets in a few rounds. The configured residual then refines.
RegistrationConfig config_of_round(const RegistrationConfig& config, double radius_m) {
    RegistrationConfig c = config;
    if (radius_m > config.association_radius_m) {
        c.loss_scale_m = config.loss_scale_m * radius_m / config.association_radius_m;
        c.cost = CostType::PointToLine;
    }
    return c;
}

Pose2 to_pose(const double* x) { return {x[0], x[1], wrap_angle(x[2])}; }

/// Pose step between rounds below which the registration has converged.
bool step_converged(const Pose2& a, const Pose2& b, const RegistrationConfig& config) {
    // 0.3 % of the gate and 0.3 mrad: ICP steps shrink about twice per round, so the error left is about one
    // step; tighter tolerances cost a round per frame and did not change the APE (0.69 m either way on the
    // 60-frame steep turn).
    const double translation_tolerance = 3e-3 * config.association_radius_m;
    const double rotation_tolerance = 3e-4;
    return std::hypot(a.x - b.x, a.y - b.y) < translation_tolerance &&
           std::abs(wrap_angle(a.yaw - b.yaw)) < rotation_tolerance;
}

/// Pose step at the end that is still "almost converged" (an association flipping between two neighbours).
bool step_settled(const Pose2& a, const Pose2& b, const RegistrationConfig& config) {
    return std::hypot(a.x - b.x, a.y - b.y) < 0.05 * config.association_radius_m &&
           std::abs(wrap_angle(a.yaw - b.yaw)) < deg_to_rad(0.2);
}

RegistrationResult failed(const Pose2& guess, std::string why, RegistrationResult partial = {}) {
    partial.T_world_body = guess;
    partial.success = false;
    partial.failure = std::move(why);
    return partial;
}

}  // namespace

RegistrationResult register_scan(const std::vector<SurfacePoint>& source_body, const Submap& submap,
                                 const Pose2& T_world_body_guess, const RegistrationConfig& config,
                                 double extra_first_radius_m, bool refine, const ParallelFor& parallel) {
    if (submap.empty()) return failed(T_world_body_guess, "empty submap");
    if (static_cast<int>(source_body.size()) < config.min_correspondences)
        return failed(T_world_body_guess, fmt::format("only {} surface points", source_body.size()));

    RegistrationResult result;
    double pose[3] = {T_world_body_guess.x, T_world_body_guess.y, T_world_body_guess.yaw};
    std::vector<Match> matches;
    bool converged = false;
    Pose2 previous = T_world_body_guess;
    const int max_rounds = std::max(config.max_rounds, 1);
    for (int round = 0; round < max_rounds && !converged; ++round) {
        const double radius = round_radius(round, config, refine ? 0.0 : extra_first_radius_m);
        const RegistrationConfig round_config = config_of_round(config, radius);
        matches = associate(source_body, submap, to_pose(pose), radius, config, parallel);
        result.rounds = round + 1;
        result.correspondences = static_cast<int>(matches.size());
        if (result.correspondences < config.min_correspondences)
            return failed(T_world_body_guess,
                          fmt::format("{} correspondences in round {}", result.correspondences, round + 1), result);
        const RoundResult solved = round_config.solver == SolverType::Ceres
                                       ? solve_round_ceres(matches, round_config, pose, parallel)
                                       : solve_round(matches, round_config, pose);
        result.final_cost = solved.cost;
        result.solver_iterations += solved.iterations;
        if (!solved.usable) return failed(T_world_body_guess, "solver failed", result);
        const Pose2 current = to_pose(pose);
        const bool gate_final = radius <= 0.5 * config.association_radius_m;
        converged = gate_final && (refine || round + 1 >= config.min_rounds) && step_converged(previous, current, config);
        if (round + 1 == max_rounds && !converged && !step_settled(previous, current, config))
            return failed(T_world_body_guess, fmt::format("no convergence in {} rounds", max_rounds), result);
        previous = current;
    }

    result.T_world_body = to_pose(pose);
    // The final association at the solution decides consistency and conditioning.
    matches = associate(source_body, submap, result.T_world_body, 0.5 * config.association_radius_m, config,
                        parallel);
    result.correspondences = static_cast<int>(matches.size());
    if (result.correspondences < config.min_correspondences)
        return failed(T_world_body_guess, fmt::format("{} correspondences at the solution", matches.size()), result);
    result.matched_fraction = matched_fraction(matches, source_body.size());
    if (result.matched_fraction < config.min_matched_fraction)
        return failed(T_world_body_guess, fmt::format("only {:.0f}% of the surface points matched",
                                                      100.0 * result.matched_fraction), result);
    result.inlier_fraction = inlier_fraction(matches, config, pose);
    if (result.inlier_fraction < config.min_inlier_fraction)
        return failed(T_world_body_guess, fmt::format("inlier fraction {:.2f}", result.inlier_fraction), result);
    const Pose2 correction = T_world_body_guess.inverse() * result.T_world_body;
    // The solver may legitimately walk beyond the first gate across rounds, but not arbitrarily far.
    const double max_correction = 2.0 * (config.association_radius_m + std::max(extra_first_radius_m, 0.0));
    if (correction.distance() > max_correction)
        return failed(T_world_body_guess,
                      fmt::format("implausible correction {:.1f} m from the guess", correction.distance()), result);
    fill_information(matches, result.T_world_body, result);
    if (result.information_ratio < config.min_information_ratio) {
        result.degenerate = true;
        result.failure = fmt::format("degenerate geometry (information ratio {:.2g})", result.information_ratio);
        return result;
    }
    result.success = true;
    return result;
}

Pose2 constrained_solution(const Pose2& guess, const RegistrationResult& result, double min_ratio) {
    // Work in the scaled coordinates (x, y, L theta) of the information matrix.
    const double L = result.information_length_m;
    const Eigen::Vector3d delta(result.T_world_body.x - guess.x, result.T_world_body.y - guess.y,
                                L * wrap_angle(result.T_world_body.yaw - guess.yaw));
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(result.information);
    const double lambda_max = eig.eigenvalues()(2);
    Eigen::Vector3d kept = Eigen::Vector3d::Zero();
    for (int i = 0; i < 3; ++i) {
        if (lambda_max > 0.0 && eig.eigenvalues()(i) >= min_ratio * lambda_max) {
            const Eigen::Vector3d v = eig.eigenvectors().col(i);
            kept += v * v.dot(delta);
        }
    }
    return {guess.x + kept.x(), guess.y + kept.y(), wrap_angle(guess.yaw + kept.z() / L)};
}

std::string describe(const RegistrationConfig& c) {
    return fmt::format(
        "residual {}, loss {} (scale {:.2f} m), weight {}, association {:.2f} m then {:.2f} m, normals within "
        "{:.0f} deg, rounds {}..{}, LM <= {} iterations, submap {} keyframes ({:.1f} m / {:.1f} deg), degenerate "
        "below information ratio {:.3g}",
        to_string(c.cost), to_string(c.loss), c.loss_scale_m,
        c.similarity_weight ? "alpha = Sim(count) + max(n.n, 0) + Sim(planarity) (Eq. 6)" : "1",
        c.association_radius_m, 0.5 * c.association_radius_m, c.max_normal_angle_deg, c.min_rounds, c.max_rounds,
        c.max_solver_iterations, c.submap_keyframes, c.keyframe_distance_m, c.keyframe_rotation_deg,
        c.min_information_ratio);
}

}  // namespace lodestar
