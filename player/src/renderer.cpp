#include "facecast/player/renderer.hpp"

#include "face_shading_source.hpp"

#include <GL/glcorearb.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#define STBI_ONLY_PNG
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wunused-but-set-variable"
#include "stb_image.h"
#include "stb_image_write.h"
#pragma GCC diagnostic pop

#if defined(__SANITIZE_ADDRESS__)
#define FACECAST_LSAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define FACECAST_LSAN 1
#endif
#endif
#ifdef FACECAST_LSAN
#include <sanitizer/lsan_interface.h>
#endif

namespace facecast::player {

using formats::Vec3;
using namespace formats::vec3;

namespace {
// llvmpipe keeps a few bytes per compiled shader variant where LeakSanitizer cannot see them
// (pointed to only from JIT-compiled code): what the driver allocates while drawing is not
// leak-checked. Nothing of facecast's is allocated inside these scopes.
struct DriverAllocations {
#ifdef FACECAST_LSAN
    DriverAllocations() { __lsan_disable(); }
    ~DriverAllocations() { __lsan_enable(); }
#endif
};
}  // namespace

// --- PNG

void write_png(const std::filesystem::path& path, const Image& image) {
    if (image.width <= 0 || image.height <= 0 ||
        image.rgb.size() !=
            static_cast<std::size_t>(image.width) * static_cast<std::size_t>(image.height) * 3)
        throw std::runtime_error(path.string() + ": cannot write an empty or malformed image");
    if (!stbi_write_png(path.c_str(), image.width, image.height, 3, image.rgb.data(),
                        image.width * 3))
        throw std::runtime_error(path.string() + ": cannot write the PNG file");
}

Image read_png(const std::filesystem::path& path) {
    int w = 0, h = 0, n = 0;
    unsigned char* data = stbi_load(path.c_str(), &w, &h, &n, 3);
    if (!data)
        throw std::runtime_error(path.string() + ": cannot read the PNG file (" +
                                 (stbi_failure_reason() ? stbi_failure_reason() : "?") + ")");
    Image img(w, h);
    std::memcpy(img.rgb.data(), data, img.rgb.size());
    stbi_image_free(data);
    return img;
}

// --- Camera

namespace {

using Mat4 = std::array<float, 16>;  // column major
Mat4 mul(const Mat4& a, const Mat4& b) {
    Mat4 r{};
    for (int c = 0; c < 4; ++c)
        for (int rr = 0; rr < 4; ++rr) {
            float s = 0;
            for (int k = 0; k < 4; ++k)
                s += a[static_cast<std::size_t>(k * 4 + rr)] *
                     b[static_cast<std::size_t>(c * 4 + k)];
            r[static_cast<std::size_t>(c * 4 + rr)] = s;
        }
    return r;
}
Mat4 look_at(const Vec3& eye, const Vec3& target, const Vec3& up) {
    const Vec3 f = normalized(target - eye);
    const Vec3 s = normalized(cross(f, up));
    const Vec3 u = cross(s, f);
    return {s[0], u[0], -f[0], 0, s[1],         u[1],         -f[1],       0,
            s[2], u[2], -f[2], 0, -dot(s, eye), -dot(u, eye), dot(f, eye), 1};
}
Mat4 perspective(float fov_y, float aspect, float n, float f) {
    const float t = 1.0f / std::tan(fov_y / 2);
    return {t / aspect,          0, 0, 0, 0, t, 0, 0, 0, 0, (f + n) / (n - f), -1, 0, 0,
            2 * f * n / (n - f), 0};
}

constexpr float kDegrees = 3.14159265358979f / 180.0f;

}  // namespace

Camera Camera::framing(const Vec3& min, const Vec3& max, float aspect, float fill) {
    Camera c;
    const Vec3 center{(min[0] + max[0]) / 2, (min[1] + max[1]) / 2, (min[2] + max[2]) / 2};
    const float half_h = std::max((max[1] - min[1]) / 2, 1e-4f);
    const float half_w = std::max((max[0] - min[0]) / 2, 1e-4f);
    const float tan_half = std::tan(c.fov_y_degrees * kDegrees / 2);
    // Distance from the box's front face at which its height (or width) fills `fill`.
    const float need = std::max(half_h, half_w / std::max(aspect, 1e-3f)) / (fill * tan_half);
    // The silhouette of a head is about its middle depth: that plane fills the frame.
    const float depth = max[2] - min[2];
    c.target = center;
    c.eye = {center[0], center[1], center[2] + need};
    c.near_plane = std::max((need - depth / 2) * 0.5f, 1e-3f);
    c.far_plane = need + depth * 2 + 1;
    return c;
}

Camera Camera::framing(const formats::HeadAsset& head, float aspect, float fill) {
    const auto& P = head.mesh.positions;
    if (P.empty()) return Camera{};
    Vec3 lo = P[0], hi = P[0];
    for (const Vec3& p : P)
        for (std::size_t k = 0; k < 3; ++k)
            lo[k] = std::min(lo[k], p[k]), hi[k] = std::max(hi[k], p[k]);
    auto fp = [&](const char* name) -> const Vec3* {
        for (const auto& [n, v] : head.feature_points)
            if (n == name && v < P.size()) return &P[v];
        return nullptr;
    };
    const Vec3 *chin = fp("2.1"), *le = fp("3.5"), *re = fp("3.6");
    if (chin && le && re) {
        // From just below the chin to the forehead (eyes to chin again above the eyes); as wide
        // as the eyes' separation allows for the cheeks.
        const float eye_y = ((*le)[1] + (*re)[1]) / 2;
        const float span = eye_y - (*chin)[1];
        const float es = std::abs((*le)[0] - (*re)[0]);
        if (span > 0 && es > 0) {
            const float cx = ((*le)[0] + (*re)[0]) / 2;
            const Vec3 bmin{cx - es * 1.2f, (*chin)[1] - span * 0.1f, lo[2]};
            const Vec3 bmax{cx + es * 1.2f, eye_y + span * 0.6f, hi[2]};
            return framing(bmin, bmax, aspect, fill);
        }
    }
    return framing(lo, hi, aspect, fill);
}

// --- GL entry points

#define FACECAST_GL_FUNCTIONS(X)                                               \
    X(PFNGLGETERRORPROC, GetError)                                             \
    X(PFNGLGETSTRINGPROC, GetString)                                           \
    X(PFNGLVIEWPORTPROC, Viewport)                                             \
    X(PFNGLCLEARCOLORPROC, ClearColor)                                         \
    X(PFNGLCLEARPROC, Clear)                                                   \
    X(PFNGLENABLEPROC, Enable)                                                 \
    X(PFNGLDISABLEPROC, Disable)                                               \
    X(PFNGLDEPTHFUNCPROC, DepthFunc)                                           \
    X(PFNGLDEPTHMASKPROC, DepthMask)                                           \
    X(PFNGLCULLFACEPROC, CullFace)                                             \
    X(PFNGLBLENDFUNCPROC, BlendFunc)                                           \
    X(PFNGLDRAWELEMENTSPROC, DrawElements)                                     \
    X(PFNGLDRAWARRAYSPROC, DrawArrays)                                         \
    X(PFNGLREADPIXELSPROC, ReadPixels)                                         \
    X(PFNGLPIXELSTOREIPROC, PixelStorei)                                       \
    X(PFNGLREADBUFFERPROC, ReadBuffer)                                         \
    X(PFNGLFINISHPROC, Finish)                                                 \
    X(PFNGLGENBUFFERSPROC, GenBuffers)                                         \
    X(PFNGLDELETEBUFFERSPROC, DeleteBuffers)                                   \
    X(PFNGLBINDBUFFERPROC, BindBuffer)                                         \
    X(PFNGLBUFFERDATAPROC, BufferData)                                         \
    X(PFNGLBUFFERSUBDATAPROC, BufferSubData)                                   \
    X(PFNGLGENVERTEXARRAYSPROC, GenVertexArrays)                               \
    X(PFNGLDELETEVERTEXARRAYSPROC, DeleteVertexArrays)                         \
    X(PFNGLBINDVERTEXARRAYPROC, BindVertexArray)                               \
    X(PFNGLENABLEVERTEXATTRIBARRAYPROC, EnableVertexAttribArray)               \
    X(PFNGLVERTEXATTRIBPOINTERPROC, VertexAttribPointer)                       \
    X(PFNGLCREATESHADERPROC, CreateShader)                                     \
    X(PFNGLDELETESHADERPROC, DeleteShader)                                     \
    X(PFNGLSHADERSOURCEPROC, ShaderSource)                                     \
    X(PFNGLCOMPILESHADERPROC, CompileShader)                                   \
    X(PFNGLGETSHADERIVPROC, GetShaderiv)                                       \
    X(PFNGLGETSHADERINFOLOGPROC, GetShaderInfoLog)                             \
    X(PFNGLCREATEPROGRAMPROC, CreateProgram)                                   \
    X(PFNGLDELETEPROGRAMPROC, DeleteProgram)                                   \
    X(PFNGLATTACHSHADERPROC, AttachShader)                                     \
    X(PFNGLBINDATTRIBLOCATIONPROC, BindAttribLocation)                         \
    X(PFNGLLINKPROGRAMPROC, LinkProgram)                                       \
    X(PFNGLGETPROGRAMIVPROC, GetProgramiv)                                     \
    X(PFNGLGETPROGRAMINFOLOGPROC, GetProgramInfoLog)                           \
    X(PFNGLUSEPROGRAMPROC, UseProgram)                                         \
    X(PFNGLGETUNIFORMLOCATIONPROC, GetUniformLocation)                         \
    X(PFNGLUNIFORM1FPROC, Uniform1f)                                           \
    X(PFNGLUNIFORM3FVPROC, Uniform3fv)                                         \
    X(PFNGLUNIFORM4FVPROC, Uniform4fv)                                         \
    X(PFNGLUNIFORMMATRIX4FVPROC, UniformMatrix4fv)                             \
    X(PFNGLGENFRAMEBUFFERSPROC, GenFramebuffers)                               \
    X(PFNGLDELETEFRAMEBUFFERSPROC, DeleteFramebuffers)                         \
    X(PFNGLBINDFRAMEBUFFERPROC, BindFramebuffer)                               \
    X(PFNGLFRAMEBUFFERRENDERBUFFERPROC, FramebufferRenderbuffer)               \
    X(PFNGLCHECKFRAMEBUFFERSTATUSPROC, CheckFramebufferStatus)                 \
    X(PFNGLGENRENDERBUFFERSPROC, GenRenderbuffers)                             \
    X(PFNGLDELETERENDERBUFFERSPROC, DeleteRenderbuffers)                       \
    X(PFNGLBINDRENDERBUFFERPROC, BindRenderbuffer)                             \
    X(PFNGLRENDERBUFFERSTORAGEPROC, RenderbufferStorage)                       \
    X(PFNGLRENDERBUFFERSTORAGEMULTISAMPLEPROC, RenderbufferStorageMultisample) \
    X(PFNGLBLITFRAMEBUFFERPROC, BlitFramebuffer)                               \
    X(PFNGLGETINTEGERVPROC, GetIntegerv)

namespace {

struct Gl {
#define FACECAST_GL_MEMBER(type, name) type name = nullptr;
    FACECAST_GL_FUNCTIONS(FACECAST_GL_MEMBER)
#undef FACECAST_GL_MEMBER

