#include "facecast/formats/fba_file.hpp"

#include "facecast/formats/ogg_container.hpp"

#include <cerrno>
#include <cstring>
#include <fstream>
#include <stdexcept>

namespace facecast::formats {

void write_binary_file(const std::filesystem::path& path, const std::vector<std::uint8_t>& bytes) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(path.string() + ": cannot create: " + std::strerror(errno));
    out.write(reinterpret_cast<const char*>(bytes.data()),
              static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) throw std::runtime_error(path.string() + ": write error");
}

codec::FapTrack track_from_planes(const std::vector<codec::FbaFrame>& planes, double fps) {
    codec::FapTrack track;
    track.fps = fps;
    track.frames.reserve(planes.size());
    for (const codec::FbaFrame& p : planes) track.frames.push_back({p.number, p.faps});
    return track;
}

FacePlaneReader::FacePlaneReader(const std::filesystem::path& path) {
    raw_ = open_input_file(path);
    file_size_ = std::filesystem::file_size(path);
    char magic[4] = {};
    raw_.read(magic, 4);
    const bool ogg = raw_.gcount() == 4 && std::memcmp(magic, "OggS", 4) == 0;
    raw_.clear();
    raw_.seekg(0);
    if (!ogg) return;
    raw_.close();
    ogg_ = std::make_unique<OggReader>(path);
    if (!ogg_->fba()) throw std::runtime_error(path.string() + ": the Ogg file has no FBA stream");
}

FacePlaneReader::~FacePlaneReader() = default;
FacePlaneReader::FacePlaneReader(FacePlaneReader&&) noexcept = default;
FacePlaneReader& FacePlaneReader::operator=(FacePlaneReader&&) noexcept = default;

codec::FapInterpolation FacePlaneReader::interpolation() const {
    if (!ogg_) return {};
    const auto info = ogg_->fba();
    return info ? info->interpolation : codec::FapInterpolation{};
}

bool FacePlaneReader::feed() {
    if (ogg_) {
        while (auto p = ogg_->next())
            if (p->kind == OggPacket::Kind::Fba) {
                decoder_.push_bits(p->data, p->bit_count);
                return true;
            }
        return false;
    }
    std::uint8_t chunk[1 << 16];
    raw_.read(reinterpret_cast<char*>(chunk), sizeof chunk);
    const auto n = static_cast<std::size_t>(raw_.gcount());
    if (n == 0) return false;
    decoder_.push(std::span<const std::uint8_t>(chunk, n));
    return true;
}

std::optional<codec::FbaFrame> FacePlaneReader::next() {
    for (;;) {
        if (auto f = decoder_.next()) return f;
        if (finished_) return std::nullopt;
        if (!feed()) {
            decoder_.finish();
            finished_ = true;
        }
    }
}

namespace {

codec::FapTrack read_planes(FacePlaneReader reader, const std::filesystem::path& path,
                            std::vector<codec::FbaFrame>* planes) {
    std::vector<codec::FbaFrame> decoded;
    while (auto p = reader.next()) decoded.push_back(std::move(*p));
    double fps = 25.0;
    for (const codec::FbaFrame& p : decoded)
        if (p.frame_rate) {
            fps = p.frame_rate->hz();
            break;
        }
    codec::FapTrack track = track_from_planes(decoded, fps);
    track.name = path.stem().string();
    if (planes) *planes = std::move(decoded);
    return track;
}

}  // namespace

codec::FapTrack read_fba_file(const std::filesystem::path& path,
                              std::vector<codec::FbaFrame>* planes) {
    return read_planes(FacePlaneReader(path), path, planes);
}

std::vector<std::uint8_t> read_face_stream(const std::filesystem::path& path) {
    std::vector<std::uint8_t> bytes = read_binary_file(path);
    if (bytes.size() < 4 || std::memcmp(bytes.data(), "OggS", 4) != 0) return bytes;
    OggReader reader(std::move(bytes), path.string());
    if (!reader.fba()) throw std::runtime_error(path.string() + ": the Ogg file has no FBA stream");
    codec::BitChunk stream;
    while (auto p = reader.next())
        if (p->kind == OggPacket::Kind::Fba)
            codec::append_bits(stream, {std::move(p->data), p->bit_count});
    return stream.bytes;
}

codec::FapTrack read_face_track(const std::filesystem::path& path,
                                std::vector<codec::FbaFrame>* planes) {
    return read_planes(FacePlaneReader(path), path, planes);
}

void write_fba_file(const std::filesystem::path& path, const codec::FapTrack& track,
                    const codec::FbaEncoderOptions& options,
                    std::vector<codec::EncodeEvent>* events) {
    write_binary_file(path, codec::encode_track(track, options, events));
}

}  // namespace facecast::formats
