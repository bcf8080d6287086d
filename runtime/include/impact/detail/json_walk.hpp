// impact/detail/json_walk.hpp: a forward-only walk over JSON text that detail::check_metadata has
// accepted (strict RFC 8259, at most kMaxJsonDepth levels). It reads members, strings, numbers and
// literals where the caller expects them and skips everything else; it never recurses (a skipped
// container is counted, not descended into), every read is bounds-checked and any surprise returns
// false instead of reading on. Used by impact/built_for.hpp to read the grid spec of a table.
#pragma once

#include <impact/detail/text.hpp>

#include <charconv>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <system_error>

namespace impact {
namespace detail {

/// Appends the UTF-8 of a JSON string's raw content (between the quotes, escapes not decoded) to out.
/// False on a malformed escape or an escaped lone surrogate (no UTF-8 for it). May throw std::bad_alloc.
inline bool decode_json_string(std::string_view raw, std::string* out) {
  auto hex4 = [&](std::size_t at, std::uint32_t* v) {
    if (raw.size() - at < 4) return false;
    *v = 0;
    for (std::size_t k = 0; k < 4; ++k) {
      const char c = raw[at + k];
      const std::uint32_t d = c >= '0' && c <= '9' ? static_cast<std::uint32_t>(c - '0')
                              : c >= 'a' && c <= 'f' ? static_cast<std::uint32_t>(c - 'a' + 10)
                              : c >= 'A' && c <= 'F' ? static_cast<std::uint32_t>(c - 'A' + 10) : 16u;
      if (d == 16u) return false;
      *v = *v * 16u + d;
    }
    return true;
  };
  for (std::size_t i = 0; i < raw.size();) {
    const char c = raw[i++];
    if (c != '\\') {
      out->push_back(c);
      continue;
    }
    if (i >= raw.size()) return false;
    const char e = raw[i++];
    switch (e) {
      case '"': out->push_back('"'); continue;
      case '\\': out->push_back('\\'); continue;
      case '/': out->push_back('/'); continue;
      case 'b': out->push_back('\b'); continue;
      case 'f': out->push_back('\f'); continue;
      case 'n': out->push_back('\n'); continue;
      case 'r': out->push_back('\r'); continue;
      case 't': out->push_back('\t'); continue;
      case 'u': break;
      default: return false;
    }
    std::uint32_t cp = 0;
    if (!hex4(i, &cp)) return false;
    i += 4;
    if (cp >= 0xDC00u && cp <= 0xDFFFu) return false;  // a low surrogate first
    if (cp >= 0xD800u && cp <= 0xDBFFu) {                // a high surrogate: its low one must follow
      std::uint32_t lo = 0;
      if (raw.size() - i < 6 || raw[i] != '\\' || raw[i + 1] != 'u' || !hex4(i + 2, &lo) || lo < 0xDC00u ||
          lo > 0xDFFFu)
        return false;
      i += 6;
      cp = 0x10000u + ((cp - 0xD800u) << 10) + (lo - 0xDC00u);
    }
    if (cp < 0x80u) {
      out->push_back(static_cast<char>(cp));
    } else if (cp < 0x800u) {
      out->push_back(static_cast<char>(0xC0u | (cp >> 6)));
      out->push_back(static_cast<char>(0x80u | (cp & 0x3Fu)));
    } else if (cp < 0x10000u) {
      out->push_back(static_cast<char>(0xE0u | (cp >> 12)));
      out->push_back(static_cast<char>(0x80u | ((cp >> 6) & 0x3Fu)));
      out->push_back(static_cast<char>(0x80u | (cp & 0x3Fu)));
    } else {
      out->push_back(static_cast<char>(0xF0u | (cp >> 18)));
      out->push_back(static_cast<char>(0x80u | ((cp >> 12) & 0x3Fu)));
      out->push_back(static_cast<char>(0x80u | ((cp >> 6) & 0x3Fu)));
      out->push_back(static_cast<char>(0x80u | (cp & 0x3Fu)));
    }
  }
  return true;
}

class JsonWalk {
 public:
  enum class Kind : std::uint8_t { Object, Array, String, Number, Literal, End };
  enum class Step : std::uint8_t { Item, Close, Error };

  explicit JsonWalk(std::string_view text) noexcept : s_(text) {}

  /// The kind of the value at the cursor (whitespace skipped); End when the text is used up.
  Kind peek() noexcept {
    ws();
    if (pos_ >= s_.size()) return Kind::End;
    const char c = s_[pos_];
    if (c == '{') return Kind::Object;
    if (c == '[') return Kind::Array;
    if (c == '"') return Kind::String;
    if (c == '-' || (c >= '0' && c <= '9')) return Kind::Number;
    return Kind::Literal;
  }

