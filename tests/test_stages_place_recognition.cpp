// Place recognition for loop closure: retrieval of revisits among distractors, geometric verification of true
// and aliased pairs, the comparison of the two place descriptors (docs/loop-closure.md), memory per keyframe.
//
// Revisits are rendered by the simulator (src/sim, used read-only): keyframes of a voyage form the database; a
// revisit is a later frame of the same voyage, near a keyframe (~15-20 m away, other clutter, other moving
// ships, other missing spokes), rotated to a different heading (the head-up image resampled in the body frame
// of a vessel turned by delta: an exact heading change). Distractors are frames of the same voyage whose place
// is not in the database (the same quays, piers and channel further on: the natural aliasing of a port) and
// frames of another world. Strong aliasing (a channel of identical piers, a uniform straight channel) is drawn
// by a small renderer here: the simulator cannot render from arbitrary poses.
#include <doctest/doctest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>
#include <opencv2/imgproc.hpp>

#include "model/config.hpp"
#include "sim/simulator.hpp"
#include "stages/descriptor.hpp"
#include "stages/features.hpp"
#include "stages/loop_verification.hpp"
#include "stages/place_database.hpp"
#include "stages/place_descriptor.hpp"
#include "stages/pose_graph.hpp"
#include "stages/surface_points.hpp"
#include "test_support.hpp"

using namespace lodestar;

namespace {

constexpr double kPi = std::numbers::pi;

/// The image a vessel turned by `delta` (counter-clockwise, T_old_new.yaw) at the same place would show.
cv::Mat turn_image(const cv::Mat& image, const RadarMeta& meta, double delta) {
    cv::Mat map_x(image.size(), CV_32FC1), map_y(image.size(), CV_32FC1);
    const double c = std::cos(delta), s = std::sin(delta);
    for (int r = 0; r < image.rows; ++r)
        for (int col = 0; col < image.cols; ++col) {
            const Eigen::Vector2d q_new = meta.pixel_to_body(col, r);
            const Eigen::Vector2d q_old(c * q_new.x() - s * q_new.y(), s * q_new.x() + c * q_new.y());
            const Eigen::Vector2d px = meta.body_to_pixel(q_old);
            map_x.at<float>(r, col) = static_cast<float>(px.x());
            map_y.at<float>(r, col) = static_cast<float>(px.y());
        }
    cv::Mat out;
    cv::remap(image, out, map_x, map_y, cv::INTER_NEAREST, cv::BORDER_CONSTANT, cv::Scalar(0));
    return out;
}

/// The stage chain that turns an image into what loop closure keeps of a keyframe.
struct KeyframeMaker {
    RadarMeta meta;
    Config config;
    DescriptorExtractor descriptor;
    PlaceDescriptorExtractor primary, secondary;  ///< the default kind, the other kind
    PlaceDatabaseConfig database_config;

    static PlaceDescriptorConfig other_kind() {
        PlaceDescriptorConfig c;
        c.kind = c.kind == PlaceDescriptorKind::SpectrumRange ? PlaceDescriptorKind::ScanContext
                                                              : PlaceDescriptorKind::SpectrumRange;
        return c;
    }
    explicit KeyframeMaker(const RadarMeta& m)
        : meta(m),
          config(resolve(preset_config("simulator"), m)),
          descriptor(m, config.descriptor),
          primary(m, PlaceDescriptorConfig{}),
          secondary(m, other_kind()) {}

