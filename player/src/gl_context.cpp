#include "facecast/player/gl_context.hpp"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#define GLFW_INCLUDE_NONE
#include <GL/glcorearb.h>
#include <GLFW/glfw3.h>

#include <cctype>
#include <cstdio>
#include <mutex>
#include <string>

namespace facecast::player {

namespace {

std::string egl_error_name(EGLint e) {
    switch (e) {
        case EGL_SUCCESS:
            return "EGL_SUCCESS";
        case EGL_NOT_INITIALIZED:
            return "EGL_NOT_INITIALIZED";
        case EGL_BAD_ACCESS:
            return "EGL_BAD_ACCESS";
        case EGL_BAD_ALLOC:
            return "EGL_BAD_ALLOC";
        case EGL_BAD_ATTRIBUTE:
            return "EGL_BAD_ATTRIBUTE";
        case EGL_BAD_CONFIG:
            return "EGL_BAD_CONFIG";
        case EGL_BAD_CONTEXT:
            return "EGL_BAD_CONTEXT";
        case EGL_BAD_DISPLAY:
            return "EGL_BAD_DISPLAY";
        case EGL_BAD_MATCH:
            return "EGL_BAD_MATCH";
        case EGL_BAD_PARAMETER:
            return "EGL_BAD_PARAMETER";
        default: {
            char buf[32];
            std::snprintf(buf, sizeof buf, "EGL error 0x%04x", static_cast<unsigned>(e));
            return buf;
        }
    }
}

[[noreturn]] void egl_fail(const std::string& what) {
    throw GlError("headless OpenGL: " + what + " failed (" + egl_error_name(eglGetError()) + ")");
}

}  // namespace

std::string GlContext::describe() const {
    auto get_string = reinterpret_cast<PFNGLGETSTRINGPROC>(proc_address("glGetString"));
    if (!get_string) return "unknown";
    const auto* r = reinterpret_cast<const char*>(get_string(GL_RENDERER));
    const auto* v = reinterpret_cast<const char*>(get_string(GL_VERSION));
    return std::string(r ? r : "?") + ", " + (v ? v : "?");
}

bool GlContext::is_software_renderer(std::string_view gl_renderer) {
    std::string r(gl_renderer);
    for (char& c : r) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    for (const char* name : {"llvmpipe", "softpipe", "swrast", "swiftshader"})
        if (r.find(name) != std::string::npos) return true;
    return false;
}

// --- EGL surfaceless

struct HeadlessContext::Impl {
    EGLDisplay display = EGL_NO_DISPLAY;
    EGLContext context = EGL_NO_CONTEXT;
};

HeadlessContext::HeadlessContext() : impl_(std::make_unique<Impl>()) {
    const char* exts = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
    if (!exts || std::string(exts).find("EGL_MESA_platform_surfaceless") == std::string::npos)
        throw GlError(
            "headless OpenGL: EGL has no EGL_MESA_platform_surfaceless (is Mesa installed?)");
    auto get_platform_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
        eglGetProcAddress("eglGetPlatformDisplayEXT"));
    if (!get_platform_display) throw GlError("headless OpenGL: no eglGetPlatformDisplayEXT");
    impl_->display =
        get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    if (impl_->display == EGL_NO_DISPLAY) egl_fail("eglGetPlatformDisplayEXT(surfaceless)");
    EGLint major = 0, minor = 0;
    if (!eglInitialize(impl_->display, &major, &minor)) egl_fail("eglInitialize");
    if (!eglBindAPI(EGL_OPENGL_API)) egl_fail("eglBindAPI(EGL_OPENGL_API)");
    // EGL_SURFACE_TYPE 0: this context never has a surface. Asking for EGL_PBUFFER_BIT would
    // match nothing on the surfaceless platform.
    const EGLint config_attribs[] = {EGL_SURFACE_TYPE,
                                     0,
                                     EGL_RENDERABLE_TYPE,
                                     EGL_OPENGL_BIT,
                                     EGL_RED_SIZE,
                                     8,
                                     EGL_GREEN_SIZE,
                                     8,
                                     EGL_BLUE_SIZE,
                                     8,
                                     EGL_NONE};
    EGLConfig config = nullptr;
    EGLint count = 0;
    if (!eglChooseConfig(impl_->display, config_attribs, &config, 1, &count))
        egl_fail("eglChooseConfig");
    if (count < 1)
        throw GlError("headless OpenGL: no EGL config for desktop OpenGL without a surface");
    const EGLint context_attribs[] = {EGL_CONTEXT_MAJOR_VERSION,
                                      3,
                                      EGL_CONTEXT_MINOR_VERSION,
                                      3,
                                      EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                      EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                      EGL_NONE};
    impl_->context = eglCreateContext(impl_->display, config, EGL_NO_CONTEXT, context_attribs);
    if (impl_->context == EGL_NO_CONTEXT) egl_fail("eglCreateContext(OpenGL 3.3 core)");
    make_current();
}

