#include "facecast/formats/fba_file.hpp"

#include "facecast/formats/ogg_container.hpp"

#include <cerrno>
#include <cstring>
#include <fstream>
#include <stdexcept>

namespace facecast::formats {

std::vector<std::uint8_t> read_binary_file(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error(path.string() + ": cannot open: " + std::strerror(errno));
    std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                                    std::istreambuf_iterator<char>());
    if (in.bad()) throw std::runtime_error(path.string() + ": read error");
    return bytes;
}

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

namespace {

codec::FapTrack decode_to_track(const std::vector<std::uint8_t>& bytes,
                                const std::filesystem::path& path,
                                std::vector<codec::FbaFrame>* planes) {
    std::vector<codec::FbaFrame> decoded = codec::decode_stream(bytes);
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
    return decode_to_track(read_binary_file(path), path, planes);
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
    return decode_to_track(read_face_stream(path), path, planes);
}

void write_fba_file(const std::filesystem::path& path, const codec::FapTrack& track,
                    const codec::FbaEncoderOptions& options,
                    std::vector<codec::EncodeEvent>* events) {
    write_binary_file(path, codec::encode_track(track, options, events));
}

}  // namespace facecast::formats