    struct Made {
        PlaceKeyframe keyframe;      ///< with the default place descriptor
        PlaceDescriptor other;       ///< the other kind's descriptor of the same image
        const PlaceDescriptor& of(PlaceDescriptorKind kind) const { return kind == keyframe.place.kind ? keyframe.place : other; }
    };
    Made make(const cv::Mat& image, std::uint64_t seq, double stamp_s, double path_m, const Pose2& T_world_body) const {
        const Descriptor lodestar = descriptor.compute(image);
        const PointCloud features = extract_features(image, meta, config.features, nullptr);
        const std::vector<SurfacePoint> surface = compute_surface_points(features, config.surface);
        Made m;
        m.keyframe = make_place_keyframe(seq, stamp_s, path_m, T_world_body, primary.compute(image, lodestar),
                                         lodestar, surface, database_config);
        m.other = secondary.compute(image, lodestar);
        return m;
    }
    LoopVerifier verifier(const LoopVerificationConfig& c = {}) const {
        return LoopVerifier(c, config.registration, config.surface.radius_m, database_config.rotation_bins);
    }
};

/// A query with its ground truth.
struct Query {
    KeyframeMaker::Made made;
    Pose2 truth;
    std::string kind;  ///< "revisit", "same-voyage", "other-world"
};

/// The evaluation set, built once: database keyframes of linear-inport (every 4th frame of the first 160),
/// revisit queries, unseen-place queries of the same voyage and of another world.
struct Scenario {
    RadarMeta meta;
    std::unique_ptr<KeyframeMaker> maker;
    std::vector<KeyframeMaker::Made> database;
    std::vector<Pose2> database_truth;
    std::vector<Query> queries;
    double path_m = 0.0;
};

const Scenario& scenario() {
    static const Scenario s = [] {
        Scenario sc;
        sim::ScenarioOptions o;
        o.scenario = "linear-inport";
        o.frames = 240;
        const sim::Simulator voyage(o);
        sc.meta = voyage.meta();
        sc.maker = std::make_unique<KeyframeMaker>(sc.meta);
        const Trajectory truth = voyage.ground_truth();
        std::vector<double> path(truth.size(), 0.0);
        for (std::size_t i = 1; i < truth.size(); ++i)
            path[i] = path[i - 1] + (truth[i].pose.translation() - truth[i - 1].pose.translation()).norm();
        for (int f = 0; f < 160; f += 8) {
            const sim::Simulator::Frame frame = voyage.render(f);
            sc.database.push_back(sc.maker->make(frame.image, f, frame.stamp_s, path[f], frame.T_world_body));
            sc.database_truth.push_back(frame.T_world_body);
        }
        sc.path_m = path[152];
        // The odometry of a query, after a long loop, has drifted: its pose is the truth moved by 8 m and 1 deg.
        const Pose2 drift{6.0, -5.0, deg_to_rad(1.0)};
        const double later = 3000.0;  // the revisit comes 3 km of path after the database's end
        int k = 0;
        for (int f = 2; f < 160; f += 4, ++k) {
            const sim::Simulator::Frame frame = voyage.render(f);
            const double delta = wrap_angle(deg_to_rad(40.0 + 97.0 * k));
            const cv::Mat turned = turn_image(frame.image, sc.meta, delta);
            const Pose2 T = frame.T_world_body * Pose2{0.0, 0.0, delta};
            sc.queries.push_back({sc.maker->make(turned, 1000 + f, frame.stamp_s + 5000.0, path[f] + later, drift * T),
                                  T, "revisit"});
        }
        for (int f = 200; f < 240; f += 4, ++k) {
            const sim::Simulator::Frame frame = voyage.render(f);
            const double delta = wrap_angle(deg_to_rad(40.0 + 97.0 * k));
            const cv::Mat turned = turn_image(frame.image, sc.meta, delta);
            const Pose2 T = frame.T_world_body * Pose2{0.0, 0.0, delta};
            sc.queries.push_back({sc.maker->make(turned, 1000 + f, frame.stamp_s + 5000.0, path[f] + later, drift * T),
                                  T, "same-voyage"});
        }
        // Other worlds: a harbour of the same kind (another seed) and a steep-turn harbour.
        for (const char* name : {"linear-inport", "steep-turn-harbour"}) {
            o.scenario = name;
            o.frames = 200;
            o.seed = 7;
            const sim::Simulator other(o);
            for (int f = 0; f < 200; f += 20) {
                const sim::Simulator::Frame frame = other.render(f);
                // (Another seed has another epoch: the stamp is set after the database's.)
                const double stamp = sc.database.back().keyframe.stamp_s + 9000.0 + f;
                sc.queries.push_back({sc.maker->make(frame.image, 5000 + f, stamp, 1e5, frame.T_world_body),
                                      Pose2{1e6, 1e6, 0.0}, "other-world"});
            }
        }
        return sc;
    }();
    return s;
}

/// Distance from a query's true place to the nearest database keyframe.
double nearest_database_distance(const Scenario& s, const Pose2& truth) {
    double best = 1e300;
    for (const Pose2& p : s.database_truth) best = std::min(best, (p.translation() - truth.translation()).norm());
    return best;
}

/// The evaluation uses every `stride`-th database keyframe: a keyframe every ~65 m (stride 1) or ~130 m (2), so
/// the revisits are up to ~33 m or ~65 m from the nearest keyframe. A query is a revisit when its true place is
/// within 35 m x stride of a used keyframe, a distractor when it is more than 100 m from every keyframe (and left
/// out of the scores in between).
bool uses(int stride, std::size_t index) { return index % static_cast<std::size_t>(stride) == 0; }

double nearest_used_distance(const Scenario& s, const Pose2& truth, int stride) {
    double best = 1e300;
    for (std::size_t i = 0; i < s.database_truth.size(); ++i)
        if (uses(stride, i)) best = std::min(best, (s.database_truth[i].translation() - truth.translation()).norm());
    return best;
}

bool is_revisit(const Scenario& s, const Query& q, int stride = 1) {
    return nearest_used_distance(s, q.truth, stride) < 35.0 * stride;
}
bool is_distractor(const Scenario& s, const Query& q, int stride = 1) {
    return nearest_used_distance(s, q.truth, stride) > 100.0;
}

/// A retrieved keyframe is the right place when it is within 60 m x stride of the query's true place (the
/// nearest used keyframe or the next).
bool right_place(const Scenario& s, const Query& q, std::size_t index, int stride = 1) {
    return (s.database_truth[index].translation() - q.truth.translation()).norm() < 60.0 * stride;
}

struct RetrievalScores {
    double top1 = 0.0, top5 = 0.0;           ///< of the revisits, right place among the first 1 / 5 candidates
    double recall_at_full_precision = 0.0;   ///< threshold on the top-1 distance
    double max_f1 = 0.0;
    /// Nearest distractor's top-1 distance over the farthest right revisit's: > 1 means a threshold separates them.
    double margin = 0.0;
    double ms_per_descriptor = 0.0;
    int revisits = 0, distractors = 0;
};

/// Retrieval alone (no verification) with one descriptor kind over the whole evaluation set.
RetrievalScores retrieval_scores(PlaceDescriptorKind kind, int stride = 1) {
    const Scenario& s = scenario();
    PlaceDatabase db(s.maker->database_config);
    std::vector<std::size_t> original;  // database index -> scenario keyframe index
    for (std::size_t i = 0; i < s.database.size(); ++i) {
        if (!uses(stride, i)) continue;
        original.push_back(i);
        const auto& m = s.database[i];
        PlaceKeyframe k = m.keyframe;
        k.place = m.of(kind);
        db.add(std::move(k));
    }
    struct Top {
        double distance;
        bool right;
        bool revisit;
    };
    std::vector<Top> tops;
    RetrievalScores r;
    for (const Query& q : s.queries) {
        const PlaceDescriptor& place = q.made.of(kind);
        const std::vector<PlaceCandidate> c = db.query(place, q.made.keyframe.stamp_s, q.made.keyframe.path_m);
        REQUIRE(!c.empty());
        const bool revisit = is_revisit(s, q, stride);
        if (!revisit && !is_distractor(s, q, stride)) continue;
        if (revisit) {
            ++r.revisits;
            r.top1 += right_place(s, q, original[c[0].index], stride) ? 1.0 : 0.0;
            bool any = false;
            for (std::size_t i = 0; i < std::min<std::size_t>(5, c.size()); ++i)
                any = any || right_place(s, q, original[c[i].index], stride);
            r.top5 += any ? 1.0 : 0.0;
        } else {
            ++r.distractors;
        }
        tops.push_back({c[0].place_distance, revisit && right_place(s, q, original[c[0].index], stride), revisit});
    }
    r.top1 /= r.revisits;
    r.top5 /= r.revisits;
    std::sort(tops.begin(), tops.end(), [](const Top& a, const Top& b) { return a.distance < b.distance; });
    double worst_right = 0.0, best_distractor = 1e300;
    for (const Top& t : tops) {
        if (t.right) worst_right = std::max(worst_right, t.distance);
        if (!t.revisit) best_distractor = std::min(best_distractor, t.distance);
    }
    r.margin = worst_right > 0.0 ? best_distractor / worst_right : 0.0;
    int tp = 0, fp = 0;
    bool clean = true;
    for (const Top& t : tops) {
        (t.right ? tp : fp) += 1;
        if (fp > 0) clean = false;
        const double precision = static_cast<double>(tp) / (tp + fp), recall = static_cast<double>(tp) / r.revisits;
        if (clean) r.recall_at_full_precision = recall;
        if (tp > 0) r.max_f1 = std::max(r.max_f1, 2.0 * precision * recall / (precision + recall));
    }
    return r;
}

struct VerifiedScores {
    int accepted = 0, accepted_right = 0, revisits = 0, accepted_wrong = 0;
    int verified = 0;             ///< candidates verified
    double verify_ms = 0.0;       ///< wall time of all verifications
    double max_translation_error_m = 0.0, max_rotation_error_deg = 0.0;
};

/// Retrieval and verification: precision and recall of the accepted loops.
VerifiedScores verified_scores(PlaceDescriptorKind kind, int stride = 1) {
    const Scenario& s = scenario();
    PlaceDatabase db(s.maker->database_config);
    std::vector<std::size_t> original;
    for (std::size_t i = 0; i < s.database.size(); ++i) {
        if (!uses(stride, i)) continue;
        original.push_back(i);
        const auto& m = s.database[i];
        PlaceKeyframe k = m.keyframe;
        k.place = m.of(kind);
        db.add(std::move(k));
    }
    const LoopVerifier verifier = s.maker->verifier();
    VerifiedScores v;
    for (std::size_t qi = 0; qi < s.queries.size(); ++qi) {
        const Query& q = s.queries[qi];
        const PlaceDescriptor& place = q.made.of(kind);
        const std::vector<PlaceCandidate> c = db.query(place, q.made.keyframe.stamp_s, q.made.keyframe.path_m);
        const auto t0 = std::chrono::steady_clock::now();
        const std::vector<LoopVerification> results = verifier.verify_candidates(db, q.made.keyframe, qi, c);
        v.verify_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        v.verified += static_cast<int>(c.size());
        const bool revisit = is_revisit(s, q, stride);
        v.revisits += revisit ? 1 : 0;
        for (const LoopVerification& r : results) {
            if (!r.passed()) continue;
            ++v.accepted;
            const Pose2 truth = s.database_truth[original[r.candidate_index]].inverse() * q.truth;
            const double te = std::hypot(truth.x - r.T_candidate_query.x, truth.y - r.T_candidate_query.y);
            const double re = rad_to_deg(std::abs(wrap_angle(truth.yaw - r.T_candidate_query.yaw)));
            // Right: the relative pose is the true one (whichever keyframe it was found with).
            if (te < 5.0 && re < 2.0) {
                ++v.accepted_right;
                v.max_translation_error_m = std::max(v.max_translation_error_m, te);
                v.max_rotation_error_deg = std::max(v.max_rotation_error_deg, re);
            } else {
                ++v.accepted_wrong;
                MESSAGE("false loop: query " << q.made.keyframe.seq << " (" << q.kind << ") with keyframe "
                                             << r.candidate_seq << ", error " << te << " m " << re << " deg");
            }
        }
    }
    return v;
}

// ---- A renderer for strongly aliased worlds: line structures drawn into a head-up image. ----
struct Segment {
    Eigen::Vector2d a, b;
};

/// A 10 km straight channel 440 m wide; with `piers`, identical piers (12 x 80 m) every 150 m on the north bank.
std::vector<Segment> channel_world(bool piers) {
    std::vector<Segment> w;
    w.push_back({{-5000.0, 220.0}, {5000.0, 220.0}});
    w.push_back({{-5000.0, -220.0}, {5000.0, -220.0}});
    if (piers)
        for (double x = -4950.0; x < 5000.0; x += 150.0) {
            w.push_back({{x - 6.0, 220.0}, {x - 6.0, 140.0}});
            w.push_back({{x - 6.0, 140.0}, {x + 6.0, 140.0}});
            w.push_back({{x + 6.0, 140.0}, {x + 6.0, 220.0}});
        }
    return w;
}

cv::Mat render_lines(const std::vector<Segment>& world, const RadarMeta& meta, const Pose2& T_world_body,
                     unsigned seed) {
    cv::Mat image(meta.image_size_px, meta.image_size_px, CV_8UC1, cv::Scalar(0));
    const Pose2 T_body_world = T_world_body.inverse();
    for (const Segment& s : world) {
        const Eigen::Vector2d a = meta.body_to_pixel(T_body_world * s.a), b = meta.body_to_pixel(T_body_world * s.b);
        cv::line(image, cv::Point(static_cast<int>(std::lround(a.x())), static_cast<int>(std::lround(a.y()))),
                 cv::Point(static_cast<int>(std::lround(b.x())), static_cast<int>(std::lround(b.y()))), cv::Scalar(255),
                 2, cv::LINE_8);
    }
    // Only what lies within the radar range is seen.
    cv::Mat mask(image.size(), CV_8UC1, cv::Scalar(0));
    cv::circle(mask, cv::Point(static_cast<int>(meta.center_x_px), static_cast<int>(meta.center_y_px)),
               static_cast<int>(meta.inscribed_range_m() / meta.resolution_m_per_px), cv::Scalar(255), cv::FILLED);
    cv::Mat seen;
    image.copyTo(seen, mask);
    std::mt19937 rng(seed);
    std::uniform_int_distribution<int> px(0, meta.image_size_px - 1);
    for (int i = 0; i < 3000; ++i) seen.at<std::uint8_t>(px(rng), px(rng)) = 119;  // speckle
    return seen;
}

}  // namespace

