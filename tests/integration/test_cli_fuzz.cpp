// Command-line fuzz of every tool (rigd, rigctl and its subcommands, rig-sim, rig-synth,
// rig-estimate): random argument lists built from each tool's own --help (its options and their
// metavariables, rigctl's subcommands, their positionals and choices), with values valid,
// mistyped, out of range, empty, huge, garbage bytes, or files of the wrong kind; unknown
// options, missing values, --opt=value forms. Invariants per run (docs/hardening.md §5):
//   - the tool ends by itself: never by a signal (an uncaught exception aborts), never hangs;
//   - its exit status is one its --help documents ("exit status: 0 ..., 2 ...", else 0 and 2);
//   - a non-zero status comes with a message, and no output holds an uncaught exception's or a
//     sanitizer's text.
// Runs that could legitimately go on are kept short by construction: rigd on a good bench is
// always also given --dry-run, --list-ports, --version or --help (it would serve otherwise);
// rig-sim on a good config counts as started once it prints READY; rigctl's default address is
// a port nobody listens on, so no rigd on this machine is touched.
// RIG_CLI_FUZZ_CASES sets the runs per tool (default 120), RIG_CLI_FUZZ_SEED the seed.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <regex>
#include <set>

#include "child_process.hpp"

namespace {

namespace fs = std::filesystem;
using Rng = std::mt19937_64;

const std::string kBin = RIG_BIN_DIR;
const std::string kSrc = RIG_SOURCE_DIR;
constexpr double kHangS = 120;  // bounds a failure only: a run normally ends in well under 1 s

struct Option {
  std::string name, metavar;
  std::vector<std::string> choices;
};

struct Positional {
  std::string metavar;
  std::vector<std::string> choices;
};

// One command line's grammar: the tool (and subcommand), its options and positionals, the exit
// statuses its help documents.
struct Grammar {
  std::vector<std::string> prefix;  // binary [subcommand]
  std::vector<Option> options;
  std::vector<Positional> positionals;
  std::set<int> statuses;
};

std::string help_of(const std::vector<std::string>& argv) {
  auto a = argv;
  a.push_back("--help");
  rig::test::ChildProcess p(a);
  REQUIRE(p.wait(kHangS) == 0);
  return p.text();
}

std::vector<std::string> split_choices(const std::string& s) {
  std::vector<std::string> out;
  std::size_t at = 0;
  while (at <= s.size()) {
    const auto comma = std::min(s.find(',', at), s.size());
    out.push_back(s.substr(at, comma - at));
    at = comma + 1;
  }
  return out;
}

// Every "--name [METAVAR][:{a,b}]" in the help text, first mention with a metavariable winning.
std::vector<Option> options_in(const std::string& help) {
  static const std::regex re(
      R"((?:^|[\s,\[])(--[a-z][a-z0-9-]*)(?:[ =]([A-Z][A-Z0-9_:.|]*|[a-z]+(?:\|[a-z]+)+))?(?::\{([^}]*)\})?)");
  std::map<std::string, Option> by_name;
  std::vector<std::string> order;
  for (std::sregex_iterator it(help.begin(), help.end(), re), end; it != end; ++it) {
    Option o{(*it)[1], (*it)[2], (*it)[3].matched ? split_choices((*it)[3]) : std::vector<std::string>{}};
    auto [at, fresh] = by_name.try_emplace(o.name, o);
    if (fresh) order.push_back(o.name);
    if (at->second.metavar.empty() && !o.metavar.empty()) at->second = o;
  }
  std::vector<Option> out;
  for (const auto& n : order) out.push_back(by_name[n]);
  return out;
}

// CLI11's "Positionals:" block ("  NAME TEXT:{a,b} REQUIRED ..."), else the usage line's
// upper-case words that are not an option's metavariable.
std::vector<Positional> positionals_in(const std::string& help) {
  std::vector<Positional> out;
  static const std::regex block(R"(\n  ([A-Z][A-Z|_]*) [A-Z]+(?::\{([^}]*)\})?)");
  const auto from = help.find("Positionals:");
  if (from != std::string::npos) {
    const std::string part = help.substr(from, help.find("\n\n", from) - from);
    for (std::sregex_iterator it(part.begin(), part.end(), block), end; it != end; ++it)
      out.push_back({(*it)[1], (*it)[2].matched ? split_choices((*it)[2]) : std::vector<std::string>{}});
    return out;
  }
  std::istringstream usage(help.substr(0, help.find('\n')));
  std::string word, previous;
  while (usage >> word) {
    const bool upper = std::regex_match(word, std::regex("[A-Z][A-Z_]*"));
    if (upper && previous.rfind("-", 0) != 0 && word != "OPTIONS" && word != "SUBCOMMAND") out.push_back({word, {}});
    previous = word;
  }
  return out;
}

std::set<int> statuses_in(const std::string& help) {
  std::string lower = help;
  for (auto& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  const auto at = lower.find("exit status:");
  if (at == std::string::npos) return {0, 2};
  std::set<int> out;
  static const std::regex code(R"((?:^|[:,] *|\n +)(\d) )");
  const std::string tail = help.substr(at + 11, 400);  // from the ':'

  for (std::sregex_iterator it(tail.begin(), tail.end(), code), end; it != end; ++it) out.insert(std::stoi((*it)[1]));
  return out;
}

Grammar grammar_of(std::vector<std::string> prefix, const std::vector<Option>& inherited = {}) {
  const std::string help = help_of(prefix);
  Grammar g{std::move(prefix), options_in(help), positionals_in(help), statuses_in(help)};
  g.options.insert(g.options.end(), inherited.begin(), inherited.end());
  return g;
}

// rigctl's subcommands: the words of its "Subcommands:" block.
std::vector<std::string> subcommands_in(const std::string& help) {
  std::vector<std::string> out;
  const auto from = help.find("Subcommands:");
  if (from == std::string::npos) return out;
  static const std::regex line(R"(\n  ([a-z][a-z-]*) )");
  const std::string part = help.substr(from, help.find("\n\n", from) - from);
  for (std::sregex_iterator it(part.begin(), part.end(), line), end; it != end; ++it) out.push_back((*it)[1]);
  return out;
}

// The files the path values point at, in a fresh directory that is also the tools' cwd (so a
// relative or empty output prefix lands there too).
struct Sandbox {
  fs::path dir;
  std::string bench, sweep, log, sim_config;  // good files: bench (database inside dir), sweep, recording
  std::vector<std::string> paths;

  // Every file offered is a copy in dir: a tool given a fixture as its output (rig-estimate
  // --out) would overwrite it, and did, before the copies.
  Sandbox() {
    dir = fs::temp_directory_path() / ("batrig-cli-fuzz-" + std::to_string(::getpid()));
    fs::remove_all(dir);
    fs::create_directories(dir / "dir");
    fs::create_directories(dir / "out");
    fs::current_path(dir);
    fs::copy(kSrc + "/fixtures/surfaces", dir / "surfaces", fs::copy_options::recursive);
    fs::copy_file(kSrc + "/fixtures/sim.json", dir / "sim.json");
    fs::copy_file(kSrc + "/fixtures/sweeps/demo.json", dir / "demo.json");
    fs::copy_file(kSrc + "/protocols/vectors/redswallow_chirp_amp.rslog", dir / "chirp_amp.rslog");
    write("empty", "");
    write("garbage", std::string("\x00\xff{\"\n\x7f[", 8) + std::string(300, '\x9c'));
    write("array.json", "[1, 2, 3]\n");
    std::ifstream in(kSrc + "/fixtures/bench-sim.json");
    std::string good((std::istreambuf_iterator<char>(in)), {});
    write("truncated.json", good.substr(0, good.size() / 2));
    const auto db = good.find("build/batrig-sim.sqlite");
    REQUIRE(db != std::string::npos);
    good.replace(db, 23, (dir / "bench.sqlite").string());
    bench = write("bench.json", good);  // its sim_config, sim.json, is the copy beside it
    sweep = (dir / "demo.json").string();
    sim_config = (dir / "sim.json").string();
    rig::test::ChildProcess synth({kBin + "/rig-synth", "--duration", "2", "--out", (dir / "rec").string()});
    REQUIRE(synth.wait(kHangS) == 0);
    log = (dir / "rec.rslog").string();
    paths = {log,
             (dir / "rec_truth.csv").string(),
             (dir / "rec_imu.csv").string(),
             (dir / "missing.json").string(),
             (dir / "dir").string(),
             (dir / "empty").string(),
             (dir / "garbage").string(),
             (dir / "array.json").string(),
             (dir / "truncated.json").string(),
             bench,
             sweep,
             (dir / "surfaces" / "table.json").string(),
             (dir / "chirp_amp.rslog").string(),
             (dir / "out" / "x").string(),
             "",
             "-",
             "dir/",
             std::string(5000, 'p'),
             "new\nline",
             "~"};
  }
  ~Sandbox() {
    std::error_code ec;
    fs::current_path(fs::temp_directory_path(), ec);
    fs::remove_all(dir, ec);
  }
  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(dir / name, std::ios::binary) << text;
    return (dir / name).string();
  }
};

template <class T>
const T& pick(const std::vector<T>& v, Rng& rng) {
  return v[std::uniform_int_distribution<std::size_t>(0, v.size() - 1)(rng)];
}

bool chance(Rng& rng, double p) {
  return std::bernoulli_distribution(p)(rng);
}

std::string garbage_token(Rng& rng) {
  std::string s(std::uniform_int_distribution<int>(0, 24)(rng), 'x');
  for (auto& c : s) c = static_cast<char>(std::uniform_int_distribution<int>(1, 255)(rng));  // no NUL in argv
  return s;
}

const std::vector<std::string> kNumbers = {"0",
                                           "1",
                                           "-1",
                                           "2",
                                           "3",
                                           "0.5",
                                           "-0",
                                           "1e308",
                                           "1e-308",
                                           "nan",
                                           "inf",
                                           "-inf",
                                           "1e30",
                                           "99999999999999999999",
                                           "0x10",
                                           "1,5",
                                           " 2",
                                           "2 ",
                                           "abc",
                                           "",
                                           "4.2e",
                                           "+7",
                                           "1e400",
                                           "-1e400",
                                           "18446744073709551616",
                                           "256",  // not 65535: a valid rig-synth --duration that long takes minutes
                                           "32"};
const std::vector<std::string> kStrings = {"",
                                           "x",
                                           "fifo",
                                           "fifo:10",
                                           "rr:99",
                                           "off",
                                           "fifo:-1",
                                           "fifo:1e9",
                                           "off:",
                                           "info",
                                           "trace,stand=debug",
                                           "debug,=x",
                                           "nonsense",
                                           "127.0.0.1:0",
                                           "127.0.0.1:65536",
                                           "[::1]:0",
                                           ":",
                                           "::::",
                                           "sim",
                                           "prompt",
                                           "table",
                                           "carpet",
                                           "velvet",
                                           "alternating",
                                           "pairs",
                                           "shared",
                                           "independent",
                                           "constant",
                                           "static",
                                           "back_and_forth",
                                           "%00",
                                           "\xff\xfe",
                                           "a b",
                                           "-",
                                           "--",
                                           "-x",
                                           "x=y",
                                           std::string(10000, 'a')};
const std::vector<std::string> kUrls = {"http://127.0.0.1:1",
                                        "https://127.0.0.1:1",
                                        "http://[::1]:1",
                                        "http://127.0.0.1:99999",
                                        "ftp://x",
                                        "http://",
                                        "http://:1",
                                        "http://127.0.0.1:1/prefix",
                                        "127.0.0.1:1",
                                        "http://[::1",
                                        "http://user@127.0.0.1:1",
                                        "",
                                        "http://127.0.0.1:1?x",
                                        "https://localhost:1",
                                        "http://127.0.0.1:-5"};
const std::vector<std::string> kJson = {"{}",
                                        "",
                                        "{",
                                        "null",
                                        "[1]",
                                        R"({"stand": 5})",
                                        R"({"stand": "/nonexistent/pty", "evalkit": "/nonexistent/pty2"})"};

bool is_number_metavar(const std::string& m) {
  static const std::set<std::string> kinds = {"N", "M", "S", "MPS", "C", "P", "F", "X", "ID", "PRIO", "SECONDS"};
  return kinds.count(m) > 0;
}

std::string value_for(const std::string& metavar, const std::vector<std::string>& choices, const Sandbox& box,
                      Rng& rng) {
  if (!choices.empty() && chance(rng, 0.6)) return pick(choices, rng);
  if (chance(rng, 0.08)) return garbage_token(rng);
  if (is_number_metavar(metavar)) return pick(kNumbers, rng);
  if (metavar == "URL") return pick(kUrls, rng);
  if (metavar == "READY_JSON") return pick(kJson, rng);
  const bool path = metavar.find("FILE") != std::string::npos || metavar.find("DIR") != std::string::npos ||
                    metavar == "PREFIX" || metavar == "SWEEP" || metavar == "LOG";
  if (path) return pick(box.paths, rng);
  return chance(rng, 0.7) ? pick(kStrings, rng) : pick(kNumbers, rng);
}

void add_option(const Option& o, std::vector<std::string>& args, const Sandbox& box, Rng& rng) {
  if (o.metavar.empty()) {
    args.push_back(chance(rng, 0.05) ? o.name + "=" + pick(kStrings, rng) : o.name);
    return;
  }
  const double form = std::uniform_real_distribution<double>(0, 1)(rng);
  if (form < 0.1) {
    args.push_back(o.name);  // its value missing (or the next word taken as one)
  } else if (form < 0.2) {
    args.push_back(o.name + "=" + value_for(o.metavar, o.choices, box, rng));
  } else {
    args.push_back(o.name);
    args.push_back(value_for(o.metavar, o.choices, box, rng));
  }
}

std::vector<std::string> random_args(const Grammar& g, const Sandbox& box, Rng& rng) {
  static const std::vector<std::string> kStray = {"--frobnicate", "-z", "--", "-", "---x", "--benc", "-hv", "--=x"};
  std::vector<std::string> args;
  const int n = std::uniform_int_distribution<int>(0, 6)(rng);
  for (int i = 0; i < n; ++i) {
    const int r = std::uniform_int_distribution<int>(0, 99)(rng);
    if (r < 70 && !g.options.empty()) {
      add_option(pick(g.options, rng), args, box, rng);
    } else if (r < 85 && !g.positionals.empty()) {
      const auto& p = pick(g.positionals, rng);
      args.push_back(value_for(p.metavar == "NAME" ? "FILE" : p.metavar, p.choices, box, rng));
    } else if (r < 93) {
      args.push_back(pick(kStray, rng));
    } else {
      args.push_back(garbage_token(rng));
    }
  }
  return args;
}

void insert_at_random(std::vector<std::string>& args, std::vector<std::string> words, Rng& rng) {
  const auto at = std::uniform_int_distribution<std::size_t>(0, args.size())(rng);
  // Not between an option and its value: only before a word that starts with '-', or at the end.
  std::size_t where = args.size();
  for (std::size_t i = at; i < args.size(); ++i)
    if (args[i].rfind("-", 0) == 0) {
      where = i;
      break;
    }
  args.insert(args.begin() + static_cast<std::ptrdiff_t>(where), words.begin(), words.end());
}

// The tool-specific part: which good arguments to mix in, so the runs also reach past the first
// check into the option parsing and validation that follows a good bench, config or log.
void mix_in_good(const std::string& tool, std::vector<std::string>& args, const Sandbox& box, Rng& rng) {
  if (tool == "rigd" && chance(rng, 0.5)) {
    static const std::vector<std::vector<std::string>> kEnders = {{"--list-ports"}, {"--version"}, {"--help"}};
    insert_at_random(args, {"--bench", box.bench}, rng);
    insert_at_random(args, chance(rng, 0.8) ? std::vector<std::string>{"--dry-run", box.sweep} : pick(kEnders, rng),
                     rng);
  } else if (tool == "rig-sim" && chance(rng, 0.3)) {
    insert_at_random(args, {"--config", box.sim_config, "--ephemeral-ports"}, rng);
  } else if (tool == "rig-synth" && chance(rng, 0.4)) {
    insert_at_random(args, {"--out", (box.dir / "out" / "good").string()}, rng);
  } else if (tool == "rig-estimate" && chance(rng, 0.4)) {
    args.insert(args.begin(), box.log);
  }
}

// rigd with a good bench and nothing that makes it end would serve: not a finding, not run.
// Read as CLI11 does: an option that takes a value takes the next word, whatever it looks like
// ("--bench --help" is a bench named --help), and the last of a repeated option wins.
bool would_serve(const Grammar& g, const std::vector<std::string>& args, const Sandbox& box) {
  std::set<std::string> takes_value;
  for (const auto& o : g.options)
    if (!o.metavar.empty()) takes_value.insert(o.name);
  std::string bench;
  bool ends = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    const std::string name = a.substr(0, a.find('='));
    const bool inline_value = name.size() < a.size();
    if (name == "--bench") bench = inline_value ? a.substr(name.size() + 1) : (i + 1 < args.size() ? args[i + 1] : "");
    ends =
        ends || name == "--dry-run" || name == "--list-ports" || name == "--version" || name == "--help" || a == "-h";
    if (takes_value.count(name) && !inline_value) ++i;  // its value
  }
  return bench == box.bench && !ends;
}

