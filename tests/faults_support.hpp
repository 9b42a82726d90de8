#pragma once
// Helpers of the fault tests: the lodestar binary as a child process (with a file-size limit, or signalled part
// way), and strict readers of the run outputs (every line must carry all its fields).
#include <doctest/doctest.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace lodestar::test {

inline std::string lodestar_binary() { return std::string(LODESTAR_BINARY_DIR) + "/bin/lodestar"; }

/// A child process running the lodestar binary; stdout and stderr go to files.
struct Child {
    pid_t pid = -1;
    std::filesystem::path out_path, err_path;
    int status = -1;  ///< raw wait status once finished

    /// Starts `lodestar args...`; `fsize_limit` > 0 sets RLIMIT_FSIZE (bytes) in the child.
    Child(const std::vector<std::string>& args, const std::filesystem::path& log_stem, rlim_t fsize_limit = 0)
        : out_path(log_stem.string() + ".out"), err_path(log_stem.string() + ".err") {
        std::vector<std::string> argv_storage = {lodestar_binary()};
        argv_storage.insert(argv_storage.end(), args.begin(), args.end());
        std::vector<char*> argv;
        for (auto& a : argv_storage) argv.push_back(a.data());
        argv.push_back(nullptr);
        pid = ::fork();
        REQUIRE(pid >= 0);
        if (pid == 0) {
            const int out = ::open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
            const int err = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
            ::dup2(out, 1);
            ::dup2(err, 2);
            if (fsize_limit > 0) {
                rlimit limit{fsize_limit, fsize_limit};
                ::setrlimit(RLIMIT_FSIZE, &limit);
            }
            ::execv(argv[0], argv.data());
            ::_exit(127);
        }
    }
    ~Child() {
        if (pid > 0 && status == -1) {
            ::kill(pid, SIGKILL);
            ::waitpid(pid, &status, 0);
        }
    }
    Child(const Child&) = delete;
    Child& operator=(const Child&) = delete;