TEST_CASE("place descriptors are invariant to the heading and tell places apart") {
    const Scenario& s = scenario();
    // The same image turned: both descriptors nearly unchanged.
    sim::ScenarioOptions o;
    o.scenario = "linear-inport";
    o.frames = 40;
    const sim::Simulator voyage(o);
    const sim::Simulator::Frame frame = voyage.render(30);
    const auto a = s.maker->make(frame.image, 0, 0.0, 0.0, frame.T_world_body);
    const auto b = s.maker->make(turn_image(frame.image, s.meta, deg_to_rad(123.0)), 1, 0.0, 0.0, frame.T_world_body);
    const auto far = s.maker->make(voyage.render(0).image, 2, 0.0, 0.0, frame.T_world_body);  // ~240 m back
    constexpr auto SR = PlaceDescriptorKind::SpectrumRange, SC = PlaceDescriptorKind::ScanContext;
    const double same_sr = place_distance(a.of(SR), b.of(SR)).distance;
    const double other_sr = place_distance(a.of(SR), far.of(SR)).distance;
    const PlaceDistance same_sc = place_distance(a.of(SC), b.of(SC));
    const double other_sc = place_distance(a.of(SC), far.of(SC)).distance;
    MESSAGE("spectrum-range: turned " << same_sr << ", other place " << other_sr << "; scan-context: turned "
                                      << same_sc.distance << " (shift " << same_sc.shift << "), other place " << other_sc);
    // Cost of each descriptor per keyframe (wall time, the shared machine).
    const Descriptor lodestar = s.maker->descriptor.compute(frame.image);
    for (const PlaceDescriptorExtractor* e : {&s.maker->primary, &s.maker->secondary}) {
        const auto t0 = std::chrono::steady_clock::now();
        for (int i = 0; i < 5; ++i) (void)e->compute(frame.image, lodestar);
        const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / 5;
        MESSAGE(std::string(to_string(e->config().kind)) << ": " << ms << " ms per keyframe");
    }
    CHECK(same_sr < 0.3 * other_sr);
    CHECK(same_sc.distance < 0.5 * other_sc);
    // 123 deg counter-clockwise turn: the old sector s is the new sector s - 20.5, b shifted by ~40 of 60 matches a.
    CHECK(std::abs(same_sc.shift - 40) <= 1);
    CHECK(a.of(SR).key.size() == 52u);
    CHECK(a.of(SC).key.size() == 20u);
    CHECK(a.of(SC).context.size() == 20u * 60u);

    CHECK(test::error_of([&] { place_distance(a.keyframe.place, a.other); }).find("different kinds") != std::string::npos);
    CHECK(test::error_of([&] { s.maker->primary.compute(cv::Mat(10, 10, CV_8UC1), Descriptor{}); })
              .find("not CV_8UC1") != std::string::npos);
    CHECK(parse_place_descriptor_kind("scan-context") == PlaceDescriptorKind::ScanContext);
    CHECK(test::error_of([] { parse_place_descriptor_kind("sift"); }).find("unknown kind 'sift'") != std::string::npos);
}

