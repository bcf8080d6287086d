// impact/table.hpp: header-only C++17 reader of impact safe-velocity tables.
//
// A table file (docs/table-format.md) is read into memory and verified once by
// Table::open(): magic, version, size, CRC-32, layout and contents. After that,
// Table::lookup() and Table::lookup_pose() allocate nothing, throw nothing and
// take no lock, so they may run inside a 1 kHz real-time control loop. Opening
// never throws either: every count is bounded by the file's size before anything
// is allocated, and an allocation failure is returned as OpenStatus::OutOfMemory.
//
// Bit-for-bit agreement with the Python reader (impact.tables.Table) needs
// IEEE float arithmetic without contraction: the headers turn contraction off for their own
// code (impact/detail/fp_contract.hpp), so no flag is needed; do not compile with -ffast-math,
// nor with clang's explicit -ffp-contract=fast (which overrides the headers' pragma).
#pragma once

#include <impact/detail/text.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <new>
#include <system_error>
#include <limits>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#if defined(__BYTE_ORDER__) && defined(__ORDER_LITTLE_ENDIAN__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "impact/table.hpp reads little-endian files with memcpy and needs a little-endian host"
#endif

#include <impact/detail/fp_contract.hpp>

IMPACT_FP_CONTRACT_OFF_BEGIN
namespace impact {

/// Status of a lookup (or of a grid node); the codes equal impact.tables.Status in Python.
enum class Status : std::uint8_t {
  Ok = 0,
  OutOfRange = 1,    // a continuous coordinate lies outside [min, max]
  BadIndex = 2,      // a discrete coordinate is not an integer in [0, count - 1]
  NotFinite = 3,     // a coordinate is NaN or infinite
  Unreachable = 4,   // node: inverse kinematics found no configuration
  Infeasible = 5,    // node: the planning problem has no feasible solution
  SolverFailed = 6,  // node: the solver failed
  NotComputed = 7,   // node: never computed
  NotOpen = 8,       // the Table is not open
  BadQuery = 9,      // the query does not fit the table (coordinate count, channel, no x/y/z axes)
  PostureMismatch = 10,     // lookup_checked: a measured joint angle is outside the certified posture tolerance
  PostureUnavailable = 11,  // lookup_checked on a table without posture data (built before posture certification)
};

inline const char* to_string(Status s) noexcept {
  switch (s) {
    case Status::Ok: return "ok";
    case Status::OutOfRange: return "out_of_range";
    case Status::BadIndex: return "bad_index";
    case Status::NotFinite: return "not_finite";
    case Status::Unreachable: return "unreachable";
    case Status::Infeasible: return "infeasible";
    case Status::SolverFailed: return "solver_failed";
    case Status::NotComputed: return "not_computed";
    case Status::NotOpen: return "not_open";
    case Status::BadQuery: return "bad_query";
    case Status::PostureMismatch: return "posture_mismatch";
    case Status::PostureUnavailable: return "posture_unavailable";
  }
  return "unknown";
}

/// Why Table::open() refused a file.
enum class OpenStatus : std::uint8_t {
  Ok = 0,
  IoError,       // the file cannot be read
  Truncated,     // shorter than its header says (or than a header)
  BadMagic,      // not an impact table
  BadVersion,    // a format version this reader does not read
  SizeMismatch,  // longer than its header says
  BadChecksum,   // CRC-32 mismatch: corrupted
  BadLayout,     // header records inconsistent
  BadData,       // contents break a rule (status codes, non-finite or negative v_safe, ...)
  OutOfMemory,   // the table does not fit in memory
};

inline const char* to_string(OpenStatus s) noexcept {
  switch (s) {
    case OpenStatus::Ok: return "ok";
    case OpenStatus::IoError: return "io_error";
    case OpenStatus::Truncated: return "truncated";
    case OpenStatus::BadMagic: return "bad_magic";
    case OpenStatus::BadVersion: return "bad_version";
    case OpenStatus::SizeMismatch: return "size_mismatch";
    case OpenStatus::BadChecksum: return "bad_checksum";
    case OpenStatus::BadLayout: return "bad_layout";
    case OpenStatus::BadData: return "bad_data";
    case OpenStatus::OutOfMemory: return "out_of_memory";
  }
  return "unknown";
}

enum class AxisKind : std::uint8_t { Regular = 0, Discrete = 1 };
enum class DType : std::uint8_t { Float32 = 1, UInt8 = 2 };

struct Axis {
  std::string name;
  std::string unit;
  AxisKind kind = AxisKind::Regular;
  std::uint32_t count = 0;
  double min = 0.0;
  double max = 0.0;
  std::vector<std::string> labels;  // discrete axes only
};

struct Channel {
  std::string name;
  std::string unit;
  DType dtype = DType::Float32;
  std::uint64_t offset = 0;  // byte offset of the block in the file
  std::uint64_t nbytes = 0;
};

/// A lookup answer: value 0 unless status is Ok.
struct Result {
  float value;
  Status status;
  bool ok() const noexcept { return status == Status::Ok; }
};

namespace detail {

// CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320), the same as zlib.crc32. `c` is the running
// register: start from 0xFFFFFFFF, and xor the end result with 0xFFFFFFFF (crc32() does both).
inline std::uint32_t crc32_update(std::uint32_t c, const std::uint8_t* data, std::size_t n) noexcept {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t r = i;
      for (int k = 0; k < 8; ++k) r = (r & 1u) ? 0xEDB88320u ^ (r >> 1) : r >> 1;
      t[i] = r;
    }
    return t;
  }();
  for (std::size_t i = 0; i < n; ++i) c = table[(c ^ data[i]) & 0xFFu] ^ (c >> 8);
  return c;
}

