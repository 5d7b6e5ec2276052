// One headless OpenGL context for a test binary's render tests; nullptr (with a warning that the
// test is skipped) when EGL truly cannot make one here.
#pragma once

#include <catch2/catch.hpp>

#include <memory>
#include <string>

#include "facecast/player/gl_context.hpp"

namespace facecast::test {

inline player::HeadlessContext* headless_context() {
    static std::unique_ptr<player::HeadlessContext> ctx;
    static std::string error;
    static bool tried = false;
    if (!tried) {
        tried = true;
        try {
            ctx = std::make_unique<player::HeadlessContext>();
        } catch (const player::GlError& e) {
            error = e.what();
        }
    }
    if (!ctx) WARN("skipped: no headless OpenGL context (" << error << ")");
    return ctx.get();
}

}  // namespace facecast::test
