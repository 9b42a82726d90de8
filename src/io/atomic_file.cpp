#include "io/atomic_file.hpp"

#include <fmt/format.h>

#include <cerrno>
#include <cstring>

namespace lodestar::io {

std::filesystem::path temp_path_for(const std::filesystem::path& path) {
    std::filesystem::path tmp = path;
    tmp += ".tmp";
    return tmp;
}

namespace {

void rename_into_place(const std::filesystem::path& from, const std::filesystem::path& to) {
    std::error_code ec;
    std::filesystem::rename(from, to, ec);
    if (ec) {
        std::filesystem::remove(from, ec);
        throw OutputError(fmt::format("{}: cannot rename temporary file into place: {}", to.string(), ec.message()));
    }
}

}  // namespace

void write_file_atomic(const std::filesystem::path& path, std::string_view contents) {
    AtomicOutputFile file(path);
    file.write(contents.data(), contents.size());
    file.commit();
}

AtomicOutputFile::AtomicOutputFile(std::filesystem::path path)
    : path_(std::move(path)), temp_path_(temp_path_for(path_)) {
    stream_.open(temp_path_, std::ios::out | std::ios::binary | std::ios::trunc);
    if (!stream_)
        throw OutputError(fmt::format("{}: cannot create file: {}", temp_path_.string(), std::strerror(errno)));
}

AtomicOutputFile::~AtomicOutputFile() {
    if (committed_) return;
    stream_.close();
    std::error_code ec;
    std::filesystem::remove(temp_path_, ec);
}

void AtomicOutputFile::write(const void* data, std::size_t size) {
    stream_.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
}

void AtomicOutputFile::commit() {
    if (committed_) return;
    stream_.flush();
    const bool ok = static_cast<bool>(stream_);
    stream_.close();
    if (!ok || stream_.fail()) {
        std::error_code ec;
        std::filesystem::remove(temp_path_, ec);
        throw OutputError(fmt::format("{}: write failed", path_.string()));
    }
    rename_into_place(temp_path_, path_);
    committed_ = true;
}

}  // namespace lodestar::io