inline std::uint32_t crc32(const std::uint8_t* data, std::size_t n) noexcept {
  return crc32_update(0xFFFFFFFFu, data, n) ^ 0xFFFFFFFFu;
}

template <typename T>
inline T load(const std::uint8_t* p) noexcept {  // little-endian hosts (x86-64, aarch64)
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

// Bounded reader of the header region.
struct Cursor {
  const std::uint8_t* data;
  std::size_t pos;
  std::size_t end;
  bool ok = true;

  bool take(std::size_t n, const std::uint8_t** out) {
    if (!ok || n > end - pos) { ok = false; return false; }
    *out = data + pos;
    pos += n;
    return true;
  }
  template <typename T>
  T get() {
    const std::uint8_t* p = nullptr;
    if (!take(sizeof(T), &p)) return T{};
    return load<T>(p);
  }
  std::string str() {
    const auto n = get<std::uint16_t>();
    const std::uint8_t* p = nullptr;
    if (!take(n, &p)) return {};
    return std::string(reinterpret_cast<const char*>(p), n);
  }
  void skip(std::size_t n) {
    const std::uint8_t* p = nullptr;
    take(n, &p);
  }
};

}  // namespace detail

class Table {
 public:
  static constexpr std::uint32_t kFormatVersion = 1;
  static constexpr std::size_t kMaxAxes = 8;
  static constexpr std::size_t kFixedHeader = 48;
  static constexpr std::size_t kAlign = 16;
  static constexpr std::uint32_t kMaxCount = std::uint32_t{1} << 30;  // nodes per axis (both readers)

  Table() = default;