TEST_CASE("place database: only keyframes far enough back are candidates; retrieval finds revisits among distractors") {
    const Scenario& s = scenario();
    PlaceDatabaseConfig config = s.maker->database_config;
    config.min_time_gap_s = 60.0;
    config.min_path_gap_m = 150.0;
    PlaceDatabase db(config);
    for (const auto& m : s.database) {
        const std::size_t i = db.add(m.keyframe);
        // Querying the newest keyframe: every candidate is at least 60 s and 150 m back.
        for (const PlaceCandidate& c : db.query(i)) {
            CHECK(db.keyframe(c.index).stamp_s <= db.keyframe(i).stamp_s - 60.0);
            CHECK(db.keyframe(c.index).path_m <= db.keyframe(i).path_m - 150.0);
        }
    }
    CHECK(db.searchable() < db.size());  // the recent keyframes are not in the tree
    // An older keyframe as the query sees only what is far enough back from it, although more is in the tree.
    for (const PlaceCandidate& c : db.query(12)) CHECK(db.keyframe(c.index).path_m <= db.keyframe(12).path_m - 150.0);

    const RetrievalScores r = retrieval_scores(PlaceDescriptorConfig{}.kind);
    MESSAGE(std::string(to_string(PlaceDescriptorConfig{}.kind)) << " retrieval: top-1 " << r.top1 << ", top-5 " << r.top5 << " of " << r.revisits
                                               << " revisits; recall at 100 % precision " << r.recall_at_full_precision
                                               << ", max F1 " << r.max_f1 << " (" << r.distractors << " distractors)");
    CHECK(r.revisits >= 38);  // 40 queries in the database's stretch, the last ones beyond 35 m of a keyframe
    CHECK(r.distractors == 30);
    CHECK(r.top5 >= 0.9);
    CHECK(r.top1 >= 0.7);

    // Bad input.
    PlaceKeyframe bad = s.database.front().keyframe;
    bad.place = s.database.front().other;
    CHECK(test::error_of([&] { db.add(bad); }).find("another kind or size") != std::string::npos);
    PlaceKeyframe old = s.database.front().keyframe;
    CHECK(test::error_of([&] { db.add(old); }).find("older than the previous") != std::string::npos);
}