    explicit Gl(const GlContext& ctx) {
#define FACECAST_GL_LOAD(type, name)                             \
    name = reinterpret_cast<type>(ctx.proc_address("gl" #name)); \
    if (!name) throw GlError("OpenGL entry point gl" #name " is missing");
        FACECAST_GL_FUNCTIONS(FACECAST_GL_LOAD)
#undef FACECAST_GL_LOAD
    }
};

const char* kVertexShader = R"(#version 330 core
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
uniform mat4 u_view_projection;
out vec3 v_position;
out vec3 v_normal;
void main() {
    v_position = a_position;
    v_normal = a_normal;
    gl_Position = u_view_projection * vec4(a_position, 1.0);
}
)";

// One source (face_shading.frag), compiled once per shading kind (SHADING: 0 surfaces, 2 mouth
// interior, 3 teeth, 4 hair) rather than branching on a uniform: llvmpipe runs both sides of a
// branch for every pixel, and the cavity terms' exp() were a tenth of the ICT head's frame.
const char* kFragmentShader = kFaceShadingSource;

const char* kBackgroundVertex = R"(#version 330 core
out float v_y;
void main() {
    vec2 p = vec2(float((gl_VertexID & 1) * 4 - 1), float((gl_VertexID & 2) * 2 - 1));
    v_y = p.y * 0.5 + 0.5;
    gl_Position = vec4(p, 1.0, 1.0);  // on the far plane: depth 1, the cleared depth
}
)";
const char* kBackgroundFragment = R"(#version 330 core
in float v_y;
uniform vec3 u_top;
uniform vec3 u_bottom;
out vec4 o_color;
void main() { o_color = vec4(mix(u_bottom, u_top, clamp(v_y, 0.0, 1.0)), 1.0); }  // sRGB
)";

int part_kind(const formats::MeshPart& p) {
    std::string n = p.name;
    for (char& c : n) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    auto has = [&](const char* s) { return n.find(s) != std::string::npos; };
    if (has("teeth") || has("tooth")) return 3;
    if (has("mouth") || has("interior") || has("cavity") || has("gum") || has("tongue") ||
        has("throat"))
        return 2;
    if (has("lip")) return 1;
    if (has("eye") && (has("white") || has("sclera") || has("ball"))) return 4;
    if (has("iris") || has("pupil") || has("cornea") || has("sclera")) return 4;
    if (has("lash") || has("brow") || has("beard")) return 5;
    if (has("hair")) return 6;
    return 0;
}

// How each kind of part is lit (face_shading.frag's u_material, without the shininess, which
// comes from the part's roughness): the diffuse's wrap, light carried under the surface past the
// shadow's edge (wide on skin and lips, widest in the mouth, whose light is all soft), and the
// specular's strength (a faint sheen on skin, wet lips and eyes, almost none inside the mouth,
// whose walls lit like the face made it look shallow). web/src/js/face_shading.js has the same.
struct Look {
    float wrap, specular;
};
constexpr std::array<Look, 7> kLooks{{
    {0.4f, 0.3f},    // 0 skin
    {0.4f, 0.45f},   // 1 lips
    {0.6f, 0.04f},   // 2 mouth interior, tongue
    {0.1f, 0.28f},   // 3 teeth
    {0.05f, 1.0f},   // 4 eyes
    {0.15f, 0.05f},  // 5 lashes, brows, beard
    {0.25f, 0.12f},  // 6 hair
}};
// The specular exponent of a part: Blinn-Phong's from the roughness; hair's highlight runs
// across its strands and stays a band of some width whatever the roughness.
float shininess_of(int kind, float roughness) {
    const float rough = std::clamp(roughness, 0.08f, 1.0f);
    if (kind == 6) return 20 + 120 * (1 - rough);
    return std::clamp(2 / (rough * rough * rough * rough) - 2, 4.0f, 1024.0f);
}
bool part_hidden(const formats::MeshPart& p) {
    std::string n = p.name;
    for (char& c : n) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return p.base_color[3] < 0.02f || n.find("occlusion") != std::string::npos ||
           n.find("lacrimal") != std::string::npos || n.find("eyeblend") != std::string::npos;
}

}  // namespace

struct Renderer::Impl {
    GlContext* context;
    Gl gl;
    RenderOptions options;
    Camera camera;
    std::vector<formats::MeshPart> parts;
    std::vector<int> kinds;
    std::size_t vertex_count = 0;
    float cavity_z = 0;
    float cavity_scale = 0.01f;
    // The face's program for each shading kind (kFragmentShader's SHADING) and its uniforms.
    struct Shading {
        GLuint program = 0;
        GLint u_view_projection = -1, u_eye = -1, u_color = -1, u_material = -1, u_cavity_z = -1,
              u_cavity_scale = -1;
    };
    std::array<Shading, 4> shadings;  // surfaces, mouth interior, teeth, hair
    static std::size_t shading_of(int kind) {
        return kind == 2 ? 1 : kind == 3 ? 2 : kind == 6 ? 3 : 0;
    }
    GLuint background = 0;
    GLint u_top = -1, u_bottom = -1;
    GLuint vao = 0, empty_vao = 0, positions = 0, normals = 0, indices = 0;
    GLuint fbo_ms = 0, color_ms = 0, depth_ms = 0;  // multisampled (or the only one)
    GLuint fbo = 0, color = 0;                      // resolved
    int samples = 1;
    std::vector<std::uint8_t> rgba;

