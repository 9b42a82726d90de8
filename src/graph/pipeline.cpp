#include "graph/pipeline.hpp"

#include <fmt/format.h>
#include <oneapi/tbb/flow_graph.h>
#include <oneapi/tbb/info.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <exception>
#include <memory>
#include <mutex>
#include <optional>

#include "stages/descriptor.hpp"
#include "stages/features.hpp"
#include "stages/lodestar_rotation.hpp"
#include "stages/motion_compensation.hpp"
#include "stages/overlap.hpp"
#include "stages/place_descriptor.hpp"
#include "stages/surface_points.hpp"
#include "stages/sweep_timing.hpp"

namespace lodestar::graph {

namespace flow = oneapi::tbb::flow;
using Clock = std::chrono::steady_clock;

namespace {

/// Everything the parallel stages need for one image geometry, built once and shared read-only.
struct StageKit {
    RadarMeta meta;
    Config config;  ///< resolved against `meta`
    FeatureExtractor features;
    DescriptorExtractor descriptor;
    DescriptorCorrelator correlator;
    PixelSectorMap overlap_sectors;
    std::optional<PlaceDescriptorExtractor> place;  ///< when loop closure is on

    /// The lookup tables are built on `parallel`: the geometry's first frame waits for them in the ordered
    /// overlap stage, and so does every frame behind it (see perf/RESULTS.md, session 4), so every thread helps.
    StageKit(const RadarMeta& m, const Config& c, const ParallelFor& parallel)
        : meta(m),
          config(resolve(c, m)),
          features(m, config.features, parallel),
          descriptor(m, config.descriptor, parallel),
          correlator(config.descriptor.azimuth_bins, config.descriptor),
          overlap_sectors(m, config.overlap.sectors, parallel) {
        if (config.loop_closure.enabled) place.emplace(m, config.loop_closure.place);
    }
};

bool same_geometry(const RadarMeta& a, const RadarMeta& b) {
    return a.resolution_m_per_px == b.resolution_m_per_px && a.center_x_px == b.center_x_px &&
           a.center_y_px == b.center_y_px && a.image_size_px == b.image_size_px && a.contour_rcs == b.contour_rcs &&
           a.spokes_per_revolution == b.spokes_per_revolution;
}

/// One frame travelling through the graph. Parallel stages write disjoint fields.
struct FrameWork {
    std::uint64_t seq = 0;
    io::SourceFrame source;
    RadarFrame frame;  ///< its image moves to `image` after the decode
    /// The decoded pixels, never copied: read by the overlap stage (as this and, a frame later, as the previous
    /// image), the features and the descriptor; released by the last of them (std::shared_ptr's count, which
    /// ThreadSanitizer sees, orders the reads before the free).
    std::shared_ptr<const cv::Mat> image;
    std::shared_ptr<const StageKit> kit;
    StaleSectors stale;
    bool has_stale = false;
    PointCloud points;
    /// Oriented surface points of `points` as acquired (the registration de-skews them).
    std::optional<std::vector<SurfacePoint>> surface;
    std::optional<DescriptorSpectrum> spectrum;
    /// The descriptor restricted to the azimuths refreshed since the previous image (set when sectors are stale).
    std::optional<DescriptorSpectrum> refreshed_spectrum;
    std::string failure;           ///< empty while the frame is healthy
    std::string failure_category;  ///< counting key
    std::array<double, kStageCount> stage_seconds{};
    Clock::time_point admitted;
    std::shared_ptr<FrameOutcome> outcome;  ///< set by the registration
    // Loop closure (Config::loop_closure): the image and the LodeStar descriptor are kept to the place node.
    std::optional<Descriptor> lodestar_descriptor;
    bool place_keyframe = false;  ///< chosen by the registration node (path since the last place keyframe)
    double path_m = 0.0;          ///< odometry path up to this frame

