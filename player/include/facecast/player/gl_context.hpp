// OpenGL 3.3 core contexts: headless through EGL (surfaceless platform, no X, no window system)
// and a window through GLFW. Either hands the renderer its GL entry points.
#pragma once

#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>

#include "facecast/codec/error.hpp"

namespace facecast::player {

// No context could be made (no EGL device, no display, no GL 3.3), or GL failed.
class GlError : public Error {
  public:
    using Error::Error;
};

using GlProc = void (*)();

class GlContext {
  public:
    virtual ~GlContext() = default;
    virtual void make_current() = 0;
    // A GL entry point (core functions included), or nullptr.
    virtual GlProc proc_address(const char* name) const = 0;
    // GL_RENDERER and GL_VERSION of the context, e.g. "llvmpipe (LLVM 15.0.6, 256 bits), 4.5
    // (Core Profile) Mesa 22.3.6".
    std::string describe() const;
    // Whether the context draws on the CPU (llvmpipe, softpipe, swrast, SwiftShader), where
    // multisampling is expensive: llvmpipe draws the ICT head at 77 fps on one core without it
    // and at 28 with 2x or 4x (bench/RESULTS.md).
    bool software() const { return is_software_renderer(describe()); }
    static bool is_software_renderer(std::string_view gl_renderer);
};

// An off-screen context: EGL_PLATFORM_SURFACELESS_MESA, desktop OpenGL 3.3 core, no surface at
// all (the renderer draws into its own framebuffer object). Current after construction.
class HeadlessContext final : public GlContext {
  public:
    // Throws GlError saying which step failed.
    HeadlessContext();
    ~HeadlessContext() override;
    HeadlessContext(const HeadlessContext&) = delete;
    HeadlessContext& operator=(const HeadlessContext&) = delete;

    void make_current() override;
    GlProc proc_address(const char* name) const override;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// A window with an OpenGL 3.3 core context (GLFW). Current after construction.
class WindowContext final : public GlContext {
  public:
    // Throws GlError (e.g. no display).
    WindowContext(int width, int height, const std::string& title, bool vsync = true);
    ~WindowContext() override;
    WindowContext(const WindowContext&) = delete;
    WindowContext& operator=(const WindowContext&) = delete;

    void make_current() override;
    GlProc proc_address(const char* name) const override;

    // The user closed the window or pressed Esc.
    bool should_close() const;
    void poll_events();
    void swap_buffers();
    void set_title(const std::string& title);
    std::pair<int, int> framebuffer_size() const;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace facecast::player
