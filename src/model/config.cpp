#include "model/config.hpp"

#include <fmt/format.h>

#include <stdexcept>

namespace lodestar {

Config preset_config(const std::string& name) {
    Config c;
    c.preset = name;
    if (name == "simulator") return c;
    if (name == "pohang") {
        // Pohang Canal Dataset: full revolutions (no overlap), low-RCS coastlines, k = 50 (paper Sec. V).
        c.features.k = 50;
        c.overlap.enabled = false;
        return c;
    }
    if (name == "oxford") {
        // Navtech CTS350-X polar scans converted to Cartesian: dense, continuous RCS; k-strongest like CFEAR.
        c.features.mode = FeatureMode::KStrongest;
        c.features.k = 40;
        c.features.kstrongest_z_min = 60;
        c.overlap.enabled = false;
        c.descriptor.enabled = true;
        // Dense FMCW speckle over 400 azimuths: the LodeStar correlation of consecutive Oxford scans is flat
        // (peak-to-side-lobe 1.09-1.54 on the sample), and a theta_L trusted at 1.3 was off by 0.8 deg, beyond
        // what the registration recovers at 165 m range; only a clear peak (>= 2) seeds the rotation.
        c.descriptor.min_confidence = 2.0;
        c.surface.intensity_offset = 60;
        c.registration.cost = CostType::PointToPoint;
        c.registration.submap_keyframes = 4;
        // A car at 4 Hz moves 1-2 m per scan: CFEAR's keyframe distance for this radar (16 px of the 0.32 m
        // Cartesian grid, 5.2 m, gave a rotation APE of 0.77 deg on the sample instead of 0.71).
        c.registration.keyframe_distance_m = 1.5;
        return c;
    }
    throw std::invalid_argument(fmt::format("unknown preset '{}' (expected simulator, pohang or oxford)", name));
}

Config resolve(const Config& config, const RadarMeta& meta) {
    Config c = config;
    const double px = meta.resolution_m_per_px;
    const double inscribed = meta.inscribed_range_m();
    auto fill = [](double& value, double automatic) {
        if (value <= 0.0) value = automatic;
    };
    fill(c.descriptor.min_range_m, 4.0 * px);
    fill(c.descriptor.max_range_m, inscribed);
    fill(c.descriptor.range_step_m, 1.0 * px);
    if (c.features.azimuth_bins <= 0)
        c.features.azimuth_bins = meta.spokes_per_revolution > 0 ? meta.spokes_per_revolution : 2048;
    fill(c.features.min_range_m, 8.0 * px);
    fill(c.features.max_range_m, inscribed);
    fill(c.surface.radius_m, 3.0 * px);
    fill(c.surface.min_spread_m, c.surface.radius_m / 100.0);
    fill(c.registration.loss_scale_m, 1.0 * px);
    fill(c.registration.association_radius_m, 2.0 * c.surface.radius_m);
    fill(c.registration.keyframe_distance_m, 16.0 * px);
    fill(c.registration.uncertain_prior_radius_m, c.registration.max_speed_m_s * 1.0);
    fill(c.pipeline.map_voxel_m, 2.0 * px);
    return c;
}

const char* to_string(FeatureMode mode) {
    switch (mode) {
        case FeatureMode::KStrongest: return "kstrongest";
        case FeatureMode::Contour: return "contour";
        case FeatureMode::KNearest: return "knearest";
        case FeatureMode::ContourKNearest: return "contour+knearest";
    }
    return "?";
}
const char* to_string(CostType cost) {
    switch (cost) {
        case CostType::PointToLine: return "p2l";
        case CostType::PointToPoint: return "p2p";
        case CostType::PointToDistribution: return "p2d";
    }
    return "?";
}
const char* to_string(LossType loss) {
    switch (loss) {
        case LossType::Cauchy: return "cauchy";
        case LossType::Huber: return "huber";
        case LossType::None: return "none";
    }
    return "?";
}
const char* to_string(SolverType solver) {
    switch (solver) {
        case SolverType::Ceres: return "ceres";
        case SolverType::CeresRobust: return "ceres-robust";
        case SolverType::GaussNewton: return "gauss-newton";
    }
    return "?";
}
const char* to_string(ContourRcs rcs) { return rcs == ContourRcs::High ? "high" : "low"; }

const char* to_string(PlaceDescriptorKind kind) {
    return kind == PlaceDescriptorKind::SpectrumRange ? "spectrum-range" : "scan-context";
}

PlaceDescriptorKind parse_place_descriptor_kind(const std::string& text) {
    if (text == "spectrum-range") return PlaceDescriptorKind::SpectrumRange;
    if (text == "scan-context") return PlaceDescriptorKind::ScanContext;
    throw std::invalid_argument("place descriptor: unknown kind '" + text + "' (spectrum-range|scan-context)");
}

FeatureMode parse_feature_mode(const std::string& t) {
    if (t == "kstrongest") return FeatureMode::KStrongest;
    if (t == "contour") return FeatureMode::Contour;
    if (t == "knearest") return FeatureMode::KNearest;
    if (t == "contour+knearest") return FeatureMode::ContourKNearest;
    throw std::invalid_argument(
        fmt::format("unknown feature mode '{}' (expected kstrongest, contour, knearest or contour+knearest)", t));
}
CostType parse_cost_type(const std::string& t) {
    if (t == "p2l") return CostType::PointToLine;
    if (t == "p2p") return CostType::PointToPoint;
    if (t == "p2d") return CostType::PointToDistribution;
    throw std::invalid_argument(fmt::format("unknown cost '{}' (expected p2l, p2p or p2d)", t));
}
LossType parse_loss_type(const std::string& t) {
    if (t == "cauchy") return LossType::Cauchy;
    if (t == "huber") return LossType::Huber;
    if (t == "none") return LossType::None;
    throw std::invalid_argument(fmt::format("unknown loss '{}' (expected cauchy, huber or none)", t));
}
SolverType parse_solver_type(const std::string& t) {
    if (t == "ceres") return SolverType::Ceres;
    if (t == "ceres-robust") return SolverType::CeresRobust;
    if (t == "gauss-newton") return SolverType::GaussNewton;
    throw std::invalid_argument(fmt::format("unknown solver '{}' (expected ceres, ceres-robust or gauss-newton)", t));
}
ContourRcs parse_contour_rcs(const std::string& t) {
    if (t == "high") return ContourRcs::High;
    if (t == "low") return ContourRcs::Low;
    throw std::invalid_argument(fmt::format("unknown contour_rcs '{}' (expected high or low)", t));
}

}  // namespace lodestar
