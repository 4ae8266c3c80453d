// regait: the command-line entry point. Dispatches to a subcommand; every subcommand
// has --help; errors go to stderr (bad usage or input: exit 2).
#include <cstring>
#include <exception>
#include <iostream>
#include <string>

#include "base/log.hpp"
#include "cli/cli_args.hpp"
#include "cli/cmd_daemon.hpp"
#include "cli/commands.hpp"

namespace {

constexpr const char* kUsage = R"(usage: regait COMMAND [options]

regait evolves walking controllers for a small humanoid robot by linear genetic
programming on an ODE simulation of it.

commands:
  evolve   evolve a controller (steady-state tournament on the simulated robot)
  evolve-gait  evolve a gait table (the paper's evolution strategy) from the hand-made gait
  daemon   run the robot: controller, fault detection, recovery by evolution, hot-swap
  replay   simulate a genome or a gait table and print its outcomes
  show     print a genome file as the paper's C-style listing
  archive  query the genome archive: best, show, lineage, runs, stats, export, import
  repertoire  walkers evolved in advance for body conditions: build, list, export, import
  model    validate or print a robot model, apply faults to it
  bus-emulator  the simulated robot behind a pseudo-terminal, as Dynamixel servos

Run 'regait COMMAND --help' for a command's options.
)";

struct Command {
  const char* name;
  int (*run)(int, char**);
};

constexpr Command kCommands[] = {
    {"evolve", regait::cli::cmd_evolve},
    {"evolve-gait", regait::cli::cmd_evolve_gait},
    {"daemon", regait::cli::cmd_daemon},
    {"replay", regait::cli::cmd_replay},
    {"show", regait::cli::cmd_show},
    {"archive", regait::cli::cmd_archive},
    {"repertoire", regait::cli::cmd_repertoire},
    {"model", regait::cli::cmd_model},
    {"bus-emulator", regait::cli::cmd_bus_emulator},
};

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "help") == 0) {
    std::cout << kUsage;
    return argc < 2 ? 2 : 0;
  }
  for (const Command& command : kCommands) {
    if (std::strcmp(argv[1], command.name) != 0) continue;
    try {
      return command.run(argc - 2, argv + 2);
    } catch (const regait::cli::UsageError& e) {
      std::cerr << "regait " << command.name << ": " << e.what() << "\n"
                << "Try 'regait " << command.name << " --help'.\n";
      return 2;
    } catch (const std::exception& e) {
      std::cerr << "regait " << command.name << ": " << e.what() << "\n";
      return 2;
    }
  }
  std::cerr << "regait: unknown command '" << argv[1] << "'\n\n" << kUsage;
  return 2;
}
