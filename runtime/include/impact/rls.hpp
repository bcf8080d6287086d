// impact/rls.hpp: recursive least squares for a Kelvin-Voigt contact, f = k z + d zd.
//
// Paper eqs. 20-22 (Dehio & Kheddar 2021): with the deformation state
// s = [z, zd] (m, m/s) and the contact-force magnitude f (N), accumulate
//   (S S^T)_i = (S S^T)_{i-1} + s_i s_i^T          (20)
//   (F S^T)_i = (F S^T)_{i-1} + f_i s_i^T          (21)
// and estimate
//   [k, d] = (F S^T)_i ((S S^T)_i + lambda I)^-1   (22, with the regularisation of the model conventions)
// The state is two 2-vectors' worth of numbers: constant memory, no allocation,
// no exceptions; suitable for a 1 kHz loop. With forgetting = 1 (the default)
// the estimate equals the batch regularised least squares over all samples.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>

#include <impact/detail/fp_contract.hpp>

IMPACT_FP_CONTRACT_OFF_BEGIN
namespace impact {

struct MaterialEstimate {
  double stiffness;  // k, N/m
  double damping;    // d, N s/m
  bool valid;        // false until (S S^T + lambda I) is well conditioned
};

/// 95 % confidence interval of the estimate: k in [stiffness_lo, stiffness_hi], d in [damping_lo, damping_hi].
/// From the residuals of the fit (white-noise model): +-1.96 standard errors, sigma^2 = SSE / (n - 2),
/// Cov = sigma^2 (S S^T + lambda I)^-1. It covers measurement noise only, not a model error (for example
/// a penetration measured from the contact detection instead of the true surface).
struct MaterialInterval {
  double stiffness_lo, stiffness_hi;  // N/m
  double damping_lo, damping_hi;      // N s/m
  bool valid;                         // false until estimate() is valid and more than 3 samples are in
};

class RecursiveLeastSquares {
 public:
  /// `lambda`: Tikhonov regularisation added to the diagonal of S S^T (units of z^2 and zd^2:
  /// keep it far below the accumulated sums, e.g. 1e-12). `forgetting` in (0, 1]: 1 keeps every
  /// sample with equal weight (the paper); below 1 old samples fade (for slowly changing materials).
  explicit RecursiveLeastSquares(double lambda = 0.0, double forgetting = 1.0) noexcept
      : lambda_(lambda >= 0.0 && std::isfinite(lambda) ? lambda : 0.0),
        forgetting_(forgetting > 0.0 && forgetting <= 1.0 ? forgetting : 1.0) {}

  void reset() noexcept {
    ss_ = {0.0, 0.0, 0.0};
    fs_ = {0.0, 0.0};
    ff_ = 0.0;
    weight_ = 0.0;
    count_ = 0;
  }

  /// Add one sample in contact: penetration z (m), its rate zd (m/s), force magnitude f (N).
  /// Non-finite samples are ignored (returns false).
  bool add(double z, double zd, double f) noexcept {
    if (!std::isfinite(z) || !std::isfinite(zd) || !std::isfinite(f)) return false;
    const double r = forgetting_;
    ss_[0] = r * ss_[0] + z * z;    // (20): [z z, z zd; zd z, zd zd], symmetric
    ss_[1] = r * ss_[1] + z * zd;
    ss_[2] = r * ss_[2] + zd * zd;
    fs_[0] = r * fs_[0] + f * z;    // (21): [f z, f zd]
    fs_[1] = r * fs_[1] + f * zd;
    ff_ = r * ff_ + f * f;          // for the residual sum of squares (interval95)
    weight_ = r * weight_ + 1.0;    // effective sample count
    ++count_;
    return true;
  }

  /// Current estimate (22). Invalid (k = d = 0) while the regularised 2x2 system is singular.
  MaterialEstimate estimate() const noexcept {
    const double a = ss_[0] + lambda_, b = ss_[1], c = ss_[2] + lambda_;
    const double det = a * c - b * b;
    // relative conditioning test: det small against the diagonal product means z and zd are collinear
    if (!(det > 1e-12 * a * c) || !(a > 0.0) || !(c > 0.0)) return {0.0, 0.0, false};
    const double k = (fs_[0] * c - fs_[1] * b) / det;
    const double d = (fs_[1] * a - fs_[0] * b) / det;
    if (!std::isfinite(k) || !std::isfinite(d)) return {0.0, 0.0, false};
    return {k, d, true};
  }

  /// 95 % interval of the current estimate (see MaterialInterval). No allocation, no exception.
  MaterialInterval interval95() const noexcept {
    const MaterialEstimate e = estimate();
    if (!e.valid || !(weight_ > 3.0)) return {0.0, 0.0, 0.0, 0.0, false};
    const double k = e.stiffness, d = e.damping;
    // SSE = sum (f - k z - d zd)^2 expanded over the accumulated sums
    double sse = ff_ - 2.0 * (k * fs_[0] + d * fs_[1]) + k * k * ss_[0] + 2.0 * k * d * ss_[1] + d * d * ss_[2];
    if (!(sse > 0.0)) sse = 0.0;  // rounding of an exact fit
    const double s2 = sse / (weight_ - 2.0);
    const double a = ss_[0] + lambda_, b = ss_[1], c = ss_[2] + lambda_;
    const double det = a * c - b * b;
    const double hk = 1.96 * std::sqrt(s2 * c / det), hd = 1.96 * std::sqrt(s2 * a / det);
    if (!std::isfinite(hk) || !std::isfinite(hd)) return {0.0, 0.0, 0.0, 0.0, false};
    return {k - hk, k + hk, d - hd, d + hd, true};
  }

  std::size_t count() const noexcept { return count_; }
  /// (S S^T) as [zz, z zd, zd zd] and (F S^T) as [f z, f zd].
  const std::array<double, 3>& ss() const noexcept { return ss_; }
  const std::array<double, 2>& fs() const noexcept { return fs_; }

 private:
  double lambda_;
  double forgetting_;
  std::array<double, 3> ss_{{0.0, 0.0, 0.0}};
  std::array<double, 2> fs_{{0.0, 0.0}};
  double ff_ = 0.0;
  double weight_ = 0.0;
  std::size_t count_ = 0;
};

}  // namespace impact

IMPACT_FP_CONTRACT_OFF_END
