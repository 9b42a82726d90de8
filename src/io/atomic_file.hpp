#pragma once
// Atomic file output: every file is written to "<path>.tmp" and renamed over <path> only when complete, so a
// reader (or a crash) never sees a torn file.
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <string_view>

namespace lodestar::io {

/// A file could not be written; the message names the file and the reason.
struct OutputError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

/// The temporary name used while `path` is being written: "<path>.tmp".
std::filesystem::path temp_path_for(const std::filesystem::path& path);

/// Writes `contents` to `path` atomically (temporary file, then rename). Throws OutputError.
void write_file_atomic(const std::filesystem::path& path, std::string_view contents);

/// An output stream whose file appears under its final name only on commit().
/// Destroying it without commit() removes the temporary file and leaves any previous file at `path` untouched.
/// Not thread-safe; one writer per object.
class AtomicOutputFile {
public:
    /// Opens "<path>.tmp" for writing (binary mode). Throws OutputError when it cannot be created.
    explicit AtomicOutputFile(std::filesystem::path path);
    ~AtomicOutputFile();
    AtomicOutputFile(const AtomicOutputFile&) = delete;
    AtomicOutputFile& operator=(const AtomicOutputFile&) = delete;

    /// The stream to write to.
    std::ostream& stream() { return stream_; }
    template <class T>
    AtomicOutputFile& operator<<(const T& value) {
        stream_ << value;
        return *this;
    }
    /// Writes raw bytes.
    void write(const void* data, std::size_t size);

    /// Flushes, closes and renames the temporary file to `path`. Throws OutputError on any write error.
    void commit();
    bool committed() const { return committed_; }
    const std::filesystem::path& path() const { return path_; }
    const std::filesystem::path& temp_path() const { return temp_path_; }

private:
    std::filesystem::path path_;
    std::filesystem::path temp_path_;
    std::ofstream stream_;
    bool committed_ = false;
};

}  // namespace lodestar::io