    explicit Impl(GlContext& ctx) : context(&ctx), gl(ctx) {}

    GLuint compile(GLenum type, const char* src) {
        const GLuint s = gl.CreateShader(type);
        gl.ShaderSource(s, 1, &src, nullptr);
        gl.CompileShader(s);
        GLint ok = 0;
        gl.GetShaderiv(s, GL_COMPILE_STATUS, &ok);
        if (!ok) {
            char log[2048] = {};
            gl.GetShaderInfoLog(s, sizeof log, nullptr, log);
            gl.DeleteShader(s);
            throw GlError(std::string("shader does not compile: ") + log);
        }
        return s;
    }
    GLuint link(const char* vs, const char* fs) {
        const GLuint v = compile(GL_VERTEX_SHADER, vs), f = compile(GL_FRAGMENT_SHADER, fs);
        const GLuint p = gl.CreateProgram();
        gl.AttachShader(p, v);
        gl.AttachShader(p, f);
        gl.LinkProgram(p);
        gl.DeleteShader(v);
        gl.DeleteShader(f);
        GLint ok = 0;
        gl.GetProgramiv(p, GL_LINK_STATUS, &ok);
        if (!ok) {
            char log[2048] = {};
            gl.GetProgramInfoLog(p, sizeof log, nullptr, log);
            gl.DeleteProgram(p);
            throw GlError(std::string("shader program does not link: ") + log);
        }
        return p;
    }

