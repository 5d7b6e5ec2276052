#include "facecast/encoder/espeak_synth.hpp"

#include <espeak-ng/speak_lib.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <new>
#include <stdexcept>
#include <utility>

#include "facecast/codec/clock.hpp"

namespace facecast::encoder {

namespace {

// One phoneme event: its mnemonic and the sample (at espeak's rate) where it starts.
struct RawEvent {
    std::string name;
    std::int64_t sample = 0;
};

// What the callback gathers during one espeak_Synth call.
struct Collector {
    std::vector<float> samples;
    std::vector<RawEvent> events;
    bool out_of_memory = false;
};

// All of espeak-ng's state is global; everything below is touched only with engine_mutex held.
std::mutex engine_mutex;
Collector* current = nullptr;

struct Engine {
    bool initialized = false;
    int sample_rate = 0;
    std::string failure;  // non-empty: initialization failed; every call reports it
};
Engine engine;

int synth_callback(short* wav, int count, espeak_EVENT* events) {
    Collector* c = current;
    if (c == nullptr) return 1;
    try {
        if (events != nullptr) {
            for (const espeak_EVENT* e = events; e->type != espeakEVENT_LIST_TERMINATED; ++e) {
                if (e->type != espeakEVENT_PHONEME) continue;
                // id.string holds up to 8 bytes, zero-terminated only when shorter.
                const std::size_t n = strnlen(e->id.string, sizeof(e->id.string));
                c->events.push_back(RawEvent{std::string(e->id.string, n), e->sample});
            }
        }
        if (wav != nullptr && count > 0) {
            c->samples.reserve(c->samples.size() + static_cast<std::size_t>(count));
            for (int i = 0; i < count; ++i) {
                c->samples.push_back(static_cast<float>(wav[i]) / 32768.0f);
            }
        }
    } catch (const std::bad_alloc&) {
        c->out_of_memory = true;
        return 1;  // abort synthesis
    }
    return 0;
}

// Called with engine_mutex held. Never lets espeak-ng exit() the process.
void initialize_once() {
    if (engine.initialized) return;
    engine.initialized = true;
    const int rate =
        espeak_Initialize(AUDIO_OUTPUT_SYNCHRONOUS, 0, nullptr,
                          espeakINITIALIZE_PHONEME_EVENTS | espeakINITIALIZE_DONT_EXIT);
    if (rate <= 0) {
        engine.failure = "espeak-ng failed to initialize (espeak_Initialize returned " +
                         std::to_string(rate) + ")";
        return;
    }
    // With espeakINITIALIZE_DONT_EXIT a missing data directory is only printed, not returned:
    // check that the phoneme tables espeak-ng loads are where it looked.
    const char* data_path = nullptr;
    espeak_Info(&data_path);
    if (data_path == nullptr ||
        !std::filesystem::exists(std::filesystem::path(data_path) / "phontab")) {
        engine.failure = std::string("espeak-ng failed to initialize: no phoneme data in '") +
                         (data_path != nullptr ? data_path : "?") +
                         "' (is the espeak-ng-data package installed?)";
        return;
    }
    espeak_SetSynthCallback(synth_callback);
    engine.sample_rate = rate;
}

bool is_pause(std::string_view name) {
    if (name.empty()) return true;
    if (name.front() == '_') return true;                        // _ _: _! _| ...
    if (name.front() == '(' && name.back() == ')') return true;  // (en) (cmn): language switch
    return false;
}

std::int64_t to_clock(std::int64_t sample, int rate) {
    return (sample * codec::kClockRate + rate / 2) / rate;
}

// Turns the phoneme events into segments that tile [0, total) on the 48 kHz clock.
PhoneSequence make_phones(const std::vector<RawEvent>& events, std::int64_t total, int rate) {
    PhoneSequence phones;
    if (total <= 0) return phones;
    const std::int64_t end = to_clock(total, rate);
    auto append = [&](std::string phone, std::int64_t start) {
        if (!phones.empty()) {
            PhoneSegment& last = phones.back();
            if (start <= last.start) {
                // The previous phone has no length: the new one replaces it.
                phones.pop_back();
                start = phones.empty() ? 0 : phones.back().end;
            } else {
                last.end = start;
            }
        }
        if (!phones.empty() && phone == kPausePhone && phones.back().phone == kPausePhone) {
            return;  // one pause, however many espeak-ng reported in a row
        }
        phones.push_back(PhoneSegment{std::move(phone), start, start, 1.0f});
    };
    append(std::string(kPausePhone), 0);
    std::int64_t previous = 0;
    for (const RawEvent& e : events) {
        // Keep the positions inside the audio and never going back.
        const std::int64_t sample = std::clamp<std::int64_t>(e.sample, previous, total);
        previous = sample;
        append(is_pause(e.name) ? std::string(kPausePhone) : e.name, to_clock(sample, rate));
    }
    PhoneSegment& last = phones.back();
    if (last.start >= end) {
        phones.pop_back();
        if (phones.empty()) return phones;
    }
    phones.back().end = end;
    return phones;
}

}  // namespace

SpeechSynthesis synthesize_speech(std::string_view text, std::string_view voice, int rate_wpm) {
    if (rate_wpm != 0 && (rate_wpm < espeakRATE_MINIMUM || rate_wpm > espeakRATE_MAXIMUM)) {
        throw std::invalid_argument("speech rate " + std::to_string(rate_wpm) +
                                    " words per minute is outside " +
                                    std::to_string(espeakRATE_MINIMUM) + ".." +
                                    std::to_string(espeakRATE_MAXIMUM) + " (or 0 for the default)");
    }
    const std::string voice_name(voice);
    const std::string text_z(text);  // espeak wants a zero-terminated string

    std::lock_guard<std::mutex> lock(engine_mutex);
    initialize_once();
    if (!engine.failure.empty()) throw std::runtime_error(engine.failure);

    if (voice_name.empty() || espeak_SetVoiceByName(voice_name.c_str()) != EE_OK) {
        throw std::runtime_error("espeak-ng has no voice named '" + voice_name +
                                 "' (`espeak-ng --voices` lists them)");
    }
    const int rate = rate_wpm != 0 ? rate_wpm : espeak_GetParameter(espeakRATE, 0);
    if (espeak_SetParameter(espeakRATE, rate, 0) != EE_OK) {
        throw std::runtime_error("espeak-ng refused the speech rate " + std::to_string(rate));
    }

    Collector collector;
    current = &collector;
    const espeak_ERROR status = espeak_Synth(text_z.c_str(), text_z.size() + 1, 0, POS_CHARACTER, 0,
                                             espeakCHARS_UTF8, nullptr, nullptr);
    current = nullptr;
    // Collect (and so clear) any error espeak-ng kept from this message.
    const espeak_ERROR pending = espeak_Synchronize();
    if (collector.out_of_memory) throw std::bad_alloc();
    if (status != EE_OK || pending != EE_OK) {
        throw std::runtime_error(
            "espeak-ng failed to synthesize with voice '" + voice_name + "' (error " +
            std::to_string(static_cast<int>(status != EE_OK ? status : pending)) + ")");
    }

    SpeechSynthesis result;
    result.sample_rate = engine.sample_rate;
    result.voice = voice_name;
    result.phones = make_phones(
        collector.events, static_cast<std::int64_t>(collector.samples.size()), engine.sample_rate);
    result.samples = std::move(collector.samples);
    return result;
}

const std::vector<std::string>& espeak_training_variants() {
    static const std::vector<std::string> v = {
        "",          "+m1",       "+m3",     "+m5",          "+m6",      "+m8",      "+f1",
        "+f3",       "+f5",       "+klatt",  "+klatt3",      "+klatt5",  "+klatt6",  "+adam",
        "+Alex",     "+Andrea",   "+Andy",   "+Annie",       "+antonio", "+aunty",   "+belinda",
        "+benjamin", "+boris",    "+caleb",  "+david",       "+Denis",   "+ed",      "+edward",
        "+Gene",     "+Henrique", "+Hugo",   "+iven",        "+Jacky",   "+john",    "+Lee",
        "+linda",    "+Marco",    "+max",    "+Michael",     "+michel",  "+miguel",  "+Nguyen",
        "+pablo",    "+paul",     "+pedro",  "+quincy",      "+rob",     "+robert",  "+steph",
        "+Storm",    "+zac",      "+anika",  "+AnxiousAndy", "+grandpa", "+grandma", "+norbert",
        "+sandro",   "+shelby",   "+travis", "+victor",      "+croak"};
    return v;
}

}  // namespace facecast::encoder
