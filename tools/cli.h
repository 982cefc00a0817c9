// The one convention every colmap-lidar program follows for its command line:
// flags in COLMAP's --Section.option style, declared as tables (data: name,
// the option it sets, help), an old spelling still accepted with a
// deprecation warning, and the exit status of a parse.
#pragma once

#include <cstdint>
#include <iostream>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include <CLI/CLI.hpp>

namespace colmap_lidar {

// What a flag sets.
using FlagTarget = std::variant<int*, double*, bool*, uint64_t*, std::string*>;

// One row of a flag table. An option takes a value (booleans as 0 or 1, as
// COLMAP's do); a switch (`is_switch`) takes none and sets its bool to true.
// A required option (a path the command cannot go without) shows no default.
struct Flag {
  std::string name;  // "--Section.option"
  FlagTarget target;
  std::string help;
  bool is_switch = false;
  std::vector<std::string> choices = {};  // allowed values of a string option
  bool required = false;
};

// A required path option: Flag{name, target, help} with `required` set.
inline Flag Required(std::string name, std::string* target, std::string help) {
  Flag flag{std::move(name), target, std::move(help)};
  flag.required = true;
  return flag;
}
using FlagTable = std::vector<Flag>;

// An old spelling, still accepted for now: it sets what `replacement` sets
// (given a value when `sets` is empty, else `sets` itself, for old value-less
// switches such as --no_cycle_check), and prints a deprecation warning.
struct DeprecatedFlag {
  std::string name;         // "--grid_resolution"
  std::string replacement;  // "--Validation.grid_resolution"
  FlagTarget target;
  std::optional<bool> sets = std::nullopt;  // a value-less old switch: the value it gives
};
using DeprecatedFlagTable = std::vector<DeprecatedFlag>;

// Registers every row of `table` on `app`, each with its default in the help.
inline void AddFlags(CLI::App* app, const FlagTable& table) {
  for (const Flag& flag : table) {
    std::visit(
        [&](auto* target) {
          using T = std::remove_pointer_t<decltype(target)>;
          if constexpr (std::is_same_v<T, bool>) {
            if (flag.is_switch) {
              app->add_flag(flag.name, *target, flag.help);
              return;
            }
          }
          CLI::Option* option = app->add_option(flag.name, *target, flag.help);
          if (flag.required) {
            option->required();
          } else {
            option->capture_default_str();
          }
          if (!flag.choices.empty()) option->check(CLI::IsMember(flag.choices));
        },
        flag.target);
  }
}

// The old spellings of a program, hidden from --help. Each one used sets its
// target and prints "warning: --old is deprecated; use --new".
class DeprecatedFlags {
 public:
  DeprecatedFlags(CLI::App* app, DeprecatedFlagTable table) : app_(app), table_(std::move(table)) {
    for (const DeprecatedFlag& old : table_) {
      const std::string help = "deprecated: " + old.replacement;
      CLI::Option* option =
          old.sets ? app_->add_flag(old.name, help)
                   : std::visit([&](auto* target) { return app_->add_option(old.name, *target, help); },
                                old.target);
      option->group("");  // hidden from --help
    }
  }

  // After parsing: the value-less old switches take effect, and each old
  // spelling used is warned about on `err`.
  void Apply(std::ostream& err) const {
    for (const DeprecatedFlag& old : table_) {
      if (app_->count(old.name) == 0) continue;
      err << "warning: " << old.name << " is deprecated; use " << old.replacement;
      if (old.sets) {
        if (bool* const* target = std::get_if<bool*>(&old.target)) **target = *old.sets;
        err << " " << (*old.sets ? 1 : 0);
      }
      err << "\n";
    }
  }

 private:
  CLI::App* app_;
  DeprecatedFlagTable table_;
};

// Parses the command line. Returns nullopt when the program should go on,
// else the exit status to return at once: 0 after --help, 2 for a usage
// error (CLI11 has printed the message).
inline std::optional<int> ParseCommandLine(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
    return std::nullopt;
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
}

}  // namespace colmap_lidar