    bool failed() const { return !failure.empty(); }
    void fail(std::string category, std::string message) {
        if (failed()) return;
        failure_category = std::move(category);
        failure = std::move(message);
    }
};
using WorkPtr = std::shared_ptr<FrameWork>;

/// Runs `body` on a healthy frame, timing it into `stage`; an exception marks the frame failed instead of
/// tearing down the graph.
template <typename Body>
void run_stage(FrameWork& w, Stage stage, const char* category, Body&& body) {
    if (w.failed()) return;
    const auto t0 = Clock::now();
    try {
        body();
    } catch (const std::exception& e) {
        w.fail(category, e.what());
    }
    w.stage_seconds[static_cast<int>(stage)] += std::chrono::duration<double>(Clock::now() - t0).count();
}

/// State that outlives the node bodies (the graph copies bodies).
struct PipelineState {
    io::FrameSource& source;
    const Config& config;
    const PipelineControl& control;
    PipelineStats stats;

    std::uint64_t next_seq = 0;
    std::exception_ptr source_error;
    std::atomic<int> in_flight{0};
    std::atomic<int> peak_in_flight{0};

    // Ordered overlap stage.
    std::shared_ptr<const StageKit> kit;
    std::shared_ptr<const cv::Mat> prev_image;
    RadarMeta prev_meta;      ///< geometry of prev_image
    AzimuthTimes prev_times;  ///< measured times of the previous image (empty when it had none)
    double prev_stamp_s = 0.0;
    RotationPeriodEstimator rotation_period;  ///< from the frame intervals, for metadata without a period
    bool has_prev = false;

    // Serial registration stage.
    std::unique_ptr<Odometry> odometry;
    std::optional<DescriptorSpectrum> prev_spectrum;
    // Place keyframe choice (in the registration node, in sequence order).
    std::optional<Pose2> prev_pose;
    double path_m = 0.0;
    std::optional<double> last_place_path_m;

    PipelineState(io::FrameSource& s, const Config& c, const PipelineControl& ctl)
        : source(s), config(c), control(ctl) {}

