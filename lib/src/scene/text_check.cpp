// The text of a scene (or of a --set value), before toml11 reads it: UTF-8 without control
// characters, as TOML requires (a leading byte-order mark is skipped, as toml11 does), lines
// ending in LF or CRLF, and the nesting and per-line limits of document.hpp. The scan follows
// TOML's strings and comments so that only brackets, braces and dots outside them count.
#include <fmt/format.h>

#include <algorithm>
#include <string>
#include <string_view>
#include <vector>

#include "document.hpp"

namespace dem::scene_reader {
namespace {

// The length of the UTF-8 sequence that starts `s`, or 0 if it is not valid UTF-8
// (truncated, overlong, a surrogate, or above U+10FFFF).
std::size_t utf8_sequence_length(std::string_view s) {
  const auto byte = [&](std::size_t i) { return static_cast<unsigned>(static_cast<unsigned char>(s[i])); };
  const unsigned lead = byte(0);
  std::size_t length = 0;
  unsigned code_point = 0;
  unsigned smallest = 0;
  if (lead < 0x80) return 1;
  if ((lead & 0xE0) == 0xC0) {
    length = 2, code_point = lead & 0x1F, smallest = 0x80;
  } else if ((lead & 0xF0) == 0xE0) {
    length = 3, code_point = lead & 0x0F, smallest = 0x800;
  } else if ((lead & 0xF8) == 0xF0) {
    length = 4, code_point = lead & 0x07, smallest = 0x10000;
  } else {
    return 0;
  }
  if (s.size() < length) return 0;
  for (std::size_t i = 1; i < length; ++i) {
    if ((byte(i) & 0xC0) != 0x80) return 0;
    code_point = (code_point << 6) | (byte(i) & 0x3F);
  }
  if (code_point < smallest || code_point > 0x10FFFF || (code_point >= 0xD800 && code_point <= 0xDFFF))
    return 0;
  return length;
}

class TextCheck {
 public:
  explicit TextCheck(std::string_view text) : text_(text) {}

  std::optional<TextProblem> first_problem() {
    constexpr std::string_view kByteOrderMark = "\xEF\xBB\xBF";
    if (text_.substr(0, kByteOrderMark.size()) == kByteOrderMark) at_ = kByteOrderMark.size();
    while (at_ < text_.size() && !problem_) {
      const auto c = static_cast<unsigned char>(text_[at_]);
      if (c >= 0x80) {
        const std::size_t length = utf8_sequence_length(text_.substr(at_));
        if (length == 0) {
          fail(fmt::format("invalid UTF-8 (byte 0x{:02X}); a scene file is UTF-8 text", c));
          break;
        }
        escaped_ = false;  // a character that an escape in a string consumed
        at_ += length;
        ++column_;
      } else if (c == '\n') {
        end_line();
      } else if (c == '\r') {
        if (at_ + 1 < text_.size() && text_[at_ + 1] == '\n') {
          at_ += 1;  // CRLF: the LF ends the line
        } else {
          fail("a carriage return (U+000D) not followed by a line feed; lines end in LF or CRLF");
        }
      } else if ((c < 0x20 && c != '\t') || c == 0x7F) {
        fail(
            fmt::format("control character U+{:04X}{} in the text; TOML allows none but tab (a binary file?)",
                        static_cast<unsigned>(c), c == 0 ? " (NUL)" : ""));
      } else {
        const std::size_t consumed =
            in_ == In::code ? code(static_cast<char>(c)) : string_or_comment(static_cast<char>(c));
        at_ += consumed;  // ASCII: one column per byte
        column_ += static_cast<unsigned>(consumed);
      }
    }
    return problem_;
  }

 private:
  enum class In { code, comment, basic_string, literal_string, multiline_basic, multiline_literal };

  void fail(std::string reason) { problem_ = TextProblem{line_, column_, std::move(reason)}; }
  // How many times `c` repeats from here, counting up to `most` (bounded, so that a long run
  // of quotes costs no more than its length).
  std::size_t run_of(char c, std::size_t most) const {
    std::size_t n = 0;
    while (n < most && at_ + n < text_.size() && text_[at_ + n] == c) ++n;
    return n;
  }

  void end_line() {
    at_ += 1;
    line_ += 1;
    column_ = 1;
    values_on_line_ = 0;
    escaped_ = false;
    // Comments and single-line strings end here (toml11 refuses a string left open).
    if (in_ == In::comment || in_ == In::basic_string || in_ == In::literal_string) in_ = In::code;
    if (in_ != In::code) return;
    while (!open_.empty() && (open_.back() == '<' || open_.back() == '(')) open_.pop_back();  // open header
    if (open_.empty()) start_key();
  }
  void start_key() {
    in_key_ = true;
    key_parts_ = 1;
  }
  void count_value() {
    if (++values_on_line_ > kMaxValuesPerLine)
      fail(fmt::format("more than {} values on one line; put them on several lines", kMaxValuesPerLine));
  }
  void open_value(char kind) {
    count_value();
    if (nesting_ == kMaxNesting) {
      fail(fmt::format("arrays and inline tables nested more than {} deep", kMaxNesting));
      return;
    }
    open_.push_back(kind);
    ++nesting_;
    if (kind == '{') {
      start_key();
    } else {
      in_key_ = false;
    }
  }
  void close_value(char kind) {
    if (!open_.empty() && open_.back() == kind) {
      open_.pop_back();
      --nesting_;
    }
    in_key_ = false;
  }
  bool in_inline_table() const { return !open_.empty() && open_.back() == '{'; }

