#pragma once
// The LodeStar rotation of one frame (Eq. 2) as the odometry uses it: the correlation peak of the previous and
// the current descriptor, scaled from the time between the two acquisitions that it compares to the frame
// interval with the scan-skew correction (yaw_change_over_interval, descriptor.hpp), and judged.
//
// A full-revolution pair compares acquisitions one frame apart. A partial image (overlapping publication, Eq. 7)
// correlates only the azimuths refreshed since the previous image, and those were last acquired one revolution
// before, not one frame: the peak is the rotation over that acquisition span. The span is the mean over the
// compared bins of their acquisition times (measured or derived, stages/sweep_timing.hpp); without any bin
// times, one revolution (the rotation period) for a partial image and the frame interval for a full one.
#include <optional>
#include <utility>

#include "stages/descriptor.hpp"

namespace lodestar {

struct LodestarRotation {
    /// The rotation over the frame interval, with the correlation's confidence and the verdict (reported).
    RotationEstimate estimate;
    /// The rotation prior the odometry uses (`OdometryInput::theta_L_rad`); empty when not valid.
    std::optional<double> theta_L_rad;
    /// For a partial image with bin times: theta_L_rad is then the yaw change between these mean acquisition
    /// times of the compared azimuths (previous image, this image; `OdometryInput::theta_L_span_s`).
    std::optional<std::pair<double, double>> span_s;
    /// The mean acquisition times of the compared azimuths (previous image, this image) whenever both carry bin
    /// times, full revolutions included. For a full revolution theta_L_rad stays the yaw change over the frame
    /// interval; theta_L_rad (second - first) / dt is then the yaw change between these two times, which a
    /// changing yaw rate sets apart from the change between the stamps (`OdometryInput::theta_L_times_s`).
    std::optional<std::pair<double, double>> mean_times_s;
};

/// `curr` is the current frame's refreshed spectrum for a partial image, else its full spectrum; both carry their
/// stamps (and bin times where known). `rotation_period_s` 0 = unknown (no skew correction). Thread-safe.
LodestarRotation lodestar_rotation(const DescriptorCorrelator& correlator, const DescriptorSpectrum& prev,
                                   const DescriptorSpectrum& curr, double rotation_period_s,
                                   const DescriptorConfig& config);

}  // namespace lodestar