TEST_CASE("loop verification: a true revisit is accepted with its relative pose, from any heading") {
    const Scenario& s = scenario();
    const LoopVerifier verifier = s.maker->verifier();
    int checked = 0;
    for (std::size_t qi = 0; qi < s.queries.size() && checked < 4; qi += 5) {
        const Query& q = s.queries[qi];
        if (q.kind != "revisit") continue;
        // The keyframe at or before the revisit's frame: 2 or 6 frames (15 to 50 m) away.
        const std::size_t ci = static_cast<std::size_t>((q.made.keyframe.seq - 1000 - 2) / 8);
        const PlaceKeyframe& c = s.database[ci].keyframe;
        const LoopVerification v = verifier.verify(q.made.keyframe, c);
        const Pose2 truth = s.database_truth[ci].inverse() * q.truth;
        INFO("query " << q.made.keyframe.seq << " vs keyframe " << c.seq << ": " << v.reason << "; truth (" << truth.x
                      << ", " << truth.y << ", " << rad_to_deg(truth.yaw) << " deg), estimate (" << v.T_candidate_query.x
                      << ", " << v.T_candidate_query.y << ", " << rad_to_deg(v.T_candidate_query.yaw) << " deg)");
        CHECK(v.passed());
        CHECK(std::hypot(truth.x - v.T_candidate_query.x, truth.y - v.T_candidate_query.y) < 2.0);
        CHECK(rad_to_deg(std::abs(wrap_angle(truth.yaw - v.T_candidate_query.yaw))) < 0.5);
        CHECK(rad_to_deg(std::abs(wrap_angle(truth.yaw - v.theta_L_rad))) < 1.5);  // the descriptor's rotation
        CHECK(v.inlier_fraction >= 0.6);
        CHECK(v.covariance.allFinite());
        CHECK(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(v.covariance).eigenvalues().minCoeff() > 0.0);
        ++checked;
    }
    CHECK(checked == 4);
}