    void destroy_framebuffers() {
        if (fbo_ms && fbo_ms != fbo) gl.DeleteFramebuffers(1, &fbo_ms);
        if (fbo) gl.DeleteFramebuffers(1, &fbo);
        GLuint rbs[] = {color_ms, depth_ms, color};
        for (GLuint rb : rbs)
            if (rb) gl.DeleteRenderbuffers(1, &rb);
        fbo_ms = color_ms = depth_ms = fbo = color = 0;
    }

    void create_framebuffers() {
        destroy_framebuffers();
        const int w = options.width, h = options.height;
        GLint max_samples = 1;
        gl.GetIntegerv(GL_MAX_SAMPLES, &max_samples);
        samples = std::clamp(options.samples, 1, std::max(1, static_cast<int>(max_samples)));
        gl.GenFramebuffers(1, &fbo);
        gl.GenRenderbuffers(1, &color);
        gl.BindRenderbuffer(GL_RENDERBUFFER, color);
        gl.RenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, w, h);
        gl.BindFramebuffer(GL_FRAMEBUFFER, fbo);
        gl.FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, color);
        if (samples > 1) {
            gl.GenFramebuffers(1, &fbo_ms);
            gl.GenRenderbuffers(1, &color_ms);
            gl.BindRenderbuffer(GL_RENDERBUFFER, color_ms);
            gl.RenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_RGBA8, w, h);
            gl.BindFramebuffer(GL_FRAMEBUFFER, fbo_ms);
            gl.FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER,
                                       color_ms);
        } else {
            fbo_ms = fbo;
        }
        gl.GenRenderbuffers(1, &depth_ms);
        gl.BindRenderbuffer(GL_RENDERBUFFER, depth_ms);
        if (samples > 1)
            gl.RenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_DEPTH_COMPONENT24, w, h);
        else
            gl.RenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, w, h);
        gl.FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_ms);
        const GLuint check[] = {fbo, fbo_ms};
        for (GLuint f : check) {
            gl.BindFramebuffer(GL_FRAMEBUFFER, f);
            if (gl.CheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
                throw GlError("the off-screen framebuffer (" + std::to_string(w) + "x" +
                              std::to_string(h) + ") is incomplete");
        }
    }
};

