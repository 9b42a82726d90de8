#include "io/outputs/plot.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "io/outputs/atomic_file.hpp"
#include "io/frame_source.hpp"

namespace lodestar::io {
namespace {

namespace fs = std::filesystem;

// Colours (BGR), after matplotlib's defaults.
const cv::Scalar kWhite(255, 255, 255);
const cv::Scalar kBlack(0, 0, 0);
const cv::Scalar kText(40, 40, 40);
const cv::Scalar kGrid(232, 232, 232);
const cv::Scalar kFrame(150, 150, 150);
const cv::Scalar kGroundTruth(70, 70, 70);
const cv::Scalar kEstimate(180, 119, 31);  // tab:blue
const cv::Scalar kStart(44, 160, 44);      // tab:green
const cv::Scalar kEnd(40, 39, 214);        // tab:red
const cv::Scalar kRotation(14, 127, 255);  // tab:orange
const cv::Scalar kOptimised(44, 160, 44);  // tab:green
const cv::Scalar kLoop(194, 119, 227);     // tab:pink
const cv::Scalar kUnknown(190, 190, 190);
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr double kSmall = 0.5;
constexpr double kNormal = 0.6;
constexpr int kShift = 4;  // sub-pixel bits of cv::line / cv::circle coordinates
constexpr double kSub = 1 << kShift;

cv::Point sub_pixel(const cv::Point2d& p) {
    return {cvRound(p.x * kSub), cvRound(p.y * kSub)};
}

void line(cv::Mat& img, const cv::Point2d& a, const cv::Point2d& b, const cv::Scalar& colour, int thickness) {
    cv::line(img, sub_pixel(a), sub_pixel(b), colour, thickness, cv::LINE_AA, kShift);
}

cv::Size text_size(const std::string& text, double scale, int thickness = 1) {
    int baseline = 0;
    return cv::getTextSize(text, kFont, scale, thickness, &baseline);
}

enum class Anchor { Left, Centre, Right };

/// Draws text with its baseline at y, anchored horizontally at x.
void text(cv::Mat& img, const std::string& s, double x, double y, double scale, Anchor anchor = Anchor::Left,
          const cv::Scalar& colour = kText, int thickness = 1) {
    const cv::Size size = text_size(s, scale, thickness);
    const double dx = anchor == Anchor::Left ? 0.0 : anchor == Anchor::Centre ? size.width / 2.0 : size.width;
    cv::putText(img, s, cv::Point(cvRound(x - dx), cvRound(y)), kFont, scale, colour, thickness, cv::LINE_AA);
}

/// 1, 2 or 5 times a power of ten, near span / target.
double nice_step(double span, double target) {
    const double raw = std::max(span, 1e-9) / target;
    const double power = std::pow(10.0, std::floor(std::log10(raw)));
    const double m = raw / power;
    return (m < 1.5 ? 1.0 : m < 3.5 ? 2.0 : m < 7.5 ? 5.0 : 10.0) * power;
}

/// The largest 1, 2 or 5 times a power of ten not above `limit`.
double round_length_below(double limit) {
    const double power = std::pow(10.0, std::floor(std::log10(limit)));
    for (double m : {5.0, 2.0, 1.0})
        if (m * power <= limit) return m * power;
    return power;
}

std::string format_value(double value, double step) {
    const int decimals = std::clamp(static_cast<int>(-std::floor(std::log10(step) + 1e-9)), 0, 6);
    return fmt::format("{:.{}f}", std::abs(value) < step * 1e-6 ? 0.0 : value, decimals);
}

std::string format_length(double metres) {
    if (metres >= 1000.0) return format_value(metres / 1000.0, metres / 1000.0) + " km";
    if (metres < 1.0) return format_value(metres * 100.0, metres * 100.0) + " cm";
    return format_value(metres, metres) + " m";
}

/// Viridis, u in [0, 1].
cv::Scalar colour_map(double u) {
    static const cv::Mat lut = [] {
        cv::Mat ramp(1, 256, CV_8UC1), colours;
        for (int i = 0; i < 256; ++i) ramp.at<std::uint8_t>(0, i) = static_cast<std::uint8_t>(i);
        cv::applyColorMap(ramp, colours, cv::COLORMAP_VIRIDIS);
        return colours;
    }();
    const int i = std::clamp(static_cast<int>(std::lround(u * 255.0)), 0, 255);
    const cv::Vec3b c = lut.at<cv::Vec3b>(0, i);
    return {static_cast<double>(c[0]), static_cast<double>(c[1]), static_cast<double>(c[2])};
}

/// Maps world metres into a pixel rectangle with one scale for both axes (y up).
struct WorldView {
    cv::Rect area;
    Eigen::Vector2d centre = Eigen::Vector2d::Zero();
    double px_per_m = 1.0;