std::string shown(const std::vector<std::string>& argv) {
  std::string s;
  for (const auto& a : argv) s += (s.empty() ? "" : " ") + ("'" + (a.size() > 80 ? a.substr(0, 80) + "..." : a) + "'");
  return s;
}

// What is wrong with one run's ending, or "".
std::string problem(const Grammar& g, int status, bool started, const std::string& out) {
  for (const char* bad : {"terminate called", "what():", "AddressSanitizer", "LeakSanitizer",
                          "runtime error:", "ThreadSanitizer", "Assertion", "Segmentation"})
    if (out.find(bad) != std::string::npos) return std::string("output holds '") + bad + "'";
  if (started) return "";
  if (status < 0) return "ended by a signal or still running after " + std::to_string(static_cast<int>(kHangS)) + " s";
  if (!g.statuses.count(status)) return "exit status " + std::to_string(status) + " is not documented";
  if (status != 0 && out.find_first_not_of(" \n\t") == std::string::npos)
    return "exit status " + std::to_string(status) + " without a message";
  return "";
}

struct Tally {
  int runs = 0, started = 0, skipped = 0;
  std::map<int, int> by_status;
};

void fuzz_grammar(const std::string& tool, const Grammar& g, int cases, const Sandbox& box, Rng& rng, Tally& tally) {
  for (int i = 0; i < cases; ++i) {
    auto args = random_args(g, box, rng);
    mix_in_good(tool, args, box, rng);
    if (tool == "rigd" && would_serve(g, args, box)) {
      ++tally.skipped;
      continue;
    }
    std::vector<std::string> argv = g.prefix;
    argv.insert(argv.end(), args.begin(), args.end());
    rig::test::ChildProcess p(argv);
    bool started = tool == "rig-sim" && p.read_until("READY", kHangS);
    const int status = started ? 0 : p.wait(kHangS);
    const std::string why = problem(g, status, started, p.text());
    INFO(shown(argv) << "\n-> exit " << status << ", output:\n" << p.text().substr(0, 2000));
    CHECK(why.empty());
    if (!why.empty()) FAIL_CHECK(why);
    ++tally.runs;
    tally.started += started;
    ++tally.by_status[status];
  }
}

