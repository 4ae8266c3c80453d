#include "cli/cli_args.hpp"

#include <charconv>
#include <cstdio>
#include <iostream>
#include <sstream>

namespace regait::cli {

ArgParser::ArgParser(std::string command, std::string summary)
    : command_(std::move(command)), summary_(std::move(summary)) {}

ArgParser& ArgParser::option(const std::string& name, const std::string& value_name,
                             const std::string& help) {
  specs_[name] = {value_name, help};
  order_.push_back(name);
  return *this;
}

ArgParser& ArgParser::flag(const std::string& name, const std::string& help) {
  specs_[name] = {"", help};
  order_.push_back(name);
  return *this;
}

ArgParser& ArgParser::positional(const std::string& name, const std::string& help, int min_count,
                                 int max_count) {
  positional_name_ = name;
  positional_help_ = help;
  positional_min_ = min_count;
  positional_max_ = max_count;
  return *this;
}

bool ArgParser::parse(int argc, char** argv) {
  bool only_positionals = false;
  for (int i = 0; i < argc; ++i) {
    std::string arg = argv[i];
    if (only_positionals || arg.size() < 2 || arg.rfind("--", 0) != 0) {
      positionals_.push_back(arg);
      continue;
    }
    if (arg == "--") {
      only_positionals = true;
      continue;
    }
    if (arg == "--help") {
      std::cout << help();
      return false;
    }
    std::string name = arg.substr(2);
    std::optional<std::string> value;
    if (const auto eq = name.find('='); eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    const auto spec = specs_.find(name);
    if (spec == specs_.end()) throw UsageError("unknown option --" + name);
    if (spec->second.value_name.empty()) {
      if (value) throw UsageError("--" + name + " takes no value");
      values_[name] = "";
      continue;
    }
    if (!value) {
      if (i + 1 >= argc) throw UsageError("--" + name + " needs a value (" + spec->second.value_name + ")");
      value = argv[++i];
    }
    values_[name] = *value;
  }
  const int count = static_cast<int>(positionals_.size());
  if (count < positional_min_)
    throw UsageError(positional_name_.empty() ? "missing argument"
                                              : "missing " + positional_name_);
  if (count > positional_max_)
    throw UsageError("unexpected argument '" + positionals_[positional_max_] + "'");
  return true;
}

std::string ArgParser::help() const {
  std::ostringstream out;
  out << "usage: regait " << command_ << (order_.empty() ? "" : " [options]");
  if (!positional_name_.empty()) out << " " << positional_name_;
  out << "\n\n" << summary_ << "\n";
  if (!positional_name_.empty()) out << "\n  " << positional_name_ << "\n      " << positional_help_ << "\n";
  out << "\noptions:\n";
  for (const auto& name : order_) {
    const Spec& s = specs_.at(name);
    std::string left = "--" + name + (s.value_name.empty() ? "" : " " + s.value_name);
    out << "  " << left << "\n      " << s.help << "\n";
  }
  out << "  --help\n      show this help and exit\n";
  return out.str();
}

bool ArgParser::has(const std::string& name) const { return values_.count(name) > 0; }

std::optional<std::string> ArgParser::get(const std::string& name) const {
  const auto it = values_.find(name);
  if (it == values_.end()) return std::nullopt;
  return it->second;
}

std::string ArgParser::get_or(const std::string& name, const std::string& fallback) const {
  return get(name).value_or(fallback);
}

long long ArgParser::get_int(const std::string& name, long long fallback, long long min,
                             long long max) const {
  const auto text = get(name);
  if (!text) return fallback;
  long long value = 0;
  const auto [end, ec] = std::from_chars(text->data(), text->data() + text->size(), value);
  if (ec != std::errc() || end != text->data() + text->size())
    throw UsageError("--" + name + ": expected an integer, got '" + *text + "'");
  if (value < min || value > max)
    throw UsageError("--" + name + ": " + *text + " is out of range " + std::to_string(min) +
                     ".." + std::to_string(max));
  return value;
}

double ArgParser::get_double(const std::string& name, double fallback, double min, double max) const {
  const auto text = get(name);
  if (!text) return fallback;
  double value = 0;
  const auto [end, ec] = std::from_chars(text->data(), text->data() + text->size(), value);
  if (ec != std::errc() || end != text->data() + text->size())
    throw UsageError("--" + name + ": expected a number, got '" + *text + "'");
  if (value < min || value > max) {
    std::ostringstream range;
    range << min << ".." << max;
    throw UsageError("--" + name + ": " + *text + " is out of range " + range.str());
  }
  return value;
}

}  // namespace regait::cli
