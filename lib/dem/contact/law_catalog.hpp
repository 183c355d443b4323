#pragma once
// The contact laws a scene can name, and the parameters each declares: what the scene
// reader needs to read [contact.tangential] and [contact.rolling] without knowing any law.
// Each law declares its name and parameters in its own header (kName, kParameters); the
// registration line that lists it is in dem/contact/law_registry.hpp.
#include <limits>
#include <span>
#include <string_view>

namespace dem {

// One parameter of a law, as a scene key of the law's table.
struct LawParameter {
  std::string_view key;      // e.g. "friction"
  std::string_view unit;     // SI unit as docs/scene.md writes it; "1" for a pure number
  double default_value;      // NaN: required
  double lowest;             // accepted range, inclusive
  double highest;
  std::string_view meaning;  // one line for docs and messages
  bool required() const { return default_value != default_value; }
};

inline constexpr double kRequired = std::numeric_limits<double>::quiet_NaN();
inline constexpr double kUnbounded = std::numeric_limits<double>::infinity();
// A `lowest` for "> 0": the smallest normal double (the scene reader shows it as "> 0").
inline constexpr double kPositive = std::numeric_limits<double>::min();

// Which part of a contact a law models.
enum class LawSlot { tangential, rolling };

struct LawInfo {
  std::string_view name;     // the `model` value that selects it
  std::string_view summary;  // one line: the law and its reference
  std::span<const LawParameter> parameters;
};

// The registered laws of a slot, "none" first; find_law returns nullptr for an unknown name.
std::span<const LawInfo> registered_laws(LawSlot slot);
const LawInfo* find_law(LawSlot slot, std::string_view name);

}  // namespace dem
