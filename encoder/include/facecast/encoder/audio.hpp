// The encoder reads and resamples sound with formats/audio.hpp (the one audio reader, which
// facecast-publish uses without the encoder); these names keep the encoder's code as it reads.
#pragma once

#include "facecast/formats/audio.hpp"

namespace facecast::encoder {

using formats::AudioError;
using formats::AudioFileReader;
using formats::AudioSourceInfo;
using formats::LevelMeter;
using formats::read_audio_file;
using formats::resample;
using formats::Resampler;

}  // namespace facecast::encoder