    cv::Point2d to_px(const Eigen::Vector2d& p) const {
        return {area.x + area.width / 2.0 + (p.x() - centre.x()) * px_per_m,
                area.y + area.height / 2.0 - (p.y() - centre.y()) * px_per_m};
    }
    double world_x(double px) const { return centre.x() + (px - area.x - area.width / 2.0) / px_per_m; }
    double world_y(double py) const { return centre.y() - (py - area.y - area.height / 2.0) / px_per_m; }
    bool inside(const cv::Point2d& p) const {
        return p.x >= area.x && p.y >= area.y && p.x < area.x + area.width && p.y < area.y + area.height;
    }
};

WorldView fit_view(const cv::Rect& area, const std::vector<std::vector<Eigen::Vector2d>>& paths) {
    Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
    Eigen::Vector2d hi = -lo;
    for (const auto& path : paths)
        for (const auto& p : path) {
            lo = lo.cwiseMin(p);
            hi = hi.cwiseMax(p);
        }
    WorldView view;
    view.area = area;
    view.centre = 0.5 * (lo + hi);
    const Eigen::Vector2d span = (hi - lo).cwiseMax(1.0) * 1.08;  // 4 % margin each side, at least 1 m
    view.px_per_m = std::min(area.width / span.x(), area.height / span.y());
    return view;
}

std::vector<Eigen::Vector2d> positions(const Trajectory& trajectory, const Pose2& T) {
    std::vector<Eigen::Vector2d> out;
    out.reserve(trajectory.size());
    for (const auto& p : trajectory) out.push_back(T * p.pose.translation());
    return out;
}

std::vector<double> cumulative_distance(const std::vector<Eigen::Vector2d>& points) {
    std::vector<double> d(points.size(), 0.0);
    for (std::size_t i = 1; i < points.size(); ++i) d[i] = d[i - 1] + (points[i] - points[i - 1]).norm();
    return d;
}

void draw_grid(cv::Mat& img, const WorldView& view) {
    const cv::Rect& a = view.area;
    const double step = nice_step(std::max(a.width, a.height) / view.px_per_m, 8.0);
    for (double x = std::ceil(view.world_x(a.x) / step) * step; x <= view.world_x(a.x + a.width); x += step) {
        const double px = view.to_px({x, 0.0}).x;
        line(img, {px, static_cast<double>(a.y)}, {px, static_cast<double>(a.y + a.height)}, kGrid, 1);
        text(img, format_value(x, step), px, a.y + a.height + 20, kSmall, Anchor::Centre);
    }
    for (double y = std::ceil(view.world_y(a.y + a.height) / step) * step; y <= view.world_y(a.y); y += step) {
        const double py = view.to_px({0.0, y}).y;
        line(img, {static_cast<double>(a.x), py}, {static_cast<double>(a.x + a.width), py}, kGrid, 1);
        text(img, format_value(y, step), a.x - 8, py + 5, kSmall, Anchor::Right);
    }
    text(img, "x [m]", a.x + a.width, a.y + a.height + 42, kSmall, Anchor::Right);
    text(img, "y [m]", a.x - 8, a.y - 10, kSmall, Anchor::Right);
}

/// Map points as a faint grey density under everything else.
void draw_map_points(cv::Mat& img, const WorldView& view, const std::vector<Eigen::Vector2d>& points, const Pose2& T) {
    if (points.empty()) return;
    cv::Mat density = cv::Mat::zeros(img.size(), CV_32FC1);
    for (const auto& p : points) {
        const cv::Point2d px = view.to_px(T * p);
        if (view.inside(px)) density.at<float>(cvFloor(px.y), cvFloor(px.x)) += 1.0f;
    }
    for (int r = view.area.y; r < view.area.y + view.area.height; ++r)
        for (int c = view.area.x; c < view.area.x + view.area.width; ++c) {
            const float n = density.at<float>(r, c);
            if (n <= 0.0f) continue;
            const double darkness = 60.0 + 50.0 * std::min(1.0, (n - 1.0) / 4.0);  // 1 point: light, 5+: darker
            cv::Vec3b& px = img.at<cv::Vec3b>(r, c);
            for (int k = 0; k < 3; ++k)
                px[k] = cv::saturate_cast<std::uint8_t>(std::min<double>(px[k], 255.0 - darkness));
        }
}

void draw_path(cv::Mat& img, const WorldView& view, const std::vector<Eigen::Vector2d>& path, const cv::Scalar& colour,
               int thickness) {
    for (std::size_t i = 1; i < path.size(); ++i)
        line(img, view.to_px(path[i - 1]), view.to_px(path[i]), colour, thickness);
}

/// The estimate coloured by its per-pose error (segment colour: mean of its two ends), grey where unknown.
void draw_path_by_error(cv::Mat& img, const WorldView& view, const std::vector<Eigen::Vector2d>& path,
                        const std::vector<double>& error_m, double max_error_m) {
    for (std::size_t i = 1; i < path.size(); ++i) {
        const double e = 0.5 * (error_m[i - 1] + error_m[i]);
        const cv::Scalar colour = std::isfinite(e) ? colour_map(e / max_error_m) : kUnknown;
        line(img, view.to_px(path[i - 1]), view.to_px(path[i]), colour, 3);
    }
}

void draw_start_end(cv::Mat& img, const WorldView& view, const std::vector<Eigen::Vector2d>& estimate,
                    const std::vector<Eigen::Vector2d>* ground_truth) {
    const cv::Point2d start = view.to_px(estimate.front());
    cv::circle(img, sub_pixel(start), 8 * static_cast<int>(kSub), kStart, cv::FILLED, cv::LINE_AA, kShift);
    cv::circle(img, sub_pixel(start), 8 * static_cast<int>(kSub), kBlack, 1, cv::LINE_AA, kShift);
    const auto square = [&](const cv::Point2d& c, int thickness) {
        const cv::Point2d d(7, 7);
        cv::rectangle(img, sub_pixel(c - d), sub_pixel(c + d), kEnd, thickness, cv::LINE_AA, kShift);
        if (thickness == cv::FILLED)
            cv::rectangle(img, sub_pixel(c - d), sub_pixel(c + d), kBlack, 1, cv::LINE_AA, kShift);
    };
    if (ground_truth) square(view.to_px(ground_truth->back()), 2);
    square(view.to_px(estimate.back()), cv::FILLED);
}

struct LegendEntry {
    std::string label;
    cv::Scalar colour;
    enum Kind { Line, Circle, FilledSquare, HollowSquare } kind = Line;
};

constexpr int kLegendRow = 26;

cv::Size legend_size(const std::vector<LegendEntry>& entries) {
    int width = 0;
    for (const auto& e : entries) width = std::max(width, text_size(e.label, kNormal).width);
    return {width + 70, kLegendRow * static_cast<int>(entries.size()) + 12};
}

void draw_legend(cv::Mat& img, const cv::Rect& box, const std::vector<LegendEntry>& entries) {
    cv::rectangle(img, box, kWhite, cv::FILLED);
    cv::rectangle(img, box, kFrame, 1, cv::LINE_AA);
    for (std::size_t i = 0; i < entries.size(); ++i) {
        const double y = box.y + 6 + kLegendRow * (static_cast<double>(i) + 0.5);
        const cv::Point2d c(box.x + 28, y);
        const LegendEntry& e = entries[i];
        if (e.kind == LegendEntry::Line) line(img, {box.x + 10.0, y}, {box.x + 46.0, y}, e.colour, 3);
        if (e.kind == LegendEntry::Circle)
            cv::circle(img, sub_pixel(c), 7 * 16, e.colour, cv::FILLED, cv::LINE_AA, kShift);
        if (e.kind == LegendEntry::FilledSquare || e.kind == LegendEntry::HollowSquare)
            cv::rectangle(img, sub_pixel(c - cv::Point2d(6, 6)), sub_pixel(c + cv::Point2d(6, 6)), e.colour,
                          e.kind == LegendEntry::FilledSquare ? cv::FILLED : 2, cv::LINE_AA, kShift);
        text(img, e.label, box.x + 58, y + 6, kNormal);
    }
}

/// Points every few pixels along the drawn paths, to place the legend and the scale bar where they hide least.
struct PathSamples {
    std::vector<cv::Point2d> points;

