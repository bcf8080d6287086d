// impact/detail/text.hpp: the text rules of a table file (docs/table-format.md, "Text"),
// checked by Table::open() exactly as the Python reader checks them:
//   - every string is well-formed UTF-8 (Unicode 15, table 3-7: no overlong forms, no
//     surrogates, nothing above U+10FFFF), as Python's strict "utf-8" codec decodes it;
//   - the metadata is empty or one strict JSON (RFC 8259) object: no NaN/Infinity, no
//     comments, no trailing commas, no control characters in strings, whitespace only
//     space/tab/LF/CR, at most kMaxJsonDepth nested arrays/objects, and every number finite
//     once rounded to a double (1e400 is refused, 1e-400 is 0 and accepted).
// Validation only: nothing is allocated and nothing is thrown.
#pragma once

#include <charconv>
#include <cstddef>
#include <cstdint>
#include <system_error>

namespace impact {
namespace detail {

inline constexpr int kMaxJsonDepth = 64;

/// True when s[0..n) is well-formed UTF-8.
inline bool valid_utf8(const std::uint8_t* s, std::size_t n) noexcept {
  std::size_t i = 0;
  while (i < n) {
    const unsigned c = s[i];
    if (c < 0x80u) {
      ++i;
      continue;
    }
    std::size_t len = 0;
    unsigned lo = 0x80u, hi = 0xBFu;  // allowed range of the second byte
    if (c >= 0xC2u && c <= 0xDFu) len = 2;
    else if (c == 0xE0u) { len = 3; lo = 0xA0u; }   // no overlong 3-byte forms
    else if (c >= 0xE1u && c <= 0xECu) len = 3;
    else if (c == 0xEDu) { len = 3; hi = 0x9Fu; }   // no surrogates U+D800..U+DFFF
    else if (c >= 0xEEu && c <= 0xEFu) len = 3;
    else if (c == 0xF0u) { len = 4; lo = 0x90u; }   // no overlong 4-byte forms
    else if (c >= 0xF1u && c <= 0xF3u) len = 4;
    else if (c == 0xF4u) { len = 4; hi = 0x8Fu; }   // nothing above U+10FFFF
    else return false;                              // 0x80..0xC1, 0xF5..0xFF never start a character
    if (n - i < len) return false;
    if (s[i + 1] < lo || s[i + 1] > hi) return false;
    for (std::size_t k = 2; k < len; ++k)
      if ((s[i + k] & 0xC0u) != 0x80u) return false;
    i += len;
  }
  return true;
}

/// Why a metadata text is not accepted (None: it is).
enum class JsonError : std::uint8_t { None, NotUtf8, Syntax, TooDeep, NotObject, NumberOverflow };

inline const char* to_string(JsonError e) noexcept {
  switch (e) {
    case JsonError::None: return "valid";
    case JsonError::NotUtf8: return "not UTF-8";
    case JsonError::Syntax: return "not valid JSON";
    case JsonError::TooDeep: return "nested more than 64 levels deep";
    case JsonError::NotObject: return "not a JSON object";
    case JsonError::NumberOverflow: return "holds a number too large for a double";
  }
  return "invalid";
}

// Strict RFC 8259 validator with an explicit depth bound (no recursion, no allocation).
class JsonValidator {
 public:
  JsonValidator(const std::uint8_t* s, std::size_t n) noexcept : s_(s), n_(n) {}

  JsonError run() noexcept {
    if (!valid_utf8(s_, n_)) return JsonError::NotUtf8;
    skip_ws();
    if (pos_ >= n_) return JsonError::Syntax;
    if (s_[pos_] != '{') {
      // Anything else is refused; say "not an object" only for a value that is otherwise valid.
      const JsonError e = value_sequence();
      return e == JsonError::None ? JsonError::NotObject : e;
    }
    const JsonError e = value_sequence();
    return e;
  }

 private:
  // Expects: one JSON value at pos_, then only whitespace. Containers are tracked on an explicit stack
  // of kinds (bit per level: 1 object, 0 array).
  JsonError value_sequence() noexcept {
    std::uint64_t kinds = 0;  // bit d: container at depth d+1 is an object
    int depth = 0;
    enum class Want { Value, ValueOrClose, KeyOrClose, Key, Colon, CommaOrClose };
    Want want = Want::Value;
    while (true) {
      skip_ws();
      if (pos_ >= n_) return JsonError::Syntax;
      const std::uint8_t c = s_[pos_];
      switch (want) {
        case Want::Colon:
          if (c != ':') return JsonError::Syntax;
          ++pos_;
          want = Want::Value;
          continue;
        case Want::KeyOrClose:
          if (c == '}') { ++pos_; goto closed; }
          [[fallthrough]];
        case Want::Key:
          if (c != '"' || !string()) return JsonError::Syntax;
          want = Want::Colon;
          continue;
        case Want::CommaOrClose: {
          const bool in_object = (kinds >> (depth - 1)) & 1u;
          if (c == ',') {
            ++pos_;
            want = in_object ? Want::Key : Want::Value;
            continue;
          }
          if (c != (in_object ? '}' : ']')) return JsonError::Syntax;
          ++pos_;
          goto closed;
        }
        case Want::ValueOrClose:
          if (c == ']') { ++pos_; goto closed; }
          [[fallthrough]];
        case Want::Value:
          if (c == '{' || c == '[') {
            if (depth >= kMaxJsonDepth) return JsonError::TooDeep;
            ++pos_;
            if (c == '{') kinds |= std::uint64_t{1} << depth;
            else kinds &= ~(std::uint64_t{1} << depth);
            ++depth;
            want = c == '{' ? Want::KeyOrClose : Want::ValueOrClose;
            continue;
          }
          {
            const JsonError e = scalar();
            if (e != JsonError::None) return e;
          }
          goto value_done;
      }
    closed:
      --depth;
    value_done:
      if (depth == 0) {
        skip_ws();
        return pos_ == n_ ? JsonError::None : JsonError::Syntax;
      }
      want = Want::CommaOrClose;
    }
  }