int env_int(const char* name, int def) {
  const char* v = std::getenv(name);
  return v && *v ? std::atoi(v) : def;
}

// The environment the tools see: no real rigd, proxy or token reached by a default.
void quiet_environment() {
  ::setenv("RIGD_URL", "http://127.0.0.1:1", 1);
  for (const char* v : {"RIGD_TOKEN", "RIGD_TOKEN_FILE", "RIGD_CACERT", "http_proxy", "https_proxy", "HTTP_PROXY",
                        "HTTPS_PROXY", "no_proxy", "RIG_SCHED", "RIGD_DATA_DIR"})
    ::unsetenv(v);
  const int null_in = ::open("/dev/null", O_RDONLY);  // --operator prompt must not wait for a person
  REQUIRE(null_in >= 0);
  ::dup2(null_in, 0);
  ::close(null_in);
}

}  // namespace

TEST_CASE("every tool's command line ends with a documented status and a message, whatever it is given") {
  quiet_environment();
  const Sandbox box;
  const int cases = env_int("RIG_CLI_FUZZ_CASES", 120);
  Rng rng(static_cast<std::uint64_t>(env_int("RIG_CLI_FUZZ_SEED", 12)));
  for (const std::string tool : {"rigd", "rig-sim", "rig-synth", "rig-estimate", "rigctl"}) {
    const std::string bin = kBin + "/" + tool;
    std::vector<Grammar> grammars{grammar_of({bin})};
    if (tool == "rigctl") {
      for (const auto& sub : subcommands_in(help_of({bin})))
        grammars.push_back(grammar_of({bin, sub}, grammars[0].options));
      REQUIRE(grammars.size() > 10);
    }
    REQUIRE(grammars[0].options.size() >= 3);  // the help was read
    Tally tally;
    const int each = std::max(1, cases / static_cast<int>(grammars.size()));
    for (const auto& g : grammars) fuzz_grammar(tool, g, tool == "rigctl" ? std::max(each, 8) : cases, box, rng, tally);
    std::string statuses;
    for (auto [s, n] : tally.by_status) statuses += " " + std::to_string(s) + ":" + std::to_string(n);
    WARN(tool << ": " << tally.runs << " runs (" << tally.started << " started and stopped, " << tally.skipped
              << " would serve), exit statuses" << statuses);
    CHECK(tally.by_status.size() >= 2);  // the mix reached both good and refused command lines
  }
}