Renderer::Renderer(GlContext& context, const formats::HeadAsset& head, const RenderOptions& options)
    : impl_(std::make_unique<Impl>(context)) {
    Impl& r = *impl_;
    auto& gl = r.gl;
    if (options.width <= 0 || options.height <= 0 || options.width > 16384 ||
        options.height > 16384)
        throw GlError("bad image size " + std::to_string(options.width) + "x" +
                      std::to_string(options.height));
    r.options = options;
    const auto& mesh = head.mesh;
    r.vertex_count = mesh.positions.size();
    r.parts = mesh.parts;
    if (r.parts.empty()) {
        formats::MeshPart all;
        all.name = "skin";
        all.index_count = static_cast<std::uint32_t>(mesh.indices.size());
        r.parts.push_back(all);
    }
    for (const auto& p : r.parts) r.kinds.push_back(part_kind(p));
    // The lips' front: feature points 2.2/2.3/8.1/8.2 if there are any, else the front of the
    // mouth parts; the depth scale from the mouth width.
    r.cavity_z = -1e9f;
    for (const auto& [name, v] : head.feature_points)
        if ((name == "2.2" || name == "2.3" || name == "8.1" || name == "8.2") &&
            v < mesh.positions.size())
            r.cavity_z = std::max(r.cavity_z, mesh.positions[v][2]);
    if (r.cavity_z < -1e8f) {
        for (std::size_t k = 0; k < r.parts.size(); ++k)
            if (r.kinds[k] == 2 || r.kinds[k] == 3)
                for (std::uint32_t i = 0; i < r.parts[k].index_count; ++i) {
                    const std::uint32_t v = mesh.indices[r.parts[k].first_index + i];
                    r.cavity_z = std::max(r.cavity_z, mesh.positions[v][2]);
                }
    }
    if (r.cavity_z < -1e8f) r.cavity_z = 0;
    if (head.distances.mouth_width > 0)
        r.cavity_scale = static_cast<float>(head.distances.mouth_width) * 0.22f;

    for (std::size_t k = 0; k < r.shadings.size(); ++k) {
        const std::string fragment = "#version 330 core\n#define SHADING " +
                                     std::to_string(k == 0 ? 0 : k + 1) + "\n" + kFragmentShader;
        auto& sh = r.shadings[k];
        sh.program = r.link(kVertexShader, fragment.c_str());
        sh.u_view_projection = gl.GetUniformLocation(sh.program, "u_view_projection");
        sh.u_eye = gl.GetUniformLocation(sh.program, "u_eye");
        sh.u_color = gl.GetUniformLocation(sh.program, "u_color");
        sh.u_material = gl.GetUniformLocation(sh.program, "u_material");
        sh.u_cavity_z = gl.GetUniformLocation(sh.program, "u_cavity_z");
        sh.u_cavity_scale = gl.GetUniformLocation(sh.program, "u_cavity_scale");
    }
    r.background = r.link(kBackgroundVertex, kBackgroundFragment);
    r.u_top = gl.GetUniformLocation(r.background, "u_top");
    r.u_bottom = gl.GetUniformLocation(r.background, "u_bottom");

    gl.GenVertexArrays(1, &r.vao);
    gl.GenVertexArrays(1, &r.empty_vao);
    gl.BindVertexArray(r.vao);
    gl.GenBuffers(1, &r.positions);
    gl.BindBuffer(GL_ARRAY_BUFFER, r.positions);
    gl.BufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(mesh.positions.size() * sizeof(Vec3)),
                  mesh.positions.data(), GL_DYNAMIC_DRAW);
    gl.EnableVertexAttribArray(0);
    gl.VertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, sizeof(Vec3), nullptr);
    gl.GenBuffers(1, &r.normals);
    gl.BindBuffer(GL_ARRAY_BUFFER, r.normals);
    std::vector<Vec3> normals = mesh.normals;
    if (normals.size() != mesh.positions.size())
        normals.assign(mesh.positions.size(), Vec3{0, 0, 1});
    gl.BufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(normals.size() * sizeof(Vec3)),
                  normals.data(), GL_DYNAMIC_DRAW);
    gl.EnableVertexAttribArray(1);
    gl.VertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, sizeof(Vec3), nullptr);
    gl.GenBuffers(1, &r.indices);
    gl.BindBuffer(GL_ELEMENT_ARRAY_BUFFER, r.indices);
    gl.BufferData(GL_ELEMENT_ARRAY_BUFFER,
                  static_cast<GLsizeiptr>(mesh.indices.size() * sizeof(std::uint32_t)),
                  mesh.indices.data(), GL_STATIC_DRAW);
    gl.BindVertexArray(0);

    r.create_framebuffers();
    r.camera = Camera::framing(
        head, static_cast<float>(options.width) / static_cast<float>(options.height));
    if (const GLenum e = gl.GetError(); e != GL_NO_ERROR)
        throw GlError("OpenGL error " + std::to_string(e) + " while setting up the renderer");
}

