// impact/safe_speed.hpp: the approach speed to use with a table while the material is being learnt online.
//
// The rules (docs/table-format.md, "Material coordinates at run time"):
//   1. A material coordinate is never clamped into the table's range. An estimate outside the table means
//      the table does not cover this material: the speed is 0 (status out_of_range, source OutsideTable).
//   2. Before the estimate has converged, the speed is the one safe for EVERY material the table covers:
//      Table::lookup_min_over_materials (no prior, in particular not the centre of the ranges).
//   3. Once converged, the speed is the minimum over the estimate's 95 % interval box (Table::lookup_min):
//      no assumption that stiffer or more damped materials give lower speeds.
//   4. With the measured joint angles q every lookup is posture-checked (Table::lookup_checked).
// Axes named stiffness and damping take the interval; the other material axes (a discrete "material",
// "max_penetration") are always taken over their whole range. Allocation-free and noexcept.
#pragma once

#include <impact/rls.hpp>
#include <impact/table.hpp>

#include <cmath>
#include <cstddef>
#include <cstdint>

#include <impact/detail/fp_contract.hpp>

IMPACT_FP_CONTRACT_OFF_BEGIN
namespace impact {

/// Where a SafeSpeed answer comes from.
enum class SpeedSource : std::uint8_t {
  Estimate = 0,      // minimum over the converged estimate's 95 % box
  AllMaterials = 1,  // minimum over every material the table covers (estimate not converged, or none used)
  OutsideTable = 2,  // the converged estimate lies (partly) outside the table: 0 m/s
};

inline const char* to_string(SpeedSource s) noexcept {
  switch (s) {
    case SpeedSource::Estimate: return "estimate";
    case SpeedSource::AllMaterials: return "all_materials";
    case SpeedSource::OutsideTable: return "outside_table";
  }
  return "unknown";
}

struct SpeedAnswer {
  Result result;  // value 0 unless result.status is Ok
  SpeedSource source;
};

/// When an online estimate counts as converged.
struct ConvergenceRule {
  std::size_t min_samples = 200;     // samples in contact (0.2 s at 1 kHz)
  double max_rel_halfwidth_k = 0.1;  // 95 % half-width of k at most 10 % of k
  double max_rel_halfwidth_d = 0.5;  // of d: at most 50 % of |d| (or of the damping axis' width)
};

class SafeSpeed {
 public:
  explicit SafeSpeed(const Table& table, ConvergenceRule rule = {}) noexcept : table_(table), rule_(rule) {
    ax_k_ = table.axis_index("stiffness");
    ax_d_ = table.axis_index("damping");
    if (ax_k_ >= 0 && table.axes()[static_cast<std::size_t>(ax_k_)].kind != AxisKind::Regular) ax_k_ = -1;
    if (ax_d_ >= 0 && table.axes()[static_cast<std::size_t>(ax_d_)].kind != AxisKind::Regular) ax_d_ = -1;
  }

  /// Whether the table has a continuous stiffness or damping axis that an online estimate can narrow.
  bool uses_estimate() const noexcept { return ax_k_ >= 0 || ax_d_ >= 0; }

  /// Whether `rls` has converged by the rule.
  bool converged(const RecursiveLeastSquares& rls) const noexcept {
    const MaterialInterval iv = rls.interval95();
    if (!iv.valid || rls.count() < rule_.min_samples) return false;
    const double k = 0.5 * (iv.stiffness_lo + iv.stiffness_hi), hk = 0.5 * (iv.stiffness_hi - iv.stiffness_lo);
    const double d = 0.5 * (iv.damping_lo + iv.damping_hi), hd = 0.5 * (iv.damping_hi - iv.damping_lo);
    double d_scale = std::fabs(d);
    if (ax_d_ >= 0) {
      const Axis& a = table_.axes()[static_cast<std::size_t>(ax_d_)];
      d_scale = std::fmax(d_scale, a.max - a.min);
    }
    const bool k_ok = ax_k_ < 0 || hk <= rule_.max_rel_halfwidth_k * std::fabs(k);
    const bool d_ok = ax_d_ < 0 || hd <= rule_.max_rel_halfwidth_d * d_scale;
    return k_ok && d_ok;
  }

  /// The speed (m/s) at configuration x (table axis order; only the non-material coordinates are read),
  /// given the online estimator, and the measured joint angles q[0..n_q-1] (rad) or nullptr (then the
  /// lookups are not posture-checked: valid only at the table's own node postures).
  SpeedAnswer speed(const double* x, const RecursiveLeastSquares& rls, const double* q = nullptr,
                    std::size_t n_q = 0) const noexcept {
    if (!uses_estimate() || !converged(rls))
      return {table_.lookup_min_over_materials(x, q, n_q), SpeedSource::AllMaterials};
    const MaterialInterval iv = rls.interval95();
    double lo[Table::kMaxAxes], hi[Table::kMaxAxes];
    for (std::size_t a = 0; a < table_.dims(); ++a) {
      const Axis& ax = table_.axes()[a];
      const bool material = Table::is_material_axis(ax.name);
      lo[a] = material ? ax.min : x[a];
      hi[a] = material ? ax.max : x[a];
    }
    if (ax_k_ >= 0 && !narrow(ax_k_, iv.stiffness_lo, iv.stiffness_hi, lo, hi))
      return {{0.0f, Status::OutOfRange}, SpeedSource::OutsideTable};
    if (ax_d_ >= 0 && !narrow(ax_d_, iv.damping_lo, iv.damping_hi, lo, hi))
      return {{0.0f, Status::OutOfRange}, SpeedSource::OutsideTable};
    return {table_.lookup_min(lo, hi, q, n_q), SpeedSource::Estimate};
  }

 private:
  // The axis' range becomes [l, h] if that lies inside the table's range; false (outside) otherwise.
  bool narrow(int axis, double l, double h, double* lo, double* hi) const noexcept {
    const Axis& a = table_.axes()[static_cast<std::size_t>(axis)];
    if (!(l >= a.min && h <= a.max && l <= h)) return false;  // NaN fails too
    lo[axis] = l;
    hi[axis] = h;
    return true;
  }

  const Table& table_;
  ConvergenceRule rule_;
  int ax_k_ = -1, ax_d_ = -1;
};

}  // namespace impact

IMPACT_FP_CONTRACT_OFF_END
