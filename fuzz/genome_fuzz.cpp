// parse_genome (evolution/genome.hpp) on arbitrary text: it returns a valid genome or
// throws GenomeError, nothing else; an accepted genome round-trips through to_text.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "evolution/genome.hpp"
#include "fuzz/fuzz_check.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace regait::evolution;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const Genome genome = parse_genome(text);
    FUZZ_CHECK(genome.size() <= static_cast<std::size_t>(kMaxGenomeLength));
    FUZZ_CHECK(parse_genome(to_text(genome)) == genome);
    (void)to_listing(genome);
    FUZZ_CHECK(content_hash(genome).size() == 64);
  } catch (const GenomeError&) {
    // refused, with a message: what a bad genome file gets
  }
  return 0;
}