  /// Consumes the opening '{' or '['.
  bool enter(char open) noexcept {
    ws();
    if (pos_ >= s_.size() || s_[pos_] != open) return false;
    ++pos_;
    return true;
  }

  /// In an object: the next member's raw key, with its ':' consumed (Item), or the closing '}' (Close).
  /// *first is true before the first member and is cleared here.
  Step next_member(bool* first, std::string_view* raw_key) noexcept {
    if (const Step s = separator(first, '}'); s != Step::Item) return s;
    if (!string(raw_key)) return Step::Error;
    ws();
    if (pos_ >= s_.size() || s_[pos_] != ':') return Step::Error;
    ++pos_;
    return Step::Item;
  }

  /// In an array: at the next element (Item) or past the closing ']' (Close).
  Step next_element(bool* first) noexcept { return separator(first, ']'); }

  /// A string value: its raw content between the quotes (escapes not decoded).
  bool string(std::string_view* raw) noexcept {
    ws();
    if (pos_ >= s_.size() || s_[pos_] != '"') return false;
    const std::size_t start = ++pos_;
    while (pos_ < s_.size()) {
      const char c = s_[pos_];
      if (c == '"') {
        *raw = s_.substr(start, pos_ - start);
        ++pos_;
        return true;
      }
      if (c == '\\' && s_.size() - pos_ < 2) return false;
      pos_ += c == '\\' ? 2 : 1;  // the escaped character is never the closing quote
    }
    return false;
  }

  /// A number value, correctly rounded to a double as Python's float() does (an underflow is +-0).
  bool number(double* out) noexcept {
    ws();
    const std::size_t start = pos_;
    while (pos_ < s_.size() && is_number_char(s_[pos_])) ++pos_;
    if (pos_ == start) return false;
    const char* first = s_.data() + start;
    const char* last = s_.data() + pos_;
    double v = 0.0;
    const auto r = std::from_chars(first, last, v);
    if (r.ptr != last) return false;
    if (r.ec == std::errc::result_out_of_range) {
      v = *first == '-' ? -0.0 : 0.0;  // check_metadata let it through: it rounds to zero (1e-400)
    } else if (r.ec != std::errc()) {
      return false;
    }
    *out = v;
    return true;
  }

  /// True when the literal `word` (null, true, false) is at the cursor, and consumes it.
  bool literal(std::string_view word) noexcept {
    ws();
    if (s_.size() - pos_ < word.size() || s_.substr(pos_, word.size()) != word) return false;
    pos_ += word.size();
    return true;
  }

  /// Skips one value of any kind: containers by counting brackets outside strings, never deeper than
  /// kMaxJsonDepth (the text was validated, so the counting follows its structure).
  bool skip() noexcept {
    const Kind k = peek();
    if (k == Kind::End) return false;
    if (k == Kind::String) {
      std::string_view ignored;
      return string(&ignored);
    }
    if (k == Kind::Number || k == Kind::Literal) {
      const std::size_t start = pos_;
      while (pos_ < s_.size() && (is_number_char(s_[pos_]) || (s_[pos_] >= 'a' && s_[pos_] <= 'z'))) ++pos_;
      return pos_ > start;
    }
    int depth = 0;
    while (pos_ < s_.size()) {
      const char c = s_[pos_];
      if (c == '"') {
        std::string_view ignored;
        if (!string(&ignored)) return false;
        continue;
      }
      ++pos_;
      if (c == '{' || c == '[') {
        if (++depth > kMaxJsonDepth) return false;
      } else if (c == '}' || c == ']') {
        if (--depth == 0) return true;
      }
    }
    return false;
  }

  /// True when only whitespace is left.
  bool at_end() noexcept { return peek() == Kind::End; }

 private:
  Step separator(bool* first, char close) noexcept {
    ws();
    if (pos_ >= s_.size()) return Step::Error;
    if (s_[pos_] == close) {
      ++pos_;
      return Step::Close;
    }
    if (!*first) {
      if (s_[pos_] != ',') return Step::Error;
      ++pos_;
      ws();
    }
    *first = false;
    return pos_ < s_.size() ? Step::Item : Step::Error;
  }

  void ws() noexcept {
    while (pos_ < s_.size() && (s_[pos_] == ' ' || s_[pos_] == '\t' || s_[pos_] == '\n' || s_[pos_] == '\r')) ++pos_;
  }
  static bool is_number_char(char c) noexcept {
    return (c >= '0' && c <= '9') || c == '-' || c == '+' || c == '.' || c == 'e' || c == 'E';
  }

  std::string_view s_;
  std::size_t pos_ = 0;
};

}  // namespace detail
}  // namespace impact