TEST_CASE("loop verification: aliased places are rejected (identical piers, a uniform channel)") {
    const RadarMeta meta = test::square_meta(1024, 2.71);
    const KeyframeMaker maker(meta);
    auto keyframes_along = [&](const std::vector<Segment>& world, PlaceDatabase& db) {
        // A single pass along the channel, a keyframe every 50 m: it never comes back.
        for (int k = 0; k <= 24; ++k) {
            const Pose2 T{50.0 * k, 0.0, 0.05 * std::sin(k)};
            db.add(maker.make(render_lines(world, meta, T, 10 + k), k, 12.5 * k, 50.0 * k, T).keyframe);
        }
    };
    SUBCASE("identical piers every 150 m") {
        const std::vector<Segment> world = channel_world(true);
        PlaceDatabase db(maker.database_config);
        keyframes_along(world, db);
        const Pose2 T_query{1500.0, 0.0, 0.3};  // a place never visited that looks like every 150 m before it
        const PlaceKeyframe query =
            maker.make(render_lines(world, meta, T_query, 99), 99, 12.5 * 30, 1500.0, T_query).keyframe;
        const std::vector<PlaceCandidate> candidates = db.query(query.place, query.stamp_s, query.path_m);
        REQUIRE(candidates.size() == 5u);
        int aliases = 0;
        for (const PlaceCandidate& c : candidates) aliases += std::fmod(1500.0 - db.keyframe(c.index).path_m, 150.0) == 0.0;
        MESSAGE(aliases << " of the 5 candidates are aliases (a multiple of 150 m back)");
        CHECK(aliases >= 2);

        // Default thresholds: no candidate accepted; the aliases register well and fail the drift bound.
        const LoopVerifier verifier = maker.verifier();
        int geometric_passes = 0;
        for (const LoopVerification& v : verifier.verify_candidates(db, query, 99, candidates)) {
            INFO(v.candidate_seq << ": " << v.reason);
            CHECK_FALSE(v.passed());
            geometric_passes += v.reason.find("exceeds the possible drift") != std::string::npos;
        }
        CHECK(geometric_passes >= 2);  // they would pass on geometry alone: the aliasing is real

        // Even with the drift bound off (a long voyage), the disagreeing candidates make the place ambiguous.
        LoopVerificationConfig no_drift_bound;
        no_drift_bound.max_correction_m = 1e5;
        const LoopVerifier lenient = maker.verifier(no_drift_bound);
        int ambiguous = 0;
        for (const LoopVerification& v : lenient.verify_candidates(db, query, 99, candidates)) {
            INFO(v.candidate_seq << ": " << v.reason);
            CHECK_FALSE(v.passed());
            ambiguous += v.reason.find("ambiguous") != std::string::npos;
        }
        CHECK(ambiguous >= 2);
    }
    SUBCASE("a uniform straight channel") {
        const std::vector<Segment> world = channel_world(false);
        const Pose2 T_a{0.0, 0.0, 0.0}, T_b{400.0, 0.0, 0.4};
        const PlaceKeyframe a = maker.make(render_lines(world, meta, T_a, 1), 1, 0.0, 0.0, T_a).keyframe;
        const PlaceKeyframe b = maker.make(render_lines(world, meta, T_b, 2), 2, 100.0, 400.0, T_b).keyframe;
        LoopVerificationConfig no_drift_bound;
        no_drift_bound.max_correction_m = 1e5;
        const LoopVerification v = maker.verifier(no_drift_bound).verify(b, a);
        INFO(v.reason);
        CHECK_FALSE(v.passed());
        // Symmetric under a half turn, so the descriptor rotation is ambiguous; and the registration could not fix
        // the along-channel translation (degenerate) if it got that far.
        CHECK((v.reason.find("rotation confidence") != std::string::npos ||
               v.reason.find("degenerate") != std::string::npos || v.reason.find("information ratio") != std::string::npos));
        // Given the true rotation, the registration finds the geometry degenerate.
        Submap target(1, maker.config.surface.radius_m);
        target.add(a.surface_points(), Pose2{});
        const RegistrationResult r =
            register_scan(b.surface_points(), target, Pose2{0.0, 0.0, 0.4}, maker.config.registration);
        CHECK_FALSE(r.success);
        CHECK(r.information_ratio < 0.05);
    }
}

TEST_CASE("place descriptor comparison on simulated revisits and distractors (docs/loop-closure.md)") {
    for (const int stride : {1, 2}) {
        CAPTURE(stride);
        const RetrievalScores sr = retrieval_scores(PlaceDescriptorKind::SpectrumRange, stride);
        const RetrievalScores sc = retrieval_scores(PlaceDescriptorKind::ScanContext, stride);
        const VerifiedScores vsr = verified_scores(PlaceDescriptorKind::SpectrumRange, stride);
        const VerifiedScores vsc = verified_scores(PlaceDescriptorKind::ScanContext, stride);
        auto line = [stride](const std::string& name, const RetrievalScores& r, const VerifiedScores& v) {
            MESSAGE("keyframe every " << 65 * stride << " m, " << name << ": " << r.revisits << " revisits, "
                                      << r.distractors << " distractors; top-1 " << r.top1 << ", top-5 " << r.top5
                                      << ", recall at 100 % precision " << r.recall_at_full_precision << ", max F1 "
                                      << r.max_f1 << ", margin " << r.margin << " | verified: " << v.accepted_right << " right, "
                                      << v.accepted_wrong << " false; max error " << v.max_translation_error_m
                                      << " m, " << v.max_rotation_error_deg << " deg; " << v.verify_ms / v.verified
                                      << " ms per verified candidate");
        };
        line("spectrum-range", sr, vsr);
        line("scan-context", sc, vsc);
        // Verification never accepts a false loop, whatever the descriptor.
        CHECK(vsr.accepted_wrong == 0);
        CHECK(vsc.accepted_wrong == 0);
        // The default is the better descriptor: at least as many verified loops, retrieval at least as good.
        const bool default_sr = PlaceDescriptorConfig{}.kind == PlaceDescriptorKind::SpectrumRange;
        const RetrievalScores& best = default_sr ? sr : sc;
        const RetrievalScores& other = default_sr ? sc : sr;
        const VerifiedScores& vbest = default_sr ? vsr : vsc;
        const VerifiedScores& vother = default_sr ? vsc : vsr;
        CHECK(vbest.accepted_right >= vother.accepted_right);
        CHECK(best.top5 >= other.top5);
        CHECK(best.recall_at_full_precision >= other.recall_at_full_precision);
        CHECK(best.margin > 1.0);
        if (stride == 1) CHECK(vbest.accepted_right >= vbest.revisits * 3 / 4);
    }
}

