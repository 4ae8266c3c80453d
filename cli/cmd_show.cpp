#include <iostream>

#include "cli/cli_args.hpp"
#include "cli/commands.hpp"
#include "evolution/genome.hpp"

namespace regait::cli {

int cmd_show(int argc, char** argv) {
  ArgParser args("show", "Prints a genome file (the paper's comma form) as a C-style listing.");
  args.positional("FILE", "a genome file: 4 comma-separated integers per line");
  if (!args.parse(argc, argv)) return 0;
  const evolution::Genome genome = evolution::load_genome_file(args.positionals()[0]);
  std::cout << evolution::to_listing(genome);
  return 0;
}

}  // namespace regait::cli