  // Outside strings and comments; returns the bytes consumed.
  std::size_t code(char c) {
    switch (c) {
      case '#':
        in_ = In::comment;
        return 1;
      case '"':
      case '\'': {
        const bool multiline = !in_key_ && run_of(c, 3) == 3;  // keys are single-line strings
        in_ = c == '"' ? (multiline ? In::multiline_basic : In::basic_string)
                       : (multiline ? In::multiline_literal : In::literal_string);
        return multiline ? 3 : 1;
      }
      case '[':
        if (in_key_ && open_.empty()) {  // a table header, [name] or [[name]]
          count_value();
          const bool array_of_tables = run_of('[', 2) == 2;
          open_.push_back(array_of_tables ? '(' : '<');
          return array_of_tables ? 2 : 1;
        }
        open_value('[');
        return 1;
      case ']':
        if (!open_.empty() && (open_.back() == '<' || open_.back() == '(')) {
          const bool array_of_tables = open_.back() == '(';
          open_.pop_back();
          in_key_ = false;
          return array_of_tables && run_of(']', 2) == 2 ? 2 : 1;
        }
        close_value('[');
        return 1;
      case '{':
        open_value('{');
        return 1;
      case '}':
        close_value('{');
        return 1;
      case '=':
        count_value();
        in_key_ = false;
        return 1;
      case ',':
        count_value();
        if (in_inline_table()) start_key();
        return 1;
      case '.':
        if (in_key_ && ++key_parts_ > kMaxKeyParts)
          fail(fmt::format("a dotted key of more than {} parts", kMaxKeyParts));
        return 1;
      default:
        return 1;
    }
  }

  // Inside a string or a comment; returns the bytes consumed.
  std::size_t string_or_comment(char c) {
    if (escaped_) {  // the character after a backslash
      escaped_ = false;
      return 1;
    }
    switch (in_) {
      case In::basic_string:
      case In::multiline_basic:
        if (c == '\\') {
          escaped_ = true;
        } else if (c == '"') {
          if (in_ == In::basic_string) {
            in_ = In::code;
          } else if (const std::size_t quotes = run_of('"', 5); quotes >= 3) {
            in_ = In::code;  // """ closes; up to two quotes more before it belong to the string
            return quotes;
          }
        }
        return 1;
      case In::literal_string:
        if (c == '\'') in_ = In::code;
        return 1;
      case In::multiline_literal:
        if (c == '\'') {
          if (const std::size_t quotes = run_of('\'', 5); quotes >= 3) {
            in_ = In::code;
            return quotes;
          }
        }
        return 1;
      case In::comment:
      case In::code:
        break;
    }
    return 1;
  }

  std::string_view text_;
  std::size_t at_ = 0;
  unsigned line_ = 1;
  unsigned column_ = 1;
  std::optional<TextProblem> problem_;
  In in_ = In::code;
  bool escaped_ = false;
  // What is open: '[' array, '{' inline table, '<' [table] header, '(' [[table]] header.
  std::vector<char> open_;
  std::size_t nesting_ = 0;  // arrays and inline tables open
  bool in_key_ = true;       // where a key stands: at a line start, in a header, after '{' or ','
  std::size_t key_parts_ = 1;
  std::size_t values_on_line_ = 0;
};

}  // namespace

std::optional<TextProblem> first_text_problem(std::string_view text) { return TextCheck(text).first_problem(); }

// Refuses text over the size limit, or that TextCheck finds a problem in, as a SceneError
// about `file` (and `key`, for a --set value).
void check_text(std::string_view text, const std::string& file, const std::string& key) {
  if (text.size() > kMaxSceneBytes) {
    throw SceneError(file, key,
                     fmt::format("{} bytes of text; a scene may have at most {} bytes ({} MiB)", text.size(),
                                 kMaxSceneBytes, kMaxSceneBytes >> 20));
  }
  if (auto problem = TextCheck(text).first_problem()) {
    throw SceneError(file, key, fmt::format("column {}: {}", problem->column, problem->reason),
                     problem->line);
  }
}

// toml11's message, fit to print: lines shortened (they quote the scene, whose lines may be
// long) and at most 20 of them.
std::string readable_toml_message(std::string_view message) {
  constexpr std::size_t kMaxLineBytes = 200;
  constexpr std::size_t kMaxLines = 20;
  std::string out;
  std::size_t lines = 0;
  while (!message.empty() && lines < kMaxLines) {
    const std::size_t end = std::min(message.find('\n'), message.size());
    if (lines > 0) out += '\n';
    out += abbreviate(message.substr(0, end), kMaxLineBytes);
    message.remove_prefix(std::min(end + 1, message.size()));
    ++lines;
  }
  while (!out.empty() && out.back() == '\n') out.pop_back();
  return out;
}

}  // namespace dem::scene_reader
