// main() for a fuzz target built without libFuzzer (any compiler): runs
// LLVMFuzzerTestOneInput on every file named on the command line, or on every
// regular file inside a directory named there. The CTests fuzz_replay_* use it
// to replay the seed corpus and the saved regression inputs under ASan/UBSan
// in the ordinary test build. A failing input aborts (the target's checks).
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace {

bool run_file(const std::filesystem::path& path) {
  std::ifstream file(path, std::ios::binary);
  if (!file) {
    std::fprintf(stderr, "cannot read %s\n", path.string().c_str());
    return false;
  }
  const std::vector<char> bytes((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  LLVMFuzzerTestOneInput(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  std::size_t inputs = 0;
  for (int i = 1; i < argc; ++i) {
    const std::filesystem::path arg(argv[i]);
    if (std::filesystem::is_directory(arg)) {
      for (const auto& entry : std::filesystem::directory_iterator(arg)) {
        if (!entry.is_regular_file() || entry.path().filename().string().front() == '.') continue;  // .gitkeep, README
        if (entry.path().extension() == ".md") continue;
        if (!run_file(entry.path())) return 2;
        ++inputs;
      }
    } else if (std::filesystem::exists(arg)) {
      if (!run_file(arg)) return 2;
      ++inputs;
    } else {
      std::fprintf(stderr, "no such file or directory: %s\n", argv[i]);
      return 2;
    }
  }
  std::printf("replayed %zu inputs\n", inputs);
  // An empty replay proves nothing: the seed corpus must be there.
  return inputs > 0 ? 0 : 3;
}