    /// Waits for the exit (at most `timeout_s`, then SIGKILL); the exit status, or -signal when killed by one.
    int wait(double timeout_s = 60.0) {
        const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
        while (status == -1) {
            int raw = 0;
            const pid_t r = ::waitpid(pid, &raw, WNOHANG);
            if (r == pid) {
                status = raw;
                break;
            }
            if (std::chrono::steady_clock::now() > deadline) {
                ::kill(pid, SIGKILL);
                ::waitpid(pid, &raw, 0);
                status = raw;
                FAIL("child did not finish within " << timeout_s << " s");
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
        }
        return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
    }
    bool running() {
        if (status != -1) return false;
        int raw = 0;
        if (::waitpid(pid, &raw, WNOHANG) == pid) {
            status = raw;
            return false;
        }
        return true;
    }
    void signal(int signo) const { ::kill(pid, signo); }
    std::string out() const { return slurp(out_path); }
    std::string err() const { return slurp(err_path); }
    static std::string slurp(const std::filesystem::path& p) {
        std::ifstream in(p, std::ios::binary);
        std::stringstream s;
        s << in.rdbuf();
        return s.str();
    }
};

/// Lines of a text file; CHECKs that the file ends with a newline (no torn last line).
inline std::vector<std::string> complete_lines(const std::filesystem::path& path) {
    const std::string text = Child::slurp(path);
    std::vector<std::string> lines;
    if (text.empty()) return lines;
    CHECK_MESSAGE(text.back() == '\n', path.string() << " ends in a torn line");
    std::istringstream in(text);
    for (std::string line; std::getline(in, line);) lines.push_back(line);
    return lines;
}

inline std::vector<std::string> split(const std::string& line, char sep) {
    std::vector<std::string> out;
    std::string field;
    std::istringstream in(line);
    while (std::getline(in, field, sep)) out.push_back(field);
    if (!line.empty() && line.back() == sep) out.emplace_back();
    return out;
}

inline std::vector<std::string> words(const std::string& line) {
    std::vector<std::string> out;
    std::istringstream in(line);
    for (std::string w; in >> w;) out.push_back(w);
    return out;
}

/// Data rows of frames.csv, each checked to have the header's 17 fields and a numeric seq.
inline std::size_t check_frames_csv(const std::filesystem::path& path) {
    const auto lines = complete_lines(path);
    REQUIRE(!lines.empty());
    CHECK(lines[0].rfind("seq,stamp_s,status,", 0) == 0);
    const std::size_t fields = split(lines[0], ',').size();
    CHECK(fields == 18);
    for (std::size_t i = 1; i < lines.size(); ++i) {
        CAPTURE(lines[i]);
        CHECK(split(lines[i], ',').size() == fields);
        CHECK(std::stoull(split(lines[i], ',')[0]) == i - 1);
    }
    return lines.size() - 1;
}

/// Poses of trajectory.tum, each checked to have 8 numbers and a stamp after the previous one.
inline std::size_t check_tum(const std::filesystem::path& path) {
    std::size_t poses = 0;
    double previous = -1.0;
    for (const auto& line : complete_lines(path)) {
        if (line.empty() || line[0] == '#') continue;
        const auto w = words(line);
        CHECK(w.size() == 8);
        for (const auto& x : w) CHECK_NOTHROW((void)std::stod(x));
        if (!w.empty()) {
            const double stamp = std::stod(w[0]);
            CHECK(stamp > previous);
            previous = stamp;
        }
        ++poses;
    }
    return poses;
}

/// Poses of trajectory.kitti (12 numbers each) and their times file (1 number each); returns the pose count.
inline std::size_t check_kitti(const std::filesystem::path& poses_path, const std::filesystem::path& times_path) {
    std::size_t poses = 0;
    for (const auto& line : complete_lines(poses_path)) {
        CHECK(words(line).size() == 12);
        ++poses;
    }
    std::size_t times = 0;
    for (const auto& line : complete_lines(times_path)) {
        CHECK(words(line).size() == 1);
        ++times;
    }
    CHECK(times == poses);
    return poses;
}

/// A binary PCD of x y z intensity: the header's POINTS and the data size agree.
inline void check_pcd(const std::filesystem::path& path) {
    const std::string bytes = Child::slurp(path);
    const auto data = bytes.find("DATA binary\n");
    REQUIRE(data != std::string::npos);
    const auto points_at = bytes.find("\nPOINTS ");
    REQUIRE(points_at != std::string::npos);
    const std::size_t points = std::stoull(bytes.substr(points_at + 8));
    CHECK(bytes.size() - (data + 12) == points * 16);
}

/// Whether a PNG file is whole: signature at the start, IEND chunk at the end.
inline bool png_is_whole(const std::filesystem::path& path) {
    const std::string b = Child::slurp(path);
    return b.size() > 20 && b.compare(1, 3, "PNG") == 0 && b.compare(b.size() - 8, 4, "IEND") == 0;
}

/// Checks every output present in `out` parses completely and no temporary file is left; returns summary.json
/// when present.
inline std::optional<nlohmann::json> check_outputs(const std::filesystem::path& out) {
    namespace fs = std::filesystem;
    for (const auto& entry : fs::directory_iterator(out)) {
        CAPTURE(entry.path().string());
        CHECK(entry.path().extension() != ".tmp");
    }
    if (fs::exists(out / "frames.csv")) check_frames_csv(out / "frames.csv");
    if (fs::exists(out / "skipped_frames.txt"))
        for (const auto& line : complete_lines(out / "skipped_frames.txt")) CHECK(line.rfind("frame ", 0) == 0);
    if (fs::exists(out / "trajectory.tum")) check_tum(out / "trajectory.tum");
    if (fs::exists(out / "trajectory.kitti") || fs::exists(out / "trajectory.times.txt")) {
        CHECK(fs::exists(out / "trajectory.kitti"));
        if (fs::exists(out / "trajectory.times.txt"))
            check_kitti(out / "trajectory.kitti", out / "trajectory.times.txt");
    }
    if (fs::exists(out / "map.pcd")) check_pcd(out / "map.pcd");
    if (fs::exists(out / "trajectory.png")) CHECK(png_is_whole(out / "trajectory.png"));
    if (fs::exists(out / "config.yaml")) CHECK(Child::slurp(out / "config.yaml").back() == '\n');
    if (!fs::exists(out / "summary.json")) return std::nullopt;
    nlohmann::json s;
    CHECK_NOTHROW(s = nlohmann::json::parse(Child::slurp(out / "summary.json")));
    return s;
}

/// Checks the accounting identity in a summary.json.
inline void check_identity(const nlohmann::json& s) {
    const auto& f = s.at("frames");
    const std::uint64_t read = f.at("read"), processed = f.at("processed"), skipped = f.at("skipped"),
                        dropped = f.at("dropped");
    CHECK(read == processed + skipped + dropped);
    std::uint64_t by_reason = 0;
    for (const auto& [k, v] : f.at("skipped_by_reason").items()) by_reason += v.get<std::uint64_t>();
    CHECK(by_reason == skipped);
    by_reason = 0;
    for (const auto& [k, v] : f.at("dropped_by_reason").items()) by_reason += v.get<std::uint64_t>();
    CHECK(by_reason == dropped);
    CHECK(f.at("reconciled") == true);
    CHECK(s.at("reconciled") == true);
    CHECK(s.at("poses_written").get<std::uint64_t>() == processed + skipped);
}

}  // namespace lodestar::test