    void add(const WorldView& view, const std::vector<Eigen::Vector2d>& path) {
        for (std::size_t i = 0; i < path.size(); ++i) {
            const cv::Point2d b = view.to_px(path[i]);
            if (i == 0) {
                points.push_back(b);
                continue;
            }
            const cv::Point2d a = view.to_px(path[i - 1]);
            const int n = std::max(1, static_cast<int>(cv::norm(b - a) / 4.0));
            for (int k = 1; k <= n; ++k) points.push_back(a + (b - a) * (static_cast<double>(k) / n));
        }
    }
    /// A start or end mark counts as much as a long stretch of path.
    void add_mark(const cv::Point2d& p) { points.insert(points.end(), 1000, p); }
    std::size_t count_in(const cv::Rect& box) const {
        const cv::Rect grown(box.x - 8, box.y - 8, box.width + 16, box.height + 16);
        return static_cast<std::size_t>(std::count_if(points.begin(), points.end(), [&](const cv::Point2d& p) {
            return grown.contains(cv::Point(cvRound(p.x), cvRound(p.y)));
        }));
    }
};

enum Corner { TopLeft, TopRight, BottomLeft, BottomRight };

cv::Rect in_corner(const cv::Rect& area, const cv::Size& size, Corner corner, int inset) {
    const bool left = corner == TopLeft || corner == BottomLeft, top = corner == TopLeft || corner == TopRight;
    return {left ? area.x + inset : area.x + area.width - inset - size.width,
            top ? area.y + inset : area.y + area.height - inset - size.height, size.width, size.height};
}

/// The corner (in order of preference) whose box covers the fewest path samples; `taken` is excluded.
Corner least_covered_corner(const cv::Rect& area, const cv::Size& size, const PathSamples& samples,
                            const std::vector<Corner>& preference, int taken = -1) {
    Corner best = preference.front();
    std::size_t best_count = std::numeric_limits<std::size_t>::max();
    for (Corner c : preference) {
        if (c == taken) continue;
        const std::size_t n = samples.count_in(in_corner(area, size, c, 12));
        if (n < best_count) {
            best = c;
            best_count = n;
        }
    }
    return best;
}

/// A bar of a round length (1, 2 or 5 x 10^k m) of at most a fifth of the map width.
double scale_bar_metres(const WorldView& view) {
    return round_length_below(0.2 * view.area.width / view.px_per_m);
}

cv::Size scale_bar_size(const WorldView& view) {
    return {cvRound(scale_bar_metres(view) * view.px_per_m) + 16, text_size("0", kNormal).height + 34};
}

void draw_scale_bar(cv::Mat& img, const WorldView& view, const cv::Rect& box) {
    const double metres = scale_bar_metres(view);
    const double x0 = box.x + 8.0, x1 = x0 + metres * view.px_per_m;
    const double y = box.y + box.height - 10.0;
    cv::rectangle(img, box, kWhite, cv::FILLED);
    line(img, {x0, y}, {x1, y}, kBlack, 3);
    line(img, {x0, y - 6}, {x0, y + 6}, kBlack, 2);
    line(img, {x1, y - 6}, {x1, y + 6}, kBlack, 2);
    text(img, format_length(metres), (x0 + x1) / 2.0, y - 12, kNormal, Anchor::Centre, kBlack);
}

void draw_colour_bar(cv::Mat& img, const cv::Rect& bar, double max_value, const std::string& label) {
    for (int r = 0; r < bar.height; ++r) {
        const cv::Scalar c = colour_map(1.0 - static_cast<double>(r) / std::max(1, bar.height - 1));
        cv::line(img, {bar.x, bar.y + r}, {bar.x + bar.width - 1, bar.y + r}, c, 1);
    }
    cv::rectangle(img, bar, kFrame, 1);
    const double step = nice_step(max_value, 5.0);
    for (double v = 0.0; v <= max_value * (1.0 + 1e-9); v += step) {
        const double y = bar.y + bar.height - 1 - v / max_value * (bar.height - 1);
        line(img, {bar.x + bar.width + 0.0, y}, {bar.x + bar.width + 5.0, y}, kText, 1);
        text(img, format_value(v, step), bar.x + bar.width + 8, y + 5, kSmall);
    }
    text(img, label, bar.x - 4, bar.y - 12, kSmall);
}

/// A line chart of y against x in `area`, y from 0; NaN leaves a gap.
void draw_series_panel(cv::Mat& img, const cv::Rect& area, const std::vector<double>& x, const std::vector<double>& y,
                       const cv::Scalar& colour, const std::string& x_label, const std::string& y_label) {
    double x_lo = std::numeric_limits<double>::infinity(), x_hi = -x_lo, y_hi = 0.0;
    for (std::size_t i = 0; i < x.size(); ++i) {
        if (!std::isfinite(x[i])) continue;
        x_lo = std::min(x_lo, x[i]);
        x_hi = std::max(x_hi, x[i]);
        if (std::isfinite(y[i])) y_hi = std::max(y_hi, y[i]);
    }
    if (!(x_hi > x_lo)) x_hi = x_lo + 1.0;
    const double y_step = nice_step(y_hi > 0.0 ? y_hi : 1.0, 4.0);
    y_hi = std::max(y_step, std::ceil(y_hi * 1.05 / y_step) * y_step);
    const auto to_px = [&](double xv, double yv) {
        return cv::Point2d(area.x + (xv - x_lo) / (x_hi - x_lo) * area.width,
                           area.y + area.height - yv / y_hi * area.height);
    };
    const double x_step = nice_step(x_hi - x_lo, 8.0);
    for (double v = std::ceil(x_lo / x_step) * x_step; v <= x_hi + 1e-9 * x_step; v += x_step) {
        const double px = to_px(v, 0.0).x;
        line(img, {px, static_cast<double>(area.y)}, {px, static_cast<double>(area.y + area.height)}, kGrid, 1);
        text(img, format_value(v, x_step), px, area.y + area.height + 20, kSmall, Anchor::Centre);
    }
    for (double v = 0.0; v <= y_hi + 1e-9 * y_step; v += y_step) {
        const double py = to_px(x_lo, v).y;
        line(img, {static_cast<double>(area.x), py}, {static_cast<double>(area.x + area.width), py}, kGrid, 1);
        text(img, format_value(v, y_step), area.x - 8, py + 5, kSmall, Anchor::Right);
    }
    for (std::size_t i = 1; i < x.size(); ++i)
        if (std::isfinite(x[i - 1] + x[i] + y[i - 1] + y[i]))
            line(img, to_px(x[i - 1], y[i - 1]), to_px(x[i], y[i]), colour, 2);
    cv::rectangle(img, area, kFrame, 1);
    text(img, x_label, area.x + area.width, area.y + area.height + 42, kSmall, Anchor::Right);
    text(img, y_label, area.x, area.y - 10, kSmall, Anchor::Left);
}

std::vector<LegendEntry> legend_entries(const PlotOptions& options, bool with_ground_truth, bool by_error) {
    std::vector<LegendEntry> legend;
    if (with_ground_truth) legend.push_back({options.ground_truth_label, kGroundTruth});
    legend.push_back(
        {options.estimate_label + (by_error ? " (colour: error)" : ""), by_error ? colour_map(0.5) : kEstimate});
    if (!options.optimised.empty()) legend.push_back({options.optimised_label, kOptimised});
    if (!options.loops_world.empty()) legend.push_back({"loop closures", kLoop});
    if (!options.map_points_world.empty())
        legend.push_back({"map points", cv::Scalar(150, 150, 150), LegendEntry::Circle});
    legend.push_back({"start", kStart, LegendEntry::Circle});
    legend.push_back({with_ground_truth ? "end (estimate)" : "end", kEnd, LegendEntry::FilledSquare});
    if (with_ground_truth) legend.push_back({"end (ground truth)", kEnd, LegendEntry::HollowSquare});
    return legend;
}

/// Legend and scale bar, each in the corner of the map where it hides the least of the paths and none of the marks.
void draw_overlays(cv::Mat& img, const WorldView& view, const std::vector<Eigen::Vector2d>& est,
                   const std::vector<Eigen::Vector2d>* gt, const std::vector<LegendEntry>& legend) {
    PathSamples samples;
    samples.add(view, est);
    samples.add_mark(view.to_px(est.front()));
    samples.add_mark(view.to_px(est.back()));
    if (gt) {
        samples.add(view, *gt);
        samples.add_mark(view.to_px(gt->back()));
    }
    const cv::Size legend_box = legend_size(legend), bar_box = scale_bar_size(view);
    const Corner legend_corner =
        least_covered_corner(view.area, legend_box, samples, {TopLeft, TopRight, BottomLeft, BottomRight});
    const Corner bar_corner =
        least_covered_corner(view.area, bar_box, samples, {BottomRight, BottomLeft, TopRight, TopLeft}, legend_corner);
    draw_scale_bar(img, view, in_corner(view.area, bar_box, bar_corner, 12));
    draw_legend(img, in_corner(view.area, legend_box, legend_corner, 12), legend);
}

void draw_title(cv::Mat& img, const std::string& title, const std::string& subtitle) {
    text(img, title, img.cols / 2.0, 36, 0.9, Anchor::Centre, kBlack, 2);
    if (!subtitle.empty()) text(img, subtitle, img.cols / 2.0, 64, kNormal, Anchor::Centre);
}

/// Layouts and fonts are sized for about 1200 x 900: a smaller plot is drawn at that scale and shrunk, so that it
/// looks the same, only smaller.
cv::Size canvas_size(int width, int height) {
    const double s = std::max({1.0, 1200.0 / width, 900.0 / height});
    return {cvRound(width * s), cvRound(height * s)};
}

cv::Mat shrink_to(const cv::Mat& canvas, int width, int height) {
    if (canvas.cols == width && canvas.rows == height) return canvas;
    cv::Mat out;
    cv::resize(canvas, out, cv::Size(width, height), 0.0, 0.0, cv::INTER_AREA);
    return out;
}

/// Encodes to PNG and writes it atomically (a temporary name beside `png`, then a rename).
void write_png_atomically(const fs::path& png, const cv::Mat& img) {
    std::vector<std::uint8_t> bytes;
    if (!cv::imencode(".png", img, bytes)) throw OutputError(png.string() + ": PNG encoding failed");
    write_file_atomic(png, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

void check_size(const fs::path& png, int width, int height) {
    if (width < 400 || height < 300 || width > 20000 || height > 20000)
        throw InputError(png.string() + ": plot size " + std::to_string(width) + " x " + std::to_string(height) +
                         " px is outside 400 x 300 .. 20000 x 20000");
}

void check_poses(const fs::path& png, const Trajectory& trajectory, const std::string& what) {
    if (trajectory.empty()) throw InputError(png.string() + ": the " + what + " trajectory is empty, nothing to plot");
    for (std::size_t i = 0; i < trajectory.size(); ++i) {
        const Pose2& p = trajectory[i].pose;
        if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.yaw))
            throw InputError(png.string() + ": " + what + " pose " + std::to_string(i) + " is not finite");
    }
}

double max_finite(const std::vector<double>& values) {
    double m = 0.0;
    for (double v : values)
        if (std::isfinite(v)) m = std::max(m, v);
    return m;
}

}  // namespace

void write_trajectory_plot(const fs::path& png, const Trajectory& estimate, const Trajectory* ground_truth,
                           const PlotOptions& options) {
    check_size(png, options.width_px, options.height_px);
    check_poses(png, estimate, "estimate");
    if (ground_truth) check_poses(png, *ground_truth, "ground-truth");
    const bool by_error = !options.estimate_error_m.empty();
    if (by_error && options.estimate_error_m.size() != estimate.size())
        throw InputError(png.string() + ": " + std::to_string(options.estimate_error_m.size()) + " error values for " +
                         std::to_string(estimate.size()) + " estimate poses");

    const cv::Size canvas = canvas_size(options.width_px, options.height_px);
    const int w = canvas.width, h = canvas.height;
    cv::Mat img(h, w, CV_8UC3, kWhite);
    const int top = options.subtitle.empty() ? 70 : 95;
    const bool panel = by_error && options.error_panel;
    const int panel_h = panel ? h / 4 : 0;
    const int right = by_error ? 120 : 30;
    const cv::Rect map_area(80, top, w - 80 - right, h - top - 55 - (panel ? panel_h + 60 : 0));

    const std::vector<Eigen::Vector2d> est = positions(estimate, options.T_gt_est);
    const std::vector<Eigen::Vector2d> gt =
        ground_truth ? positions(*ground_truth, Pose2{}) : std::vector<Eigen::Vector2d>{};
    if (!options.optimised.empty()) check_poses(png, options.optimised, "optimised");
    const std::vector<Eigen::Vector2d> optimised =
        options.optimised.empty() ? std::vector<Eigen::Vector2d>{} : positions(options.optimised, options.T_gt_optimised);
    const WorldView view = fit_view(map_area, {est, gt, optimised});

    draw_grid(img, view);
    draw_map_points(img, view, options.map_points_world, options.T_gt_est);
    if (ground_truth) draw_path(img, view, gt, kGroundTruth, 2);
    const double max_error = std::max(max_finite(options.estimate_error_m), 1e-6);
    if (by_error)
        draw_path_by_error(img, view, est, options.estimate_error_m, max_error);
    else
        draw_path(img, view, est, kEstimate, 2);
    for (const auto& [a, b] : options.loops_world)
        line(img, view.to_px(options.T_gt_optimised * a), view.to_px(options.T_gt_optimised * b), kLoop, 1);
    if (!optimised.empty()) draw_path(img, view, optimised, kOptimised, 2);
    draw_start_end(img, view, est, ground_truth ? &gt : nullptr);
    cv::rectangle(img, map_area, kFrame, 1);

    draw_overlays(img, view, est, ground_truth ? &gt : nullptr, legend_entries(options, ground_truth, by_error));
    if (by_error)
        draw_colour_bar(img, cv::Rect(map_area.x + map_area.width + 25, map_area.y + 30, 22, map_area.height - 60),
                        max_error, "error [m]");
    if (panel) {
        const cv::Rect panel_area(80, map_area.y + map_area.height + 75, w - 80 - right, panel_h - 20);
        draw_series_panel(img, panel_area, cumulative_distance(est), options.estimate_error_m, kEstimate,
                          "distance travelled [m]", "translational error [m]");
    }
    draw_title(img, options.title, options.subtitle);
    write_png_atomically(png, shrink_to(img, options.width_px, options.height_px));
}

void write_error_plot(const fs::path& png, const std::vector<double>& distance_m,
                      const std::vector<double>& translation_error_m, const std::vector<double>& rotation_error_deg,
                      const ErrorPlotOptions& options) {
    check_size(png, options.width_px, options.height_px);
    if (distance_m.empty()) throw InputError(png.string() + ": no error values, nothing to plot");
    if (translation_error_m.size() != distance_m.size() ||
        (!rotation_error_deg.empty() && rotation_error_deg.size() != distance_m.size()))
        throw InputError(png.string() + ": " + std::to_string(distance_m.size()) + " distances but " +
                         std::to_string(translation_error_m.size()) + " translational and " +
                         std::to_string(rotation_error_deg.size()) + " rotational errors");
    const cv::Size canvas = canvas_size(options.width_px, options.height_px);
    const int w = canvas.width, h = canvas.height;
    cv::Mat img(h, w, CV_8UC3, kWhite);
    const bool two = !rotation_error_deg.empty();
    const int top = 80, gap = 75, bottom = 55;
    const int panel_h = two ? (h - top - gap - bottom) / 2 : h - top - bottom;
    const cv::Rect first(80, top, w - 110, panel_h);
    draw_series_panel(img, first, distance_m, translation_error_m, kEstimate, two ? "" : options.x_label,
                      "translational error [m]");
    if (two)
        draw_series_panel(img, cv::Rect(80, top + panel_h + gap, w - 110, panel_h), distance_m, rotation_error_deg,
                          kRotation, options.x_label, "rotational error [deg]");
    draw_title(img, options.title, "");
    write_png_atomically(png, shrink_to(img, options.width_px, options.height_px));
}

}  // namespace lodestar::io