Renderer::Renderer(GlContext& context, const FaceRig& rig, const RenderOptions& options)
    : Renderer(context, rig.head(), options) {
    update(rig, {0, static_cast<std::uint32_t>(rig.positions().size())});
}

Renderer::~Renderer() {
    Impl& r = *impl_;
    auto& gl = r.gl;
    r.destroy_framebuffers();
    const GLuint buffers[] = {r.positions, r.normals, r.indices};
    gl.DeleteBuffers(3, buffers);
    gl.DeleteVertexArrays(1, &r.vao);
    gl.DeleteVertexArrays(1, &r.empty_vao);
    for (const auto& sh : r.shadings) gl.DeleteProgram(sh.program);
    gl.DeleteProgram(r.background);
}

const RenderOptions& Renderer::options() const { return impl_->options; }
const Camera& Renderer::camera() const { return impl_->camera; }
void Renderer::set_camera(const Camera& camera) { impl_->camera = camera; }

void Renderer::resize(int width, int height) {
    if (width <= 0 || height <= 0) return;
    if (width == impl_->options.width && height == impl_->options.height) return;
    impl_->options.width = width;
    impl_->options.height = height;
    impl_->create_framebuffers();
}

void Renderer::update(std::span<const Vec3> positions, std::span<const Vec3> normals,
                      DirtyRange range) {
    Impl& r = *impl_;
    if (range.empty()) return;
    if (positions.size() != r.vertex_count || normals.size() != r.vertex_count ||
        static_cast<std::size_t>(range.first) + range.count > r.vertex_count)
        throw std::invalid_argument("Renderer::update: vertex data does not match the mesh");
    const auto offset = static_cast<GLintptr>(range.first * sizeof(Vec3));
    const auto size = static_cast<GLsizeiptr>(range.count * sizeof(Vec3));
    r.gl.BindBuffer(GL_ARRAY_BUFFER, r.positions);
    r.gl.BufferSubData(GL_ARRAY_BUFFER, offset, size, positions.data() + range.first);
    r.gl.BindBuffer(GL_ARRAY_BUFFER, r.normals);
    r.gl.BufferSubData(GL_ARRAY_BUFFER, offset, size, normals.data() + range.first);
}

