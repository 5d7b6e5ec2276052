// Windows need a display: hidden from the normal run ([.window]); ctest runs them under
// xvfb-run (tests/CMakeLists.txt, facecast_window_contexts).
#include <catch2/catch.hpp>
#include <memory>

#include "facecast/player/gl_context.hpp"

using facecast::player::WindowContext;

TEST_CASE("two windows coexist, and a window opens again after the last one closed", "[.window]") {
    auto a = std::make_unique<WindowContext>(64, 48, "a", false);
    auto b = std::make_unique<WindowContext>(32, 24, "b", false);
    CHECK(a->framebuffer_size() == std::pair{64, 48});
    a.reset();  // closing one window leaves GLFW, and the other window, as they were
    b->make_current();
    b->poll_events();
    b->swap_buffers();
    CHECK(b->framebuffer_size() == std::pair{32, 24});
    CHECK(b->proc_address("glClear") != nullptr);
    b.reset();
    WindowContext c(16, 16, "c", false);  // GLFW initialised anew
    CHECK(c.framebuffer_size() == std::pair{16, 16});
}