  JsonError scalar() noexcept {
    const std::uint8_t c = s_[pos_];
    if (c == '"') return string() ? JsonError::None : JsonError::Syntax;
    if (c == 't') return literal("true");
    if (c == 'f') return literal("false");
    if (c == 'n') return literal("null");
    if (c == '-' || (c >= '0' && c <= '9')) return number();
    return JsonError::Syntax;
  }

  JsonError literal(const char* word) noexcept {
    for (const char* w = word; *w; ++w, ++pos_)
      if (pos_ >= n_ || s_[pos_] != static_cast<std::uint8_t>(*w)) return JsonError::Syntax;
    return JsonError::None;
  }

  bool string() noexcept {  // at the opening quote
    ++pos_;
    while (pos_ < n_) {
      const std::uint8_t c = s_[pos_++];
      if (c == '"') return true;
      if (c < 0x20u) return false;  // control characters must be escaped
      if (c == '\\') {
        if (pos_ >= n_) return false;
        const std::uint8_t e = s_[pos_++];
        if (e == 'u') {
          for (int k = 0; k < 4; ++k, ++pos_)
            if (pos_ >= n_ || !is_hex(s_[pos_])) return false;
        } else if (!(e == '"' || e == '\\' || e == '/' || e == 'b' || e == 'f' || e == 'n' || e == 'r' ||
                     e == 't')) {
          return false;
        }
      }
    }
    return false;
  }

  JsonError number() noexcept {
    const std::size_t start = pos_;
    if (s_[pos_] == '-') ++pos_;
    if (pos_ >= n_ || !is_digit(s_[pos_])) return JsonError::Syntax;
    // Decimal exponent of the first significant digit, to tell an overflow from an underflow.
    long long lead = 0;
    bool nonzero = false;
    if (s_[pos_] == '0') {
      ++pos_;
    } else {
      while (pos_ < n_ && is_digit(s_[pos_])) {
        if (nonzero) ++lead;
        nonzero = true;
        ++pos_;
      }
    }
    if (pos_ < n_ && s_[pos_] == '.') {
      ++pos_;
      if (pos_ >= n_ || !is_digit(s_[pos_])) return JsonError::Syntax;
      long long frac = 0;
      while (pos_ < n_ && is_digit(s_[pos_])) {
        ++frac;
        if (!nonzero && s_[pos_] != '0') {
          nonzero = true;
          lead = -frac;
        }
        ++pos_;
      }
    }
    long long exp = 0;
    if (pos_ < n_ && (s_[pos_] == 'e' || s_[pos_] == 'E')) {
      ++pos_;
      bool negative = false;
      if (pos_ < n_ && (s_[pos_] == '+' || s_[pos_] == '-')) negative = s_[pos_++] == '-';
      if (pos_ >= n_ || !is_digit(s_[pos_])) return JsonError::Syntax;
      while (pos_ < n_ && is_digit(s_[pos_])) {
        if (exp < 1000000000LL) exp = exp * 10 + (s_[pos_] - '0');  // saturates far beyond any double
        ++pos_;
      }
      if (negative) exp = -exp;
    }
    double value = 0.0;
    const char* first = reinterpret_cast<const char*>(s_ + start);
    const char* last = reinterpret_cast<const char*>(s_ + pos_);
    const auto r = std::from_chars(first, last, value);
    if (r.ec == std::errc::result_out_of_range) {
      // Out of range: too large (rounds to +-inf: refused) or too small (rounds to 0: accepted, as Python's float()).
      return nonzero && lead + exp >= 0 ? JsonError::NumberOverflow : JsonError::None;
    }
    if (r.ec != std::errc() || r.ptr != last) return JsonError::Syntax;
    return JsonError::None;
  }

  void skip_ws() noexcept {
    while (pos_ < n_ && (s_[pos_] == ' ' || s_[pos_] == '\t' || s_[pos_] == '\n' || s_[pos_] == '\r')) ++pos_;
  }
  static bool is_digit(std::uint8_t c) noexcept { return c >= '0' && c <= '9'; }
  static bool is_hex(std::uint8_t c) noexcept {
    return is_digit(c) || (c >= 'a' && c <= 'f') || (c >= 'A' && c <= 'F');
  }

  const std::uint8_t* s_;
  std::size_t n_;
  std::size_t pos_ = 0;
};

/// Checks the table metadata: empty, or a strict JSON object (the rules above).
inline JsonError check_metadata(const std::uint8_t* s, std::size_t n) noexcept {
  if (n == 0) return JsonError::None;
  return JsonValidator(s, n).run();
}

}  // namespace detail
}  // namespace impact