  /// Read and verify a table file. On failure the Table stays closed and
  /// `message` (if given) says what was wrong. Never throws.
  OpenStatus open(const std::string& path, std::string* message = nullptr) noexcept {
    close();
    try {
      std::error_code ec;
      if (!std::filesystem::exists(path, ec))
        return fail(OpenStatus::IoError, path + " does not exist", message);
      if (!std::filesystem::is_regular_file(path, ec))
        return fail(OpenStatus::IoError, path + " is not a readable file", message);
      const auto size = std::filesystem::file_size(path, ec);
      if (ec) return fail(OpenStatus::IoError, "cannot read " + path + ": " + ec.message(), message);
      std::ifstream in(path, std::ios::binary);
      if (!in) return fail(OpenStatus::IoError, "cannot open " + path, message);
      std::vector<std::uint8_t> bytes(static_cast<std::size_t>(size));
      if (size > 0 && !in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(size)))
        return fail(OpenStatus::IoError, "cannot read " + path, message);
      return open_bytes(std::move(bytes), message, path);
    } catch (...) {  // std::bad_alloc (the file itself does not fit), or a failed message allocation
      close();
      return fail_quietly(OpenStatus::OutOfMemory, path, " does not fit in memory", message);
    }
  }

  /// Verify and adopt a table file's bytes (e.g. received over a network). Never throws:
  /// an allocation failure gives OpenStatus::OutOfMemory and leaves the table closed.
  OpenStatus open_bytes(std::vector<std::uint8_t> bytes, std::string* message = nullptr,
                        const std::string& source = "table") noexcept {
    try {
      Table t;
      const OpenStatus s = t.parse(std::move(bytes), source, message);
      if (s == OpenStatus::Ok) *this = std::move(t);
      else close();
      return s;
    } catch (...) {  // only std::bad_alloc can arise: every count was bounded by the size before allocating
      close();
      return fail_quietly(OpenStatus::OutOfMemory, source, " does not fit in memory", message);
    }
  }

  void close() noexcept { *this = Table(); }
  bool is_open() const noexcept { return open_; }

  const std::vector<Axis>& axes() const noexcept { return axes_; }
  const std::vector<Channel>& channels() const noexcept { return channels_; }
  /// The global metadata, UTF-8 JSON text (not parsed here).
  const std::string& metadata_json() const noexcept { return metadata_; }
  /// Certified margin (m/s) subtracted from interpolated v_safe.
  double margin() const noexcept { return margin_; }
  std::size_t dims() const noexcept { return axes_.size(); }
  std::uint32_t checksum() const noexcept { return checksum_; }

  int axis_index(std::string_view name) const noexcept {
    for (std::size_t i = 0; i < axes_.size(); ++i)
      if (axes_[i].name == name) return static_cast<int>(i);
    return -1;
  }
  int channel_index(std::string_view name) const noexcept {
    for (std::size_t i = 0; i < channels_.size(); ++i)
      if (channels_[i].name == name) return static_cast<int>(i);
    return -1;
  }
  /// Index of `label` (e.g. a material name) on a discrete axis, or -1.
  int label_index(int axis, std::string_view label) const noexcept {
    if (axis < 0 || static_cast<std::size_t>(axis) >= axes_.size()) return -1;
    const auto& labels = axes_[static_cast<std::size_t>(axis)].labels;
    for (std::size_t i = 0; i < labels.size(); ++i)
      if (labels[i] == label) return static_cast<int>(i);
    return -1;
  }
  /// Node values of a channel (float32 channels), C order over the axes.
  const std::vector<float>& float_channel(int channel) const noexcept { return values_[static_cast<std::size_t>(channel)]; }
  /// Node status codes.
  const std::vector<std::uint8_t>& node_status() const noexcept { return status_; }

  /// Conservative safe velocity (m/s) at x[0..dims()-1], in the table's axis order
  /// (discrete axes take the node index as a double). Valid only at the table's node postures:
  /// a robot uses lookup_checked() with its measured joint angles.
  Result lookup(const double* x) const noexcept { return lookup(x, v_safe_); }

  /// Interpolated value of a float32 channel (v_safe gets the margin and clamps).
  Result lookup(const double* x, int channel) const noexcept {
    if (!open_) return {0.0f, Status::NotOpen};
    if (channel < 0 || static_cast<std::size_t>(channel) >= channels_.size() ||
        channels_[static_cast<std::size_t>(channel)].dtype != DType::Float32)
      return {0.0f, Status::BadQuery};
    std::int64_t base = 0;
    float t[kMaxAxes];  // weights of the interpolated axes, in table order
    std::size_t m = 0;
    const std::uint8_t qstatus = locate(x, &base, t, &m);
    if (qstatus != 0) return {0.0f, static_cast<Status>(qstatus)};
    const std::uint8_t cell = cell_status_[static_cast<std::size_t>(base)];
    if (cell != 0) return {0.0f, static_cast<Status>(cell)};
    const float* v = values_[static_cast<std::size_t>(channel)].data() + base;
    return interpolate_at(v, t, m, channel == v_safe_);
  }

  /// Posture-checked lookup: the conservative safe velocity (m/s) at x, as lookup(x), returned only when
  /// the measured joint angles q[0..n_q-1] (rad, the robot's joint order, e.g. franka::RobotState::q) are
  /// within the table's certified posture tolerance of its node postures. This is the lookup a robot must
  /// use: a lookup without q is valid only at the table's own node postures (docs/tables.md, "Posture").
  ///
  /// For every joint i with a channel q_node_<i>, qhat_i = that channel interpolated at x (float32, the
  /// same operations as v_safe) and tol = the smallest posture_tolerance over the cell's corners; the
  /// answer is ok only if |q[i] - qhat_i| <= tol for all of them (joints in increasing order; the first
  /// failing one decides). Statuses: those of lookup(x) first; BadQuery when q is null or holds fewer than
  /// (largest checked joint + 1) angles; PostureUnavailable for a table without posture data; NotFinite
  /// for a NaN/inf angle; PostureMismatch outside the tolerance. The value is 0 unless the status is Ok.
  /// Same answers, bit for bit, as Python's Table.lookup_checked_one. No allocation, no exception.
  Result lookup_checked(const double* x, const double* q, std::size_t n_q) const noexcept {
    if (!open_) return {0.0f, Status::NotOpen};
    std::int64_t base = 0;
    float t[kMaxAxes];
    std::size_t m = 0;
    const std::uint8_t qstatus = locate(x, &base, t, &m);
    if (qstatus != 0) return {0.0f, static_cast<Status>(qstatus)};
    const std::uint8_t cell = cell_status_[static_cast<std::size_t>(base)];
    if (cell != 0) return {0.0f, static_cast<Status>(cell)};
    const Result r = interpolate_at(values_[static_cast<std::size_t>(v_safe_)].data() + base, t, m, true);
    if (posture_tol_ < 0) return {0.0f, Status::PostureUnavailable};
    if (q == nullptr || n_q < posture_min_nq_) return {0.0f, Status::BadQuery};
    const float* tol_v = values_[static_cast<std::size_t>(posture_tol_)].data() + base;
    float tol = tol_v[corner_offset_[0]];
    for (std::size_t b = 1; b < (std::size_t{1} << m); ++b) tol = std::min(tol, tol_v[corner_offset_[b]]);
    for (std::size_t k = 0; k < n_posture_; ++k) {
      const double qj = q[posture_joint_[k]];
      if (!std::isfinite(qj)) return {0.0f, Status::NotFinite};
      const float* v = values_[static_cast<std::size_t>(posture_channel_[k])].data() + base;
      const float qhat = interpolate_at(v, t, m, false).value;
      if (!(std::fabs(qj - static_cast<double>(qhat)) <= static_cast<double>(tol)))
        return {0.0f, Status::PostureMismatch};
    }
    return r;
  }

  /// Whether the table holds posture data (lookup_checked can answer ok).
  bool has_posture() const noexcept { return open_ && posture_tol_ >= 0; }

 private:
  // Query status of x, the flat index of its cell's lower corner and the weights of the interpolated axes.
  std::uint8_t locate(const double* x, std::int64_t* base_out, float* t, std::size_t* m_out) const noexcept {
    const std::size_t d = axes_.size();
    std::uint8_t qstatus = 0;
    std::int64_t base = 0;
    std::size_t m = 0;
    for (std::size_t a = 0; a < d; ++a) {
      const AxisInfo& ax = info_[a];
      const double xa = x[a];
      // NaN fails every comparison and +-inf fails one bound: both end in the else branches.
      if (ax.interpolated) {
        if (xa >= ax.lo && xa <= ax.hi) {
          const double u = (xa - ax.lo) / (ax.hi - ax.lo) * ax.last;  // ax.last = count - 1; u >= 0
          double i0 = static_cast<double>(static_cast<std::int64_t>(u));  // floor, as u >= 0
          if (i0 > ax.last - 1.0) i0 = ax.last - 1.0;
          t[m++] = static_cast<float>(u - i0);
          base += static_cast<std::int64_t>(i0) * ax.stride;
        } else {
          qstatus = std::max(qstatus, std::isfinite(xa) ? kOutOfRange : kNotFinite);
        }
      } else if (ax.discrete) {
        const std::int64_t i = xa >= 0.0 && xa <= ax.last ? static_cast<std::int64_t>(xa) : -1;
        if (i >= 0 && static_cast<double>(i) == xa)
          base += i * ax.stride;
        else
          qstatus = std::max(qstatus, std::isfinite(xa) ? kBadIndex : kNotFinite);
      } else if (!(xa == ax.lo)) {  // single-node regular axis
        qstatus = std::max(qstatus, std::isfinite(xa) ? kOutOfRange : kNotFinite);
      }
    }
    *base_out = base;
    *m_out = m;
    return qstatus;
  }

  Result interpolate_at(const float* v, const float* t, std::size_t m, bool conservative) const noexcept {
    switch (m) {
      case 0: return interpolate<0>(v, t, conservative);
      case 1: return interpolate<1>(v, t, conservative);
      case 2: return interpolate<2>(v, t, conservative);
      case 3: return interpolate<3>(v, t, conservative);
      case 4: return interpolate<4>(v, t, conservative);
      case 5: return interpolate<5>(v, t, conservative);
      case 6: return interpolate<6>(v, t, conservative);
      case 7: return interpolate<7>(v, t, conservative);
      default: return interpolate<8>(v, t, conservative);
    }
  }

 public:
  /// Lookup from libfranka's O_T_EE (column-major 4x4, translation at [12], [13], [14], m) filling
  /// the axes named x, y, z; `others` fills the remaining axes in table order (n_others of them,
  /// e.g. stiffness and damping estimated online, or a material index). The table's tool point must
  /// be the EE frame of O_T_EE. Not posture-checked: valid only at the table's node postures (a robot
  /// uses lookup_checked() with its measured joint angles).
  Result lookup_pose(const std::array<double, 16>& O_T_EE, const double* others = nullptr,
                     std::size_t n_others = 0) const noexcept {
    if (!open_) return {0.0f, Status::NotOpen};
    if (pose_axis_[0] < 0 || pose_axis_[1] < 0 || pose_axis_[2] < 0 || n_others + 3 != axes_.size() ||
        (n_others > 0 && others == nullptr))
      return {0.0f, Status::BadQuery};
    double q[kMaxAxes];
    std::size_t k = 0;
    for (std::size_t a = 0; a < axes_.size(); ++a) {
      if (static_cast<int>(a) == pose_axis_[0]) q[a] = O_T_EE[12];
      else if (static_cast<int>(a) == pose_axis_[1]) q[a] = O_T_EE[13];
      else if (static_cast<int>(a) == pose_axis_[2]) q[a] = O_T_EE[14];
      else q[a] = others[k++];
    }
    return lookup(q);
  }

  /// Axes that describe the material rather than the configuration (the builder's names): the discrete
  /// "material" axis of material files, and "stiffness", "damping", "max_penetration".
  static bool is_material_axis(std::string_view name) noexcept {
    return name == "material" || name == "stiffness" || name == "damping" || name == "max_penetration";
  }

  /// Largest number of points lookup_min() evaluates; a box holding more answers BadQuery.
  static constexpr std::size_t kMaxMinPoints = std::size_t{1} << 16;

  /// The smallest conservative safe velocity (m/s) over the box lo[a] <= x[a] <= hi[a] (table axis order;
  /// lo[a] == hi[a] fixes axis a; a discrete axis takes the node indices lo[a]..hi[a]). Use it for a
  /// material known only to lie in an interval (the estimate's 95 % box), or over the whole material
  /// range (lookup_min_over_materials). With q (n_q measured joint angles, rad) every point is looked up
  /// with lookup_checked, so the posture must match as well.
  ///
  /// The interpolant is multilinear in each cell, so its minimum over a box lies at a corner of the box's
  /// pieces: the points whose coordinates are, per axis, lo, hi and every node strictly between. All are
  /// looked up; the smallest value is returned, lowered by 1 ppm (float32 rounding between the points).
  /// Any point that is not ok (a bound outside the table, a node that is not ok, a posture mismatch)
  /// makes the answer not ok: a box is never answered from its good part only. lo > hi, or more than
  /// kMaxMinPoints points, is BadQuery. No allocation, no exception; cost: one lookup per point.
  Result lookup_min(const double* lo, const double* hi, const double* q = nullptr,
                    std::size_t n_q = 0) const noexcept {
    if (!open_) return {0.0f, Status::NotOpen};
    if (lo == nullptr || hi == nullptr) return {0.0f, Status::BadQuery};
    const std::size_t d = axes_.size();
    // Per axis: the number of points and, for regular axes, the first node strictly above lo.
    std::size_t count[kMaxAxes];
    std::uint32_t first_node[kMaxAxes];
    std::size_t total = 1;
    for (std::size_t a = 0; a < d; ++a) {
      const Axis& ax = axes_[a];
      const double l = lo[a], h = hi[a];
      if (!std::isfinite(l) || !std::isfinite(h)) return {0.0f, Status::NotFinite};
      if (l > h) return {0.0f, Status::BadQuery};
      first_node[a] = 0;
      if (l == h) {
        count[a] = 1;
      } else if (ax.kind == AxisKind::Discrete) {
        if (!(l >= 0.0 && h <= info_[a].last) || l != std::floor(l) || h != std::floor(h))
          return {0.0f, Status::BadIndex};
        count[a] = static_cast<std::size_t>(h - l) + 1;
      } else {
        if (!(l >= ax.min && h <= ax.max)) return {0.0f, Status::OutOfRange};  // a 1-node axis too
        std::uint32_t j = 0;
        while (j < ax.count && !(node_of(ax, j) > l)) ++j;
        std::uint32_t k = j;
        while (k < ax.count && node_of(ax, k) < h) ++k;
        first_node[a] = j;
        count[a] = 2 + (k - j);
      }
      total *= count[a];
      if (total > kMaxMinPoints) return {0.0f, Status::BadQuery};
    }
    std::size_t idx[kMaxAxes] = {};
    double x[kMaxAxes];
    float best = std::numeric_limits<float>::infinity();
    for (std::size_t n = 0; n < total; ++n) {
      for (std::size_t a = 0; a < d; ++a) {
        const std::size_t i = idx[a];
        if (count[a] == 1 || i == 0) x[a] = lo[a];
        else if (axes_[a].kind == AxisKind::Discrete) x[a] = lo[a] + static_cast<double>(i);
        else if (i + 1 == count[a]) x[a] = hi[a];
        else x[a] = node_of(axes_[a], first_node[a] + static_cast<std::uint32_t>(i - 1));
      }
      const Result r = q != nullptr ? lookup_checked(x, q, n_q) : lookup(x);
      if (!r.ok()) return {0.0f, r.status};
      best = std::min(best, r.value);
      for (std::size_t a = d; a-- > 0;) {  // odometer, last axis fastest
        if (++idx[a] < count[a]) break;
        idx[a] = 0;
      }
    }
    return {best - best * kRoundingSlack, Status::Ok};
  }

  /// The speed safe for every material the table covers at the configuration x: lookup_min() with the
  /// material axes (is_material_axis) spanning their whole range and the other axes fixed at x (the
  /// material coordinates in x are ignored). The speed to use before an online estimate has converged.
  Result lookup_min_over_materials(const double* x, const double* q = nullptr, std::size_t n_q = 0) const noexcept {
    if (!open_) return {0.0f, Status::NotOpen};
    if (x == nullptr) return {0.0f, Status::BadQuery};
    double lo[kMaxAxes], hi[kMaxAxes];
    for (std::size_t a = 0; a < axes_.size(); ++a) {
      const bool material = is_material_axis(axes_[a].name);
      lo[a] = material ? axes_[a].min : x[a];
      hi[a] = material ? axes_[a].max : x[a];
    }
    return lookup_min(lo, hi, q, n_q);
  }

 private:
  static constexpr float kRoundingSlack = 1e-6f;  // lookup_min: relative lowering for float32 rounding

  struct AxisInfo {
    double lo = 0.0, hi = 0.0, last = 0.0;  // last = count - 1
    std::int64_t stride = 0;
    bool discrete = false, interpolated = false;
  };

  static constexpr std::uint8_t kOutOfRange = static_cast<std::uint8_t>(Status::OutOfRange);
  static constexpr std::uint8_t kBadIndex = static_cast<std::uint8_t>(Status::BadIndex);
  static constexpr std::uint8_t kNotFinite = static_cast<std::uint8_t>(Status::NotFinite);

  // Multilinear interpolation over the M interpolated axes of the cell whose lower corner is v[0].
  // Corner b: bit (M-1-k) selects the upper node of interpolated axis k. The last axis is reduced
  // first: corner pairs (2j, 2j+1) differ along it. Same float32 operations as the Python reader.
  template <std::size_t M>
  Result interpolate(const float* v, const float* t, bool conservative) const noexcept {
    constexpr std::size_t N = std::size_t{1} << M;
    float c[N];
    for (std::size_t b = 0; b < N; ++b) c[b] = v[corner_offset_[b]];
    float cmax = c[0];
    for (std::size_t b = 1; b < N; ++b) cmax = std::max(cmax, c[b]);
    for (std::size_t k = M; k-- > 0;) {
      const std::size_t half = std::size_t{1} << k;
      const float tk = t[k];
      const float one_minus = 1.0f - tk;
      for (std::size_t j = 0; j < half; ++j) c[j] = one_minus * c[2 * j] + tk * c[2 * j + 1];
    }
    float value = c[0];
    if (conservative) {
      value = std::min(value, cmax) - margin32_;
      value = std::max(0.0f, value);
    }
    return {value, Status::Ok};
  }

  static OpenStatus fail(OpenStatus s, const std::string& text, std::string* message) {
    if (message) *message = text;
    return s;
  }
  // For the out-of-memory path: the message is best effort (its own allocation may fail too).
  static OpenStatus fail_quietly(OpenStatus s, const std::string& src, const char* text, std::string* message) noexcept {
    if (message) {
      try {
        *message = src + text;
      } catch (...) {
        message->clear();
      }
    }
    return s;
  }

  // Nodes of a regular axis as both readers compute them: min + (max - min) * j / (count - 1), the last exactly max.
  static double node_of(const Axis& a, std::uint32_t j) noexcept {
    if (j + 1 == a.count) return a.max;
    return a.min + ((a.max - a.min) * static_cast<double>(j)) / static_cast<double>(a.count - 1);
  }

  // Why a regular or discrete axis cannot be used, or nullptr. Regular axes with 2 or more nodes need a finite
  // width max - min (min = -1e308, max = 1e308 overflows it) and strictly increasing nodes.
  static const char* axis_problem(const Axis& a) noexcept {
    if (a.kind == AxisKind::Discrete)
      return a.min != 0.0 || a.max != static_cast<double>(a.count - 1) ? "a discrete range that is not 0..count-1"
                                                                       : nullptr;
    if (!std::isfinite(a.min) || !std::isfinite(a.max)) return "a bound that is not finite";
    if (a.count == 1) return a.min != a.max ? "1 node but min != max" : nullptr;
    if (!(a.min < a.max)) return "min >= max";
    if (!std::isfinite(a.max - a.min)) return "a width max - min that overflows to infinity";
    double previous = a.min;
    for (std::uint32_t j = 1; j < a.count; ++j) {
      const double x = node_of(a, j);
      if (!(x > previous)) return "nodes closer than the double resolution (degenerate spacing)";
      previous = x;
    }
    return nullptr;
  }

  // The file's length field (bytes 16-23) disagrees with its size: corrupt field, or a truncated / extended file?
  static OpenStatus length_mismatch(const std::uint8_t* p, std::size_t size, std::uint64_t file_len,
                                    const std::string& src, std::string* msg) {
    const std::string sizes = std::to_string(size) + " bytes, the header says " + std::to_string(file_len);
    // If the checksum matches once the length field says `size`, only that field is damaged.
    const std::uint64_t real = size;
    std::uint8_t field[8];
    std::memcpy(field, &real, 8);
    std::uint32_t c = detail::crc32_update(0xFFFFFFFFu, p, 16);
    c = detail::crc32_update(c, field, 8);
    c = detail::crc32_update(c, p + 24, size - 4 - 24) ^ 0xFFFFFFFFu;
    if (c == detail::load<std::uint32_t>(p + size - 4))
      return fail(OpenStatus::BadChecksum, src + ": the length field of the header is corrupt (the file has " + sizes +
                                               "; the checksum matches the real size); copy it again or rebuild it", msg);
    if (size < file_len)
      return fail(OpenStatus::Truncated, src + ": file is truncated or its length field is corrupt (" + sizes +
                                             "); copy it again or rebuild it", msg);
    return fail(OpenStatus::SizeMismatch, src + ": file has " + std::to_string(size - file_len) +
                                              " unexpected bytes after its end, or its length field is corrupt (" +
                                              sizes + "); copy it again or rebuild it", msg);
  }
  OpenStatus parse(std::vector<std::uint8_t> bytes, const std::string& src, std::string* msg) {
    static const char kMagic[8] = {'I', 'M', 'P', 'T', 'A', 'B', 'L', 'E'};
    // Smallest records: a channel (two empty strings, dtype, padding, offset, nbytes), a label (an empty string).
    constexpr std::size_t kMinChannelRecord = 2 + 2 + 4 + 8 + 8;
    constexpr std::size_t kMinLabel = 2;
    const std::size_t size = bytes.size();
    const std::uint8_t* p = bytes.data();
    const std::size_t head = std::min<std::size_t>(size, 8);
    if (head > 0 && std::memcmp(p, kMagic, head) != 0)
      return fail(OpenStatus::BadMagic, src + ": not an impact table (wrong magic bytes)", msg);
    if (size < 12) return fail(OpenStatus::Truncated, src + ": file is truncated", msg);
    const auto version = detail::load<std::uint32_t>(p + 8);
    if (version != kFormatVersion)
      return fail(OpenStatus::BadVersion, src + ": format version " + std::to_string(version) +
                                              " is not supported (this reader reads version 1)", msg);
    if (size < kFixedHeader + 4) return fail(OpenStatus::Truncated, src + ": file is truncated", msg);
    const auto header_len = detail::load<std::uint32_t>(p + 12);
    const auto file_len = detail::load<std::uint64_t>(p + 16);
    const auto n_axes = detail::load<std::uint32_t>(p + 24);
    const auto n_channels = detail::load<std::uint32_t>(p + 28);
    const auto margin = detail::load<double>(p + 32);
    const auto meta_len = detail::load<std::uint32_t>(p + 40);
    const auto reserved = detail::load<std::uint32_t>(p + 44);
    if (size != file_len) return length_mismatch(p, size, file_len, src, msg);
    const auto stored_crc = detail::load<std::uint32_t>(p + size - 4);
    if (detail::crc32(p, size - 4) != stored_crc)
      return fail(OpenStatus::BadChecksum, src + ": checksum mismatch; the file is corrupted", msg);
    const std::size_t payload_end = size - 4;
    if (reserved != 0 || header_len % kAlign != 0 || header_len < kFixedHeader || header_len > payload_end)
      return fail(OpenStatus::BadLayout, src + ": header is malformed (header length)", msg);
    if (n_axes < 1 || n_axes > kMaxAxes)
      return fail(OpenStatus::BadLayout, src + ": header is malformed (number of axes)", msg);

    detail::Cursor cur{p, kFixedHeader, header_len};
    std::vector<Axis> axes(n_axes);
    std::uint64_t n_nodes = 1;
    for (auto& a : axes) {
      a.name = cur.str();
      a.unit = cur.str();
      const auto kind = cur.get<std::uint8_t>();
      cur.skip(3);
      a.count = cur.get<std::uint32_t>();
      a.min = cur.get<double>();
      a.max = cur.get<double>();
      if (!cur.ok) break;
      if (kind > 1) return fail(OpenStatus::BadLayout, src + ": axis " + a.name + " has an unknown kind", msg);
      a.kind = static_cast<AxisKind>(kind);
      if (a.count < 1 || a.count > kMaxCount)
        return fail(OpenStatus::BadLayout, src + ": axis " + a.name + " has a bad node count", msg);
      if (a.kind == AxisKind::Discrete) {
        if (a.count > (cur.end - cur.pos) / kMinLabel)
          return fail(OpenStatus::BadLayout, src + ": header is malformed: axis " + a.name + " claims " +
                                                 std::to_string(a.count) + " labels, more than the header holds "
                                                 "(its count field is corrupt)", msg);
        a.labels.reserve(a.count);
        for (std::uint32_t j = 0; j < a.count && cur.ok; ++j) a.labels.push_back(cur.str());
      }
      n_nodes *= a.count;
      if (n_nodes > payload_end)  // every node has a byte in the status block
        return fail(OpenStatus::BadLayout, src + ": header is malformed: the axis counts give more nodes than the "
                                               "file holds (a count field is corrupt)", msg);
    }
    if (!cur.ok) return fail(OpenStatus::BadLayout, src + ": header is malformed (axis records)", msg);
    for (std::size_t i = 0; i < axes.size(); ++i) {
      const Axis& a = axes[i];
      if (!utf8(a.name) || !utf8(a.unit))
        return fail(OpenStatus::BadLayout, src + ": header is malformed: the name or unit of axis " +
                                               std::to_string(i) + " is not UTF-8", msg);
      for (std::size_t j = 0; j < a.labels.size(); ++j)
        if (!utf8(a.labels[j]))
          return fail(OpenStatus::BadLayout, src + ": header is malformed: label " + std::to_string(j) + " of axis " +
                                                 a.name + " is not UTF-8", msg);
      for (std::size_t j = 0; j < i; ++j)
        if (axes[j].name == a.name) return fail(OpenStatus::BadLayout, src + ": axis names repeat", msg);
      if (a.name.empty()) return fail(OpenStatus::BadLayout, src + ": an axis has an empty name", msg);
      if (const char* why = axis_problem(a))
        return fail(OpenStatus::BadLayout, src + ": axis " + a.name + " has a bad range: " + why, msg);
    }

    if (n_channels > (cur.end - cur.pos) / kMinChannelRecord)
      return fail(OpenStatus::BadLayout, src + ": header is malformed: it claims " + std::to_string(n_channels) +
                                             " channels, more than the header holds (the channel count field is "
                                             "corrupt)", msg);
    std::vector<Channel> channels(n_channels);
    for (auto& c : channels) {
      c.name = cur.str();
      c.unit = cur.str();
      const auto dtype = cur.get<std::uint8_t>();
      cur.skip(3);
      c.offset = cur.get<std::uint64_t>();
      c.nbytes = cur.get<std::uint64_t>();
      if (!cur.ok) break;
      if (dtype != 1 && dtype != 2)
        return fail(OpenStatus::BadLayout, src + ": channel " + c.name + " has an unknown dtype", msg);
      c.dtype = static_cast<DType>(dtype);
      const std::uint64_t item = c.dtype == DType::Float32 ? 4 : 1;
      if (c.nbytes != n_nodes * item || c.offset % kAlign != 0 || c.offset < header_len ||
          c.offset > payload_end || c.nbytes > payload_end - c.offset)
        return fail(OpenStatus::BadLayout, src + ": channel " + c.name + " block does not fit the payload", msg);
    }
    if (!cur.ok) return fail(OpenStatus::BadLayout, src + ": header is malformed (channel records)", msg);
    for (std::size_t i = 0; i < channels.size(); ++i) {
      if (!utf8(channels[i].name) || !utf8(channels[i].unit))
        return fail(OpenStatus::BadLayout, src + ": header is malformed: the name or unit of channel " +
                                               std::to_string(i) + " is not UTF-8", msg);
      for (std::size_t j = 0; j < i; ++j) {
        const Channel& a = channels[i];
        const Channel& b = channels[j];
        if (a.offset < b.offset + b.nbytes && b.offset < a.offset + a.nbytes)
          return fail(OpenStatus::BadLayout, src + ": blocks of channels " + b.name + " and " + a.name + " overlap", msg);
      }
    }
    const std::uint8_t* meta = nullptr;
    if (!cur.take(meta_len, &meta)) return fail(OpenStatus::BadLayout, src + ": header is malformed (metadata)", msg);
    for (std::size_t i = cur.pos; i < header_len; ++i)
      if (p[i] != 0) return fail(OpenStatus::BadLayout, src + ": header padding is not zero", msg);
    if (const auto e = detail::check_metadata(meta, meta_len); e != detail::JsonError::None)
      return fail(OpenStatus::BadLayout, src + ": metadata is " + detail::to_string(e) +
                                             " (the metadata must be a strict JSON object)", msg);
    if (!(margin >= 0.0 && margin <= static_cast<double>(std::numeric_limits<float>::max())))  // NaN fails too
      return fail(OpenStatus::BadData, src + ": margin must be finite, >= 0 and at most 3.4e38 m/s (lookups "
                                             "subtract it in float32)", msg);

    // Channels: names, standard dtypes, required ones.
    int v_safe = -1, v_max = -1, status = -1;
    for (std::size_t i = 0; i < channels.size(); ++i) {
      const Channel& c = channels[i];
      for (std::size_t j = 0; j < i; ++j)
        if (channels[j].name == c.name) return fail(OpenStatus::BadLayout, src + ": channel names repeat", msg);
      const bool is_float_std = c.name == "v_safe" || c.name == "v_max" || c.name == "effective_mass" ||
                                c.name == "posture_tolerance";  // standard channels, as impact.tables.format
      const bool is_code_std = c.name == "status" || c.name == "binding";
      if (c.name.empty() || (is_float_std && c.dtype != DType::Float32) || (is_code_std && c.dtype != DType::UInt8))
        return fail(OpenStatus::BadLayout, src + ": channel " + c.name + " has the wrong dtype", msg);
      if (c.name == "v_safe") v_safe = static_cast<int>(i);
      if (c.name == "v_max") v_max = static_cast<int>(i);
      if (c.name == "status") status = static_cast<int>(i);
    }
    if (v_safe < 0 || status < 0)
      return fail(OpenStatus::BadLayout, src + ": the table needs the channels v_safe and status", msg);

    const auto n = static_cast<std::size_t>(n_nodes);
    std::vector<std::vector<float>> values(channels.size());
    std::vector<std::uint8_t> node_status(n);
    std::memcpy(node_status.data(), p + channels[static_cast<std::size_t>(status)].offset, n);
    for (std::size_t i = 0; i < channels.size(); ++i) {
      if (channels[i].dtype != DType::Float32) continue;
      values[i].resize(n);
      std::memcpy(values[i].data(), p + channels[i].offset, n * sizeof(float));
    }
    for (std::size_t k = 0; k < n; ++k) {
      const std::uint8_t s = node_status[k];
      if (!(s == 0 || (s >= 4 && s <= 7)))
        return fail(OpenStatus::BadData, src + ": channel status holds a code that is not a node status", msg);
      const float vs = values[static_cast<std::size_t>(v_safe)][k];
      if (!std::isfinite(vs)) return fail(OpenStatus::BadData, src + ": v_safe is not finite", msg);
      if (s == 0 && vs < 0.0f) return fail(OpenStatus::BadData, src + ": v_safe is negative at an ok node", msg);
      for (std::size_t i = 0; i < channels.size(); ++i) {
        if (channels[i].dtype != DType::Float32) continue;
        const float v = values[i][k];
        if (std::isinf(v) || (s == 0 && !std::isfinite(v)))
          return fail(OpenStatus::BadData, src + ": channel " + channels[i].name + " is not finite at an ok node", msg);
      }
      if (s == 0 && v_max >= 0 && vs > values[static_cast<std::size_t>(v_max)][k])
        return fail(OpenStatus::BadData, src + ": v_safe exceeds v_max at a node", msg);
    }

    // Adopt, and precompute what lookups need.
    axes_ = std::move(axes);
    channels_ = std::move(channels);
    values_ = std::move(values);
    status_ = std::move(node_status);
    metadata_.assign(reinterpret_cast<const char*>(meta), meta_len);
    margin_ = margin;
    margin32_ = static_cast<float>(margin);
    checksum_ = stored_crc;
    v_safe_ = v_safe;
    const std::size_t d = axes_.size();
    std::int64_t stride = 1;
    for (std::size_t a = d; a-- > 0;) {
      AxisInfo& ax = info_[a];
      ax.lo = axes_[a].min;
      ax.hi = axes_[a].max;
      ax.last = static_cast<double>(axes_[a].count - 1);
      ax.stride = stride;
      ax.discrete = axes_[a].kind == AxisKind::Discrete;
      ax.interpolated = !ax.discrete && axes_[a].count >= 2;
      stride *= static_cast<std::int64_t>(axes_[a].count);
    }
    std::vector<std::size_t> interp;
    for (std::size_t a = 0; a < d; ++a)
      if (info_[a].interpolated) interp.push_back(a);
    const std::size_t m = interp.size();
    for (std::size_t b = 0; b < (std::size_t{1} << m); ++b) {
      std::int64_t off = 0;
      for (std::size_t k = 0; k < m; ++k)
        if ((b >> (m - 1 - k)) & 1u) off += info_[interp[k]].stride;
      corner_offset_[b] = off;
    }
    // Per node, the worst status over the cell whose lower corner it is: one load per lookup.
    cell_status_ = status_;
    for (std::size_t a : interp) {
      const auto s_a = static_cast<std::size_t>(info_[a].stride);
      const std::size_t count = axes_[a].count;
      for (std::size_t i = 0; i < n; ++i)  // ascending: cell_status_[i + s_a] is still from the previous pass
        if ((i / s_a) % count + 1 < count) cell_status_[i] = std::max(cell_status_[i], cell_status_[i + s_a]);
    }
    pose_axis_ = {axis_index("x"), axis_index("y"), axis_index("z")};
    for (int i : pose_axis_)
      if (i >= 0 && axes_[static_cast<std::size_t>(i)].kind != AxisKind::Regular) pose_axis_ = {-1, -1, -1};
    index_posture_channels();
    bytes.clear();
    open_ = true;
    return OpenStatus::Ok;
  }

  static bool utf8(const std::string& text) noexcept {
    return detail::valid_utf8(reinterpret_cast<const std::uint8_t*>(text.data()), text.size());
  }

  bool open_ = false;
  std::vector<Axis> axes_;
  std::vector<Channel> channels_;
  std::vector<std::vector<float>> values_;
  std::vector<std::uint8_t> status_;
  std::string metadata_;
  double margin_ = 0.0;
  float margin32_ = 0.0f;
  std::uint32_t checksum_ = 0;
  int v_safe_ = -1;
  std::array<AxisInfo, kMaxAxes> info_{};
  std::array<std::int64_t, std::size_t{1} << kMaxAxes> corner_offset_{};
  std::vector<std::uint8_t> cell_status_;
  std::array<int, 3> pose_axis_{{-1, -1, -1}};

  // Posture data (lookup_checked): float32 channels q_node_<i> (i = joint index, decimal, no leading zero,
  // at most 2 digits) in increasing joint order, and the posture_tolerance channel; none in older tables.
  static constexpr std::size_t kMaxPostureJoints = 100;
  std::array<std::size_t, kMaxPostureJoints> posture_joint_{};
  std::array<int, kMaxPostureJoints> posture_channel_{};
  std::size_t n_posture_ = 0;
  std::size_t posture_min_nq_ = 0;  // largest checked joint + 1
  int posture_tol_ = -1;

  void index_posture_channels() noexcept {
    n_posture_ = 0;
    posture_min_nq_ = 0;
    posture_tol_ = -1;
    for (std::size_t i = 0; i < channels_.size(); ++i)
      if (channels_[i].name == "posture_tolerance" && channels_[i].dtype == DType::Float32)
        posture_tol_ = static_cast<int>(i);
    if (posture_tol_ < 0) return;
    const std::string_view prefix = "q_node_";
    for (std::size_t joint = 0; joint < kMaxPostureJoints; ++joint) {  // increasing joint order
      for (std::size_t i = 0; i < channels_.size(); ++i) {
        const std::string& name = channels_[i].name;
        if (channels_[i].dtype != DType::Float32 || name.size() <= prefix.size() ||
            name.size() > prefix.size() + 2 || name.compare(0, prefix.size(), prefix) != 0)
          continue;
        const std::string_view digits(name.data() + prefix.size(), name.size() - prefix.size());
        bool numeric = !(digits.size() > 1 && digits[0] == '0');
        std::size_t value = 0;
        for (char c : digits) {
          numeric = numeric && c >= '0' && c <= '9';
          value = value * 10 + static_cast<std::size_t>(c - '0');
        }
        if (numeric && value == joint) {
          posture_joint_[n_posture_] = joint;
          posture_channel_[n_posture_] = static_cast<int>(i);
          ++n_posture_;
          posture_min_nq_ = joint + 1;
          break;
        }
      }
    }
  }
};

}  // namespace impact

IMPACT_FP_CONTRACT_OFF_END
