#pragma once
// Checkpoint state: what a run needs to continue exactly (docs/output.md, "/checkpoint").
//
// Each part of the engine that carries state into the future (the System, each integrator,
// the run loop) writes its own StateRecord and reads it back: a named bag of scalars and
// arrays. The HDF5 writer stores a record as one group, scalars as attributes and arrays as
// datasets, and reads it back without knowing the names, so a component can add an entry
// without touching the file code. Values are stored in full precision (IEEE doubles as
// doubles, counters as uint64): a restored state is bit for bit the saved one.
#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

#include "dem/vec3.hpp"

namespace dem {

class StateRecord {
 public:
  using Value = std::variant<double, std::uint64_t, std::string, std::vector<double>, std::vector<std::uint64_t>,
                             std::vector<std::uint32_t>, std::vector<std::uint8_t>, std::vector<Vec3>>;
  struct Entry {
    Value value;
    std::string units;        // for arrays: the dataset's "units" attribute
    std::string description;  // for arrays: the dataset's "description" attribute
  };

  void set(const std::string& name, Value value, std::string units = "1", std::string description = "") {
    entries_[name] = Entry{std::move(value), std::move(units), std::move(description)};
  }
  bool has(const std::string& name) const { return entries_.count(name) > 0; }

  // The entry `name` as a T; throws std::runtime_error if it is missing or of another type
  // (a checkpoint from another version of dem, or a damaged one).
  template <class T>
  const T& get(const std::string& name) const {
    const auto it = entries_.find(name);
    if (it == entries_.end()) throw std::runtime_error("checkpoint: no entry '" + name + "'");
    const T* value = std::get_if<T>(&it->second.value);
    if (value == nullptr) throw std::runtime_error("checkpoint: entry '" + name + "' has an unexpected type");
    return *value;
  }
  double real(const std::string& name) const { return get<double>(name); }
  std::uint64_t count(const std::string& name) const { return get<std::uint64_t>(name); }
  bool flag(const std::string& name) const { return get<std::uint64_t>(name) != 0; }

  const std::map<std::string, Entry>& entries() const { return entries_; }

 private:
  std::map<std::string, Entry> entries_;
};

// One checkpoint: the run loop's counters, the System's state, the integrator's state.
struct Checkpoint {
  StateRecord run;
  StateRecord system;
  StateRecord integrator;
};

}  // namespace dem