HeadlessContext::~HeadlessContext() {
    if (impl_->display != EGL_NO_DISPLAY) {
        eglMakeCurrent(impl_->display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
        if (impl_->context != EGL_NO_CONTEXT) eglDestroyContext(impl_->display, impl_->context);
        eglTerminate(impl_->display);
    }
}

void HeadlessContext::make_current() {
    if (!eglMakeCurrent(impl_->display, EGL_NO_SURFACE, EGL_NO_SURFACE, impl_->context))
        egl_fail("eglMakeCurrent");
}

GlProc HeadlessContext::proc_address(const char* name) const {
    return reinterpret_cast<GlProc>(eglGetProcAddress(name));
}

// --- GLFW window

struct WindowContext::Impl {
    GLFWwindow* window = nullptr;
};

namespace {
std::string g_glfw_error;
void on_glfw_error(int, const char* description) { g_glfw_error = description ? description : "?"; }

// GLFW is one per process: the first window initialises it and the last one terminates it, so
// that two windows can coexist (glfwTerminate destroys every window). GLFW is called from the
// main thread only; the mutex keeps the count right if that rule is broken.
std::mutex g_glfw_mutex;
int g_glfw_windows = 0;

void acquire_glfw() {
    std::lock_guard lock(g_glfw_mutex);
    if (g_glfw_windows == 0) {
        glfwSetErrorCallback(on_glfw_error);
        if (!glfwInit()) throw GlError("cannot open a window: " + g_glfw_error);
    }
    ++g_glfw_windows;
}

void release_glfw() {
    std::lock_guard lock(g_glfw_mutex);
    if (--g_glfw_windows == 0) glfwTerminate();
}
}  // namespace

WindowContext::WindowContext(int width, int height, const std::string& title, bool vsync)
    : impl_(std::make_unique<Impl>()) {
    acquire_glfw();
    glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
    glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
    glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
    glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
    impl_->window = glfwCreateWindow(width, height, title.c_str(), nullptr, nullptr);
    if (!impl_->window) {
        release_glfw();
        throw GlError("cannot open a window: " + g_glfw_error);
    }
    make_current();
    glfwSwapInterval(vsync ? 1 : 0);
}

WindowContext::~WindowContext() {
    if (impl_->window) glfwDestroyWindow(impl_->window);
    release_glfw();
}

void WindowContext::make_current() { glfwMakeContextCurrent(impl_->window); }
GlProc WindowContext::proc_address(const char* name) const {
    return reinterpret_cast<GlProc>(glfwGetProcAddress(name));
}
bool WindowContext::should_close() const {
    return glfwWindowShouldClose(impl_->window) ||
           glfwGetKey(impl_->window, GLFW_KEY_ESCAPE) == GLFW_PRESS;
}
void WindowContext::poll_events() { glfwPollEvents(); }
void WindowContext::swap_buffers() { glfwSwapBuffers(impl_->window); }
void WindowContext::set_title(const std::string& title) {
    glfwSetWindowTitle(impl_->window, title.c_str());
}
std::pair<int, int> WindowContext::framebuffer_size() const {
    int w = 0, h = 0;
    glfwGetFramebufferSize(impl_->window, &w, &h);
    return {w, h};
}

}  // namespace facecast::player