void Renderer::render() {
    [[maybe_unused]] DriverAllocations driver;
    Impl& r = *impl_;
    auto& gl = r.gl;
    gl.BindFramebuffer(GL_FRAMEBUFFER, r.fbo_ms);
    gl.Viewport(0, 0, r.options.width, r.options.height);
    gl.ClearColor(0, 0, 0, 1);
    gl.DepthMask(GL_TRUE);
    gl.Clear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);

    gl.Disable(GL_BLEND);
    gl.Enable(GL_DEPTH_TEST);
    gl.DepthFunc(GL_LESS);
    gl.CullFace(GL_BACK);
    const float aspect = static_cast<float>(r.options.width) / static_cast<float>(r.options.height);
    const Mat4 vp = mul(perspective(r.camera.fov_y_degrees * kDegrees, aspect, r.camera.near_plane,
                                    r.camera.far_plane),
                        look_at(r.camera.eye, r.camera.target, r.camera.up));
    for (const auto& sh : r.shadings) {
        gl.UseProgram(sh.program);
        gl.UniformMatrix4fv(sh.u_view_projection, 1, GL_FALSE, vp.data());
        gl.Uniform3fv(sh.u_eye, 1, r.camera.eye.data());
        gl.Uniform1f(sh.u_cavity_z, r.cavity_z);
        gl.Uniform1f(sh.u_cavity_scale, r.cavity_scale);
    }
    gl.BindVertexArray(r.vao);
    for (int pass = 0; pass < 2; ++pass) {  // opaque parts, then translucent ones
        if (pass == 1) {
            // The background gradient (sRGB values, written as they are) after the opaque parts
            // and before the translucent ones, only where the depth is still the cleared 1: so
            // llvmpipe shades just the pixels the head leaves uncovered.
            gl.Disable(GL_CULL_FACE);
            gl.DepthMask(GL_FALSE);
            gl.DepthFunc(GL_LEQUAL);
            gl.UseProgram(r.background);
            gl.Uniform3fv(r.u_top, 1, r.options.background_top.data());
            gl.Uniform3fv(r.u_bottom, 1, r.options.background_bottom.data());
            gl.BindVertexArray(r.empty_vao);
            gl.DrawArrays(GL_TRIANGLES, 0, 3);
            gl.BindVertexArray(r.vao);
            gl.DepthFunc(GL_LESS);
            gl.Enable(GL_BLEND);
            gl.BlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
            gl.DepthMask(GL_FALSE);
        }
        for (std::size_t k = 0; k < r.parts.size(); ++k) {
            const auto& p = r.parts[k];
            if (p.index_count == 0 || part_hidden(p)) continue;
            if ((p.base_color[3] < 0.999f) != (pass == 1)) continue;
            const int kind = r.kinds[k];
            const auto& sh = r.shadings[Impl::shading_of(kind)];
            gl.UseProgram(sh.program);
            gl.Uniform4fv(sh.u_color, 1, p.base_color.data());
            const Look look = kLooks[static_cast<std::size_t>(kind)];
            const std::array<float, 3> material{look.wrap, look.specular,
                                                shininess_of(kind, p.roughness)};
            gl.Uniform3fv(sh.u_material, 1, material.data());
            // Back faces are culled but for the mouth interior, which is seen from inside.
            if (kind == 2)
                gl.Disable(GL_CULL_FACE);
            else
                gl.Enable(GL_CULL_FACE);
            gl.DrawElements(
                GL_TRIANGLES, static_cast<GLsizei>(p.index_count), GL_UNSIGNED_INT,
                reinterpret_cast<const void*>(static_cast<std::uintptr_t>(p.first_index) *
                                              sizeof(std::uint32_t)));
        }
    }
    gl.DepthMask(GL_TRUE);
    gl.Disable(GL_BLEND);
    gl.Disable(GL_CULL_FACE);
    gl.BindVertexArray(0);
    if (r.fbo_ms != r.fbo) {
        gl.BindFramebuffer(GL_READ_FRAMEBUFFER, r.fbo_ms);
        gl.BindFramebuffer(GL_DRAW_FRAMEBUFFER, r.fbo);
        gl.BlitFramebuffer(0, 0, r.options.width, r.options.height, 0, 0, r.options.width,
                           r.options.height, GL_COLOR_BUFFER_BIT, GL_NEAREST);
    }
}