TEST_CASE("place database: memory per keyframe is bounded") {
    const Scenario& s = scenario();
    PlaceDatabase db(s.maker->database_config);
    std::size_t largest = 0;
    for (const auto& m : s.database) {
        largest = std::max(largest, m.keyframe.memory_bytes());
        CHECK(m.keyframe.surface.size() <= static_cast<std::size_t>(s.maker->database_config.max_surface_points));
        db.add(m.keyframe);
    }
    const double per_keyframe = static_cast<double>(db.memory_bytes()) / db.size();
    const double per_km = static_cast<double>(db.memory_bytes()) / (s.path_m / 1000.0);
    MESSAGE("place database: " << db.size() << " keyframes over " << s.path_m << " m: " << per_keyframe
                               << " bytes per keyframe (largest " << largest << "), " << per_km / 1e6
                               << " MB per km at a keyframe every ~" << s.path_m / (db.size() - 1) << " m");
    // The bound: descriptors plus max_surface_points compact points plus bookkeeping.
    // (Scan Context: 20 x 60 context bytes and a 20-float key; spectrum-range: 52 floats.)
    const std::size_t bound = sizeof(PlaceDescriptor) + 20 * 60 + 52 * 4 + 720 * 4 +
                              1500 * sizeof(CompactSurfacePoint) + sizeof(PlaceKeyframe);
    CHECK(largest <= bound);
}

TEST_CASE("loop closure chain on a simulated ferry route there and back: loops found, verified, drift removed") {
    // linear-inport out (frames 0, 6, ..., 156) and back (frames 159, 153, ..., 3, each image turned by a half
    // turn: the vessel steaming the route the other way, 25 m from the outbound keyframes, other clutter), a place
    // keyframe every ~50 m. The odometry between keyframes is the true motion with a systematic drift (heading
    // +0.1 deg per 100 m, scale 1.005), the kind that accumulates over a voyage.
    const Scenario& s = scenario();
    sim::ScenarioOptions o;
    o.scenario = "linear-inport";
    o.frames = 160;
    const sim::Simulator voyage(o);
    struct Leg {
        int frame;
        bool back;
    };
    std::vector<Leg> legs;
    for (int f = 0; f <= 156; f += 6) legs.push_back({f, false});
    for (int f = 159; f >= 3; f -= 6) legs.push_back({f, true});

    PlaceDatabase db(s.maker->database_config);
    const LoopVerifier verifier = s.maker->verifier();
    PoseGraph graph;
    std::vector<Pose2> truth, odometry;
    double path = 0.0, stamp = 0.0;
    int accepted = 0, wrong = 0, candidates = 0;
    for (std::size_t k = 0; k < legs.size(); ++k) {
        const sim::Simulator::Frame frame = voyage.render(legs[k].frame);
        const Pose2 T_true = legs[k].back ? frame.T_world_body * Pose2{0.0, 0.0, kPi} : frame.T_world_body;
        const cv::Mat image = legs[k].back ? turn_image(frame.image, s.meta, kPi) : frame.image;
        Pose2 T_odo = T_true;
        if (k > 0) {
            Pose2 step = truth.back().inverse() * T_true;
            const double length = step.distance();
            step.x *= 1.005;
            step.y *= 1.005;
            step.yaw = wrap_angle(step.yaw + deg_to_rad(0.1) * length / 100.0);
            T_odo = odometry.back() * step;
            path += length;
            stamp += 15.0 + length / 3.5;  // the turn at the far end takes time too
        }
        truth.push_back(T_true);
        odometry.push_back(T_odo);
        graph.add_node(k, T_odo);
        if (k > 0)
            graph.add_odometry(k - 1, k, odometry[k - 1].inverse() * T_odo,
                               Eigen::Vector3d(0.05 * 0.05, 0.05 * 0.05, std::pow(deg_to_rad(0.05), 2)).asDiagonal());
        const std::size_t q = db.add(s.maker->make(image, k, stamp, path, T_odo).keyframe);
        const std::vector<PlaceCandidate> c = db.query(q);
        candidates += static_cast<int>(c.size());
        for (const LoopVerification& v : verifier.verify_candidates(db, db.keyframe(q), q, c)) {
            if (!v.passed()) continue;
            const Pose2 t = truth[v.candidate_index].inverse() * T_true;
            const bool right = std::hypot(t.x - v.T_candidate_query.x, t.y - v.T_candidate_query.y) < 5.0 &&
                               std::abs(wrap_angle(t.yaw - v.T_candidate_query.yaw)) < deg_to_rad(2.0);
            ++accepted;
            wrong += right ? 0 : 1;
            graph.add_loop(v.candidate_index, q, v.T_candidate_query, v.covariance);
        }
    }
    const PoseGraphSolveReport report = graph.optimise();
    const std::vector<Pose2> optimised = graph.poses();
    auto rms = [&](const std::vector<Pose2>& a) {
        double sum = 0.0;
        for (std::size_t i = 0; i < a.size(); ++i) sum += (a[i].translation() - truth[i].translation()).squaredNorm();
        return std::sqrt(sum / a.size());
    };
    // The first node is the world frame of the odometry; the truth starts elsewhere: compare in the first
    // keyframe's frame.
    for (auto* t : {&truth, &odometry}) {
        const Pose2 origin_inv = (*t)[0].inverse();
        for (Pose2& p : *t) p = origin_inv * p;
    }
    std::vector<Pose2> optimised_local = optimised;
    {
        const Pose2 origin_inv = optimised[0].inverse();
        for (Pose2& p : optimised_local) p = origin_inv * p;
    }
    // Also after a least-squares planar rigid alignment to the truth (as the APE of `lodestar eval`).
    auto aligned_rms = [&](const std::vector<Pose2>& a) {
        Eigen::Vector2d ca = Eigen::Vector2d::Zero(), ct = Eigen::Vector2d::Zero();
        for (std::size_t i = 0; i < a.size(); ++i) {
            ca += a[i].translation();
            ct += truth[i].translation();
        }
        ca /= a.size();
        ct /= a.size();
        double dot = 0.0, cross = 0.0;
        for (std::size_t i = 0; i < a.size(); ++i) {
            const Eigen::Vector2d p = a[i].translation() - ca, q = truth[i].translation() - ct;
            dot += p.dot(q);
            cross += p.x() * q.y() - p.y() * q.x();
        }
        const double angle = std::atan2(cross, dot);
        const Eigen::Matrix2d R = Pose2{0.0, 0.0, angle}.rotation();
        double sum = 0.0;
        for (std::size_t i = 0; i < a.size(); ++i)
            sum += (R * (a[i].translation() - ca) + ct - truth[i].translation()).squaredNorm();
        return std::sqrt(sum / a.size());
    };
    const double before = rms(odometry), after = rms(optimised_local);
    const double before_aligned = aligned_rms(odometry), after_aligned = aligned_rms(optimised_local);
    MESSAGE(legs.size() << " keyframes over " << path << " m: " << candidates << " candidates, " << accepted
                        << " loops accepted (" << wrong << " wrong), " << report.loops_rejected
                        << " switched off by the pose graph; RMS position error " << before << " m -> " << after
                        << " m from the first keyframe, " << before_aligned << " m -> " << after_aligned
                        << " m after alignment");
    CHECK(wrong == 0);
    CHECK(accepted >= 10);  // most return keyframes close a loop
    CHECK(report.loops_rejected == 0);
    // The measure, the APE after alignment, falls to at most a third. Unaligned (from the first keyframe)
    // less: out and back along one route, the loops see the two legs' drift disagree and split it between them,
    // but not the heading error the outbound leg had already gathered where the return repeats it.
    CHECK(after_aligned < before_aligned / 3.0);
    CHECK(after < 0.5 * before);
}

