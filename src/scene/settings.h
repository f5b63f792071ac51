// The seam between the scene file and the parts that own a section of it (a solver's settings):
// a strict reader of one JSON object and a writer back, neither exposing JSON. Every message
// names the file and the field's full path; a field that was never read is an error.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace caustica {

/// Reads the fields of one object of the scene file. `allowed` texts complete messages such as
/// "scene.json: solver.iterations: -1 is not allowed: an integer in [1, 100000]".
class SettingsReader {
 public:
  virtual ~SettingsReader() = default;

  virtual bool has(const std::string& key) const = 0;
  /// A finite number in [lo, hi] ((lo, hi] when `lo_open`), or `def` when absent.
  virtual double number(const std::string& key, double lo, double hi, bool lo_open,
                        const char* allowed, double def) = 0;
  /// An integer in [lo, hi], or `def` when absent.
  virtual int integer(const std::string& key, int lo, int hi, const char* allowed, int def) = 0;
  /// One of `choices`, or `def` when absent.
  virtual std::string choice(const std::string& key, const std::vector<std::string>& choices,
                             const std::string& def) = 0;
  virtual bool boolean(const std::string& key, bool def) = 0;
  /// A non-negative integer (seeds).
  virtual uint64_t unsignedInteger(const std::string& key, uint64_t def) = 0;
  /// The object under `key` (which must be present), read the same way.
  virtual std::unique_ptr<SettingsReader> object(const std::string& key) = 0;
  /// Throws for the first field that was never read, listing `known`.
  virtual void rejectUnknown(const std::string& known) const = 0;
};

/// Writes fields of one object (scene_adjusted.json, metrics.json's copy of the scene).
class SettingsWriter {
 public:
  virtual ~SettingsWriter() = default;
  virtual void number(const std::string& key, double v) = 0;
  virtual void integer(const std::string& key, int64_t v) = 0;
  virtual void string(const std::string& key, const std::string& v) = 0;
  virtual void boolean(const std::string& key, bool v) = 0;
  /// A nested object under `key`; valid until the next call on this writer.
  virtual SettingsWriter& object(const std::string& key) = 0;
};

/// A solver's own settings, parsed from the scene's "solver" section by the solver's entry in
/// the registry (solver/registry.h). Immutable once parsed; shared by copies of the scene.
class SolverSettings {
 public:
  virtual ~SolverSettings() = default;
  /// Writes the settings as the scene file holds them (beside "name" and "seed").
  virtual void write(SettingsWriter& w) const = 0;
};

/// The solvers the scene parser knows: each reads its own fields of the "solver" section.
class SolverCatalog {
 public:
  virtual ~SolverCatalog() = default;
  /// The names, in the registry's order.
  virtual std::vector<std::string> names() const = 0;
  /// Parses the settings of the solver called `name` (a name from names()); reads only its own
  /// fields (the caller rejects the rest).
  virtual std::shared_ptr<const SolverSettings> parse(const std::string& name,
                                                      SettingsReader& r) const = 0;
  /// The fields parse() reads for `name`, for the message about an unknown field.
  virtual std::string fields(const std::string& name) const = 0;
};

}  // namespace caustica