void Renderer::read_image(Image& img) {
    Impl& r = *impl_;
    auto& gl = r.gl;
    if (img.width != r.options.width || img.height != r.options.height)
        img = Image(r.options.width, r.options.height);
    r.rgba.resize(static_cast<std::size_t>(img.width) * static_cast<std::size_t>(img.height) * 4);
    {
        [[maybe_unused]] DriverAllocations driver;
        gl.BindFramebuffer(GL_READ_FRAMEBUFFER, r.fbo);
        gl.ReadBuffer(GL_COLOR_ATTACHMENT0);
        gl.PixelStorei(GL_PACK_ALIGNMENT, 4);
        // RGBA is the framebuffer's own layout (the fast path of Mesa's glReadPixels).
        gl.ReadPixels(0, 0, img.width, img.height, GL_RGBA, GL_UNSIGNED_BYTE, r.rgba.data());
    }
    // GL's rows go bottom up.
    for (int y = 0; y < img.height; ++y) {
        const std::uint8_t* src = &r.rgba[static_cast<std::size_t>(img.height - 1 - y) *
                                          static_cast<std::size_t>(img.width) * 4];
        std::uint8_t* dst = img.pixel(0, y);
        for (int x = 0; x < img.width; ++x, src += 4, dst += 3) {
            dst[0] = src[0];
            dst[1] = src[1];
            dst[2] = src[2];
        }
    }
    if (const GLenum e = gl.GetError(); e != GL_NO_ERROR)
        throw GlError("OpenGL error " + std::to_string(e) + " while reading the image");
}

Image Renderer::read_image() {
    Image img;
    read_image(img);
    return img;
}

void Renderer::present(int fw, int fh) {
    [[maybe_unused]] DriverAllocations driver;
    Impl& r = *impl_;
    auto& gl = r.gl;
    gl.BindFramebuffer(GL_READ_FRAMEBUFFER, r.fbo);
    gl.BindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
    gl.Viewport(0, 0, fw, fh);
    gl.ClearColor(0, 0, 0, 1);
    gl.Clear(GL_COLOR_BUFFER_BIT);
    // Keep the aspect ratio: letterbox.
    const double sx = static_cast<double>(fw) / r.options.width,
                 sy = static_cast<double>(fh) / r.options.height;
    const double s = std::min(sx, sy);
    const int w = static_cast<int>(r.options.width * s), h = static_cast<int>(r.options.height * s);
    const int x0 = (fw - w) / 2, y0 = (fh - h) / 2;
    gl.BlitFramebuffer(0, 0, r.options.width, r.options.height, x0, y0, x0 + w, y0 + h,
                       GL_COLOR_BUFFER_BIT, GL_LINEAR);
}

}  // namespace facecast::player