    std::shared_ptr<const StageKit> kit_for(const RadarMeta& meta, const ParallelFor& parallel) {
        if (!kit || !same_geometry(kit->meta, meta)) {
            kit = std::make_shared<const StageKit>(meta, config, parallel);
            if (!stats.config_resolved) {
                stats.effective_config = kit->config;
                stats.config_resolved = true;
            }
        }
        return kit;
    }
};

WorkPtr read_next(PipelineState& st, oneapi::tbb::flow_control& fc) {
    if (st.control.stop_requested && st.control.stop_requested->load()) {
        st.source.request_stop();
        fc.stop();
        return {};
    }
    const auto t0 = Clock::now();
    std::optional<io::SourceFrame> next;
    try {
        next = st.source.next();
    } catch (...) {
        st.source_error = std::current_exception();
        fc.stop();
        return {};
    }
    if (!next) {
        fc.stop();
        return {};
    }
    auto w = std::make_shared<FrameWork>();
    w->seq = st.next_seq++;
    w->source = std::move(*next);
    w->admitted = Clock::now();  // latency counts from the moment the source delivers the frame
    if (!w->source.error.empty())
        w->fail("source", fmt::format("{}: {}", w->source.origin, w->source.error));
    w->stage_seconds[static_cast<int>(Stage::Read)] = std::chrono::duration<double>(Clock::now() - t0).count();
    return w;
}

/// Counts a frame that passed admission; the peak is what the limiter really bounds.
void admit(PipelineState& st) {
    const int now = ++st.in_flight;
    int peak = st.peak_in_flight.load();
    while (now > peak && !st.peak_in_flight.compare_exchange_weak(peak, now)) {
    }
}

void decode(FrameWork& w) {
    // A frame that fails to decode keeps its stamp, number and origin: its pose (the motion model's) and its
    // report need them.
    const double stamp = w.source.stamp_s;
    const std::uint64_t source_index = w.source.source_index;
    std::string origin = w.source.origin;
    const std::optional<double> heading = w.source.heading_rad;
    run_stage(w, Stage::Decode, "decode", [&] { w.frame = io::decode_source_frame(std::move(w.source)); });
    if (w.failed()) {
        w.frame.stamp_s = stamp;
        w.frame.source_index = source_index;
        w.frame.origin = std::move(origin);
        w.frame.heading_rad = heading;
    }
    w.source = io::SourceFrame{};  // release the encoded bytes
    if (!w.failed()) w.image = std::make_shared<const cv::Mat>(std::move(w.frame.image));
    w.frame.image = cv::Mat{};
}

/// The loops of the serial stage (and of the lookup tables the ordered overlap stage builds for a new geometry)
/// in chunks on the threads of the current arena that are free (serial on one thread). Isolated: while it waits
/// for a chunk another thread took, the calling thread runs only chunks of its own loop, never an unrelated task
/// of the graph (a decode would hold up the one serial stage).
ParallelFor arena_parallel_for() {
    if (oneapi::tbb::this_task_arena::max_concurrency() <= 1) return ParallelFor{};
    return ParallelFor([](std::size_t chunks, const std::function<void(std::size_t)>& run_chunk) {
        oneapi::tbb::this_task_arena::isolate([&] {
            oneapi::tbb::parallel_for(std::size_t{0}, chunks, [&](std::size_t c) { run_chunk(c); });
        });
    });
}

/// Acquisition times for a frame whose source does not give them (stages/sweep_timing.hpp): from its stamp, the
/// rotation period (the metadata's, else estimated from the frame interval) and, for a partial image, the arc
/// refreshed since the previous image. Leaves the frame as it is when nothing is known (the first frame of a
/// radar without a rotation period).
void derive_sweep_timing(PipelineState& st, FrameWork& w) {
    RadarFrame& f = w.frame;
    const bool partial = w.has_stale && w.stale.count() > 0;
    double fraction = 1.0;
    if (partial)
        fraction = refreshed_fraction_from_evidence(w.stale)
                       .value_or(1.0 - static_cast<double>(w.stale.count()) / w.stale.sectors());
    double period = f.meta.rotation_period_s;
    if (!(period > 0.0) && st.has_prev) {
        st.rotation_period.add(f.stamp_s - st.prev_stamp_s, fraction);
        if (const auto estimate = st.rotation_period.period_s()) {
            period = *estimate;
            f.meta.rotation_period_s = period;  // the odometry de-skews and the LodeStar rescaling corrects skew
        }
    }
    if (!(period > 0.0)) return;
    double antenna_azimuth = 0.0;  // a full revolution: the seam at the bow (nothing says otherwise)
    if (partial && st.has_prev) {
        const double swept = std::clamp((f.stamp_s - st.prev_stamp_s) / period, 0.0, 1.0);
        antenna_azimuth = antenna_azimuth_from_refresh(w.stale, swept).value_or(0.0);
    }
    const int bins = f.meta.spokes_per_revolution > 0 ? f.meta.spokes_per_revolution : 2048;
    f.azimuth_times = derive_azimuth_times(bins, f.stamp_s, period, antenna_azimuth);
}

void eliminate_overlap(PipelineState& st, FrameWork& w) {
    run_stage(w, Stage::Overlap, "overlap", [&] {
        w.kit = st.kit_for(w.frame.meta, arena_parallel_for());
        const OverlapConfig& cfg = w.kit->config.overlap;
        const bool measured_times = !w.frame.azimuth_times.empty() && !w.frame.azimuth_times.derived;
        // After a geometry change (a radar's range step: another scale) the previous image is no reference:
        // its pixels are not this image's, so nothing is compared and the frame counts as wholly refreshed.
        if (cfg.enabled && st.has_prev && same_geometry(st.prev_meta, w.frame.meta)) {
            if (measured_times && !st.prev_times.empty())
                w.stale = stale_from_times(st.prev_times, w.frame.azimuth_times, cfg.sectors);
            else
                w.stale = detect_stale_sectors(*st.prev_image, *w.image, w.kit->overlap_sectors, cfg);
            w.has_stale = true;
        }
        // A second reference, not a copy: the last release may come from here or from the merge node, and
        // std::shared_ptr (not cv::Mat's own count, inside the uninstrumented libopencv_core) orders it.
        st.prev_image = w.image;
        st.prev_meta = w.frame.meta;
        st.prev_times = measured_times ? w.frame.azimuth_times : AzimuthTimes{};
        if (!measured_times) derive_sweep_timing(st, w);
        st.prev_stamp_s = w.frame.stamp_s;
        st.has_prev = true;
    });
}

void extract(FrameWork& w) {
    run_stage(w, Stage::Features, "features", [&] {
        w.points = w.kit->features.extract(*w.image, w.has_stale ? &w.stale : nullptr);
    });
    run_stage(w, Stage::SurfacePoints, "surface_points",
              [&] { w.surface = compute_surface_points(w.points, w.kit->config.surface); });
}

void describe(FrameWork& w) {
    run_stage(w, Stage::Descriptor, "descriptor", [&] {
        if (!w.kit->config.descriptor.enabled) return;
        const DescriptorCorrelator& correlator = w.kit->correlator;
        Descriptor descriptor = w.kit->descriptor.compute(*w.image);
        w.spectrum = correlator.spectrum(descriptor);
        w.spectrum->bin_times_s = descriptor_bin_times(descriptor.bins(), w.frame.azimuth_times);
        w.spectrum->stamp_s = w.frame.stamp_s;
        if (w.has_stale && w.stale.count() > 0) {
            // Overlapping publication (Eq. 7): only the refreshed bins measure the rotation since the last image.
            w.refreshed_spectrum = correlator.masked_spectrum(descriptor, refreshed_bins(descriptor.bins(), w.stale));
            w.refreshed_spectrum->bin_times_s = w.spectrum->bin_times_s;
            w.refreshed_spectrum->stamp_s = w.frame.stamp_s;
        }
        if (w.kit->place) w.lodestar_descriptor = std::move(descriptor);
    });
}

/// The one serial algorithm: LodeStar correlation with the previous frame (Eq. 2) and registration.
OdometryOutput register_frame(PipelineState& st, FrameWork& w, std::optional<RotationEstimate>& lodestar) {
    OdometryOutput out;
    run_stage(w, Stage::Registration, "registration", [&] {
        if (!st.odometry) {
            st.odometry = std::make_unique<Odometry>(w.kit->config);
            st.odometry->set_parallel_for(arena_parallel_for());
        }
        OdometryInput in;
        in.seq = w.seq;
        in.stamp_s = w.frame.stamp_s;
        in.points = std::move(w.points);
        in.surface_body = std::move(w.surface);
        in.want_map_points = false;  // made in parallel after the registration (map_points)
        in.azimuth_times = w.frame.azimuth_times;
        in.meta = w.frame.meta;
        if (w.has_stale && w.stale.sectors() > 0)
            in.refreshed_fraction = 1.0 - static_cast<double>(w.stale.count()) / w.stale.sectors();
        if (w.spectrum && st.prev_spectrum) {
            const DescriptorSpectrum& curr = w.refreshed_spectrum ? *w.refreshed_spectrum : *w.spectrum;
            const LodestarRotation r = lodestar_rotation(w.kit->correlator, *st.prev_spectrum, curr,
                                                         w.frame.meta.rotation_period_s, w.kit->config.descriptor);
            lodestar = r.estimate;
            in.theta_L_rad = r.theta_L_rad;
            in.theta_L_span_s = r.span_s;
            in.theta_L_times_s = r.mean_times_s;
        }
        if (w.spectrum) st.prev_spectrum = std::move(w.spectrum);
        out = st.odometry->process(in);
        w.points = std::move(in.points);
    });
    if (w.failed()) {
        const double stamp = w.frame.stamp_s != 0.0 ? w.frame.stamp_s : w.source.stamp_s;
        if (st.odometry) {
            out = st.odometry->skip(w.seq, stamp, w.failure);
        } else {
            out = OdometryOutput{};
            out.seq = w.seq;
            out.stamp_s = stamp;
            out.status = OdometryOutput::Status::Failed;
            out.message = w.failure;
        }
    }
    return out;
}

/// Loop closure, in the registration node (sequence order, cheap): the odometry path, and whether this frame is a
/// place keyframe (a registered frame LoopClosureConfig::keyframe_spacing_m along the path from the last one).
void choose_place_keyframe(PipelineState& st, FrameWork& w, const OdometryOutput& out) {
    if (!w.kit || !w.kit->place) return;
    const Pose2& T = out.T_world_body;
    if (st.prev_pose) st.path_m += (T.translation() - st.prev_pose->translation()).norm();
    st.prev_pose = T;
    w.path_m = st.path_m;
    const bool registered = out.status == OdometryOutput::Status::Ok || out.status == OdometryOutput::Status::FirstFrame;
    if (w.failed() || !registered || !w.image || w.image->empty() || w.points.empty()) return;
    // A sweep the odometry could not de-skew (the first frame: no velocity yet) is skewed by up to the distance
    // travelled in one revolution; a loop to it would be off by that much along track. Not a place keyframe.
    const bool timing_known = !w.frame.azimuth_times.empty() || w.frame.meta.rotation_period_s > 0.0;
    if (w.kit->config.registration.motion_compensation && timing_known && !out.deskew_velocity) return;
    if (st.last_place_path_m && st.path_m - *st.last_place_path_m < w.kit->config.loop_closure.keyframe_spacing_m)
        return;
    w.place_keyframe = true;
    st.last_place_path_m = st.path_m;
}

/// The place descriptor and what loop closure keeps of a place keyframe (parallel; docs/loop-closure.md).
/// An open-sea keyframe (too few returns) is not kept.
void describe_place(FrameWork& w, FrameOutcome& o) {
    if (!w.place_keyframe || w.failed()) return;
    const auto t0 = Clock::now();
    try {
        const StageKit& kit = *w.kit;
        if (!w.lodestar_descriptor) w.lodestar_descriptor = kit.descriptor.compute(*w.image);
        PlaceDescriptor place = kit.place->compute(*w.image, *w.lodestar_descriptor);
        if (place.return_fraction >= kit.config.loop_closure.min_return_fraction) {
            // De-skewed as the odometry did (to the body frame at the stamp): a sweep is acquired over a
            // revolution, and two visits with opposite headings would otherwise disagree by the distance travelled
            // in one.
            std::vector<SurfacePoint> surface = compute_surface_points(w.points, kit.config.surface);
            if (o.odometry.deskew_velocity)
                surface = compensate_motion(surface, w.frame.azimuth_times, w.frame.meta, o.odometry.stamp_s,
                                            *o.odometry.deskew_velocity);
            o.place_keyframe = std::make_shared<PlaceKeyframe>(
                make_place_keyframe(w.seq, o.odometry.stamp_s, w.path_m, o.odometry.T_world_body, std::move(place),
                                    *w.lodestar_descriptor, surface, kit.config.loop_closure.database));
        }
    } catch (const std::exception&) {
        // Not a frame failure: the frame's pose stands; the place is simply not kept.
        o.place_keyframe.reset();
    }
    o.place_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
}

/// The loop-closure node's body: the next place keyframe, in sequence order. An error stops the loop closure
/// (recorded in the report), never the odometry.
void close_loops(PipelineState& st, LoopClosureRun& run, std::shared_ptr<PlaceKeyframe> keyframe) {
    if (!run.error.empty()) return;
    try {
        if (!run.loop_closure) {
            const Config& c = st.stats.effective_config;  // resolved before the first frame reached the sink
            run.loop_closure =
                std::make_unique<LoopClosure>(c.loop_closure, c.registration, c.surface.radius_m);
        }
        run.loop_closure->add(std::move(*keyframe));
        ++run.place_keyframes;
    } catch (const std::exception& e) {
        run.error = fmt::format("loop closure stopped at frame {}: {}", keyframe->seq, e.what());
    }
}

}  // namespace

/// Priority of the registration node over the other nodes (which have none).
constexpr flow::node_priority_t kSerialStagePriority = 1;

PipelineStats run_pipeline(io::FrameSource& source, const Config& config, const PipelineControl& control) {
    const int threads = config.pipeline.threads > 0 ? config.pipeline.threads : oneapi::tbb::info::default_concurrency();
    const int max_in_flight = config.pipeline.max_frames_in_flight > 0 ? config.pipeline.max_frames_in_flight : 4 * threads;
    PipelineState st(source, config, control);
    st.stats.threads = threads;
    st.stats.max_frames_in_flight = max_in_flight;
    const auto t_start = Clock::now();

    oneapi::tbb::task_arena arena(threads);
    arena.execute([&] {
        flow::graph g;
        flow::input_node<WorkPtr> reader(g, [&st](oneapi::tbb::flow_control& fc) { return read_next(st, fc); });
        flow::limiter_node<WorkPtr, int> admission(g, static_cast<std::size_t>(max_in_flight));
        flow::function_node<WorkPtr, WorkPtr> decoder(g, flow::unlimited, [&st](WorkPtr w) {
            admit(st);
            decode(*w);
            return w;
        });
        auto by_seq = [](const WorkPtr& w) { return static_cast<std::size_t>(w->seq); };
        flow::sequencer_node<WorkPtr> decoded_in_order(g, by_seq);
        flow::function_node<WorkPtr, WorkPtr> overlap(g, flow::serial, [&st](WorkPtr w) {
            eliminate_overlap(st, *w);
            return w;
        });
        flow::function_node<WorkPtr, WorkPtr> features(g, flow::unlimited, [](WorkPtr w) {
            extract(*w);
            return w;
        });
        flow::function_node<WorkPtr, WorkPtr> descriptor(g, flow::unlimited, [](WorkPtr w) {
            describe(*w);
            return w;
        });
        flow::join_node<std::tuple<WorkPtr, WorkPtr>, flow::key_matching<std::size_t>> join(g, by_seq, by_seq);
        flow::function_node<std::tuple<WorkPtr, WorkPtr>, WorkPtr> merge(
            g, flow::unlimited, [](const std::tuple<WorkPtr, WorkPtr>& both) {
                WorkPtr w = std::get<0>(both);
                // Features and descriptor are done with the pixels; loop closure keeps them for the place descriptor.
                if (!w->kit || !w->kit->place) w->image.reset();
                return w;
            });
        flow::sequencer_node<WorkPtr> extracted_in_order(g, by_seq);
        // The one serial stage sets the throughput, so it runs at a high priority: a thread that becomes free
        // takes the next registration before any other ready task. Without it, the thread that finished a
        // registration went on down the chain (map points, output) or to a decode while the next frame waited
        // (perf/RESULTS.md, "Session 3").
        flow::function_node<WorkPtr, WorkPtr> registration(
            g, flow::serial, [&st](WorkPtr w) {
                auto outcome = std::make_shared<FrameOutcome>();
                std::optional<RotationEstimate> lodestar;
                outcome->odometry = register_frame(st, *w, lodestar);
                outcome->seq = w->seq;
                outcome->source_index = w->frame.source_index;
                outcome->stamp_s = outcome->odometry.stamp_s;
                outcome->origin = w->frame.origin.empty() ? w->source.origin : w->frame.origin;
                outcome->processed = !w->failed();
                outcome->skip_reason = w->failure;
                outcome->skip_category = w->failure_category;
                outcome->stale_sectors = w->has_stale ? w->stale.count() : 0;
                outcome->heading_rad = w->frame.heading_rad;
                if (lodestar) outcome->lodestar = LodestarReport{lodestar->theta_rad, lodestar->confidence, lodestar->valid};
                outcome->stage_seconds = w->stage_seconds;
                choose_place_keyframe(st, *w, outcome->odometry);
                w->outcome = std::move(outcome);
                return w;
            },
            kSerialStagePriority);
        // The frame's points in the world frame, for the map: in parallel, off the serial stage.
        flow::function_node<WorkPtr, std::shared_ptr<FrameOutcome>> map_points(g, flow::unlimited, [](WorkPtr w) {
            FrameOutcome& o = *w->outcome;
            describe_place(*w, o);
            w->image.reset();
            w->lodestar_descriptor.reset();
            run_stage(*w, Stage::MapPoints, "map_points", [&] {
                if (o.odometry.status == OdometryOutput::Status::Failed || w->points.empty()) return;
                OdometryInput in;
                in.stamp_s = w->frame.stamp_s;
                in.points = std::move(w->points);
                in.azimuth_times = w->frame.azimuth_times;
                in.meta = w->frame.meta;
                o.odometry.map_points_world = world_points(in, o.odometry);
            });
            o.stage_seconds = w->stage_seconds;
            o.latency_s = std::chrono::duration<double>(Clock::now() - w->admitted).count();
            return std::move(w->outcome);
        });
        auto outcome_seq = [](const std::shared_ptr<FrameOutcome>& o) { return static_cast<std::size_t>(o->seq); };
        flow::sequencer_node<std::shared_ptr<FrameOutcome>> outcomes_in_order(g, outcome_seq);
        // Loop closure: fed by the sink with the place keyframes, in sequence order (the sink is serial and ordered,
        // the node serial with a FIFO queue); nothing downstream waits for it, so the causal pose of every frame is
        // written at once. Its queue holds place keyframes only.
        std::shared_ptr<LoopClosureRun> loops;
        if (config.loop_closure.enabled) loops = std::make_shared<LoopClosureRun>();
        flow::function_node<std::shared_ptr<PlaceKeyframe>, flow::continue_msg> loop_closure(
            g, flow::serial, [&st, loops](std::shared_ptr<PlaceKeyframe> keyframe) {
                close_loops(st, *loops, std::move(keyframe));
                return flow::continue_msg{};
            });
        flow::function_node<std::shared_ptr<FrameOutcome>, int> sink(
            g, flow::serial, [&st, &loop_closure, loops](const std::shared_ptr<FrameOutcome>& o) {
                const auto t0 = Clock::now();
                if (st.control.on_frame) st.control.on_frame(*o);
                o->stage_seconds[static_cast<int>(Stage::Output)] =
                    std::chrono::duration<double>(Clock::now() - t0).count();
                ++st.stats.frames_read;
                if (o->processed) {
                    ++st.stats.frames_processed;
                } else {
                    ++st.stats.frames_skipped;
                    ++st.stats.skipped[o->skip_category.empty() ? "unknown" : o->skip_category];
                }
                for (int s = 0; s < kStageCount; ++s)
                    if (o->processed || o->stage_seconds[s] > 0) st.stats.stage_latency[s].add(o->stage_seconds[s]);
                st.stats.frame_latency.add(o->latency_s);
                if (loops) {
                    loops->place_seconds += o->place_seconds;
                    if (o->place_keyframe)
                        loop_closure.try_put(std::move(o->place_keyframe));
                    else if (o->place_seconds > 0.0)
                        ++loops->place_keyframes_skipped;
                }
                --st.in_flight;
                return 1;
            });

        flow::make_edge(reader, admission);
        flow::make_edge(admission, decoder);
        flow::make_edge(decoder, decoded_in_order);
        flow::make_edge(decoded_in_order, overlap);
        flow::make_edge(overlap, features);
        flow::make_edge(overlap, descriptor);
        flow::make_edge(features, flow::input_port<0>(join));
        flow::make_edge(descriptor, flow::input_port<1>(join));
        flow::make_edge(join, merge);
        flow::make_edge(merge, extracted_in_order);
        flow::make_edge(extracted_in_order, registration);
        flow::make_edge(registration, map_points);
        flow::make_edge(map_points, outcomes_in_order);
        flow::make_edge(outcomes_in_order, sink);
        flow::make_edge(sink, admission.decrementer());

        reader.activate();
        g.wait_for_all();
        if (loops) {
            if (loops->loop_closure && loops->error.empty()) {
                try {
                    loops->loop_closure->finish();
                } catch (const std::exception& e) {
                    loops->error = fmt::format("loop closure: final optimisation failed: {}", e.what());
                }
            }
            st.stats.loop_closure = loops;
        }
    });
    st.stats.wall_time_s = std::chrono::duration<double>(Clock::now() - t_start).count();
    st.stats.peak_frames_in_flight = st.peak_in_flight.load();
    st.stats.frames_received = st.next_seq;
    if (st.source_error) {
        // Frames before the fatal error were all processed and handed to the sink; the caller decides
        // whether to write outputs before reporting the error.
        try {
            std::rethrow_exception(st.source_error);
        } catch (const std::exception& e) {
            throw PipelineSourceError(e.what(), std::move(st.stats));
        }
    }
    return st.stats;
}

}  // namespace lodestar::graph
