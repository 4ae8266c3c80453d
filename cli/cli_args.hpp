// A small command-line parser for regait's subcommands: long options only
// (--name VALUE, --name=VALUE, --flag), positional arguments, generated --help.
#pragma once

#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace regait::cli {

// A bad command line: the message is printed on stderr with the usage line, exit 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class ArgParser {
 public:
  ArgParser(std::string command, std::string summary);

  // An option taking a value, shown in --help as "--name VALUE  help".
  ArgParser& option(const std::string& name, const std::string& value_name, const std::string& help);
  // A flag without a value.
  ArgParser& flag(const std::string& name, const std::string& help);
  // Positional arguments, described for --help ("FILE", "ID...").
  ArgParser& positional(const std::string& name, const std::string& help, int min_count = 1,
                        int max_count = 1);

  // Parses; returns false if --help was asked (the help text was printed to stdout).
  // Throws UsageError for unknown options, missing values or positional counts.
  bool parse(int argc, char** argv);

  std::string help() const;

  bool has(const std::string& name) const;
  std::optional<std::string> get(const std::string& name) const;
  std::string get_or(const std::string& name, const std::string& fallback) const;
  // Typed getters; a value that does not parse throws UsageError naming the option.
  long long get_int(const std::string& name, long long fallback, long long min, long long max) const;
  double get_double(const std::string& name, double fallback, double min, double max) const;
  const std::vector<std::string>& positionals() const { return positionals_; }

 private:
  struct Spec {
    std::string value_name;  // empty for flags
    std::string help;
  };
  std::string command_;
  std::string summary_;
  std::map<std::string, Spec> specs_;
  std::vector<std::string> order_;
  std::string positional_name_;
  std::string positional_help_;
  int positional_min_ = 0;
  int positional_max_ = 0;
  std::map<std::string, std::string> values_;
  std::vector<std::string> positionals_;
};

}  // namespace regait::cli