TEST_CASE("registration covariance: from the information, floored, finite along unconstrained directions") {
    RegistrationResult r;
    r.information_length_m = 500.0;
    r.final_cost = 0.5 * 200.0 * 0.25;  // residual 0.5 m per unit weight over 200 weights
    r.information = Eigen::Vector3d(100.0, 100.0, 50.0).asDiagonal();
    const Eigen::Matrix3d c = registration_covariance(r, 0.0, 0.0);
    CHECK(c(0, 0) == doctest::Approx(0.25 / 100.0));
    // The third axis is u = L * theta: var(u) = sigma^2 / H_33, var(theta) = var(u) / L^2.
    CHECK(c(2, 2) == doctest::Approx(0.25 / (50.0 * 500.0 * 500.0)));
    const Eigen::Matrix3d floored = registration_covariance(r, 0.3, deg_to_rad(0.3));
    CHECK(floored(0, 0) == doctest::Approx(0.25 / 100.0 + 0.09));
    // A straight coast: nothing along it. Large but finite, and still positive definite.
    r.information = Eigen::Vector3d(100.0, 0.0, 50.0).asDiagonal();
    const Eigen::Matrix3d degenerate = registration_covariance(r, 0.3, deg_to_rad(0.3));
    CHECK(degenerate.allFinite());
    CHECK(degenerate(1, 1) >= 1e5);
    CHECK(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(degenerate).eigenvalues().minCoeff() > 0.0);

    // Verification of keyframes that cannot be compared is a rejection with its reason, never a crash.
    const Scenario& s = scenario();
    const LoopVerifier verifier = s.maker->verifier();
    PlaceKeyframe empty = s.database.front().keyframe;
    empty.surface.clear();
    CHECK(verifier.verify(empty, s.database.front().keyframe).reason == "too few surface points");
    PlaceKeyframe short_descriptor = s.database.front().keyframe;
    short_descriptor.rotation_descriptor.resize(10);
    CHECK(verifier.verify(short_descriptor, s.database.front().keyframe).reason ==
          "rotation descriptors of the wrong length");
    PlaceKeyframe sea = s.database.front().keyframe;
    std::fill(sea.rotation_descriptor.begin(), sea.rotation_descriptor.end(), 0.0f);
    CHECK(verifier.verify(sea, s.database.front().keyframe).reason.find("rotation confidence") != std::string::npos);
}
