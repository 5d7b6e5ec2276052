// The head renderer: OpenGL 3.3 core, drawing into its own framebuffer object (multisampled),
// read back as RGB images (headless) or shown in a window.
//
// Shading, in linear light with a gamma-correct (sRGB) output: wrapped Lambert diffuse (a
// little light bleeds past the terminator on skin), normalised Blinn-Phong specular from each
// part's roughness with Schlick Fresnel, a hemispheric ambient and a rim term, from a warm key
// light, a cool fill and a back light. The mouth interior darkens with depth behind the lips,
// and the inside of any surface (back faces) is drawn as dark cavity.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <vector>

#include "facecast/formats/head.hpp"
#include "facecast/player/face_rig.hpp"
#include "facecast/player/gl_context.hpp"

namespace facecast::player {

// An 8-bit sRGB RGB image, top row first.
struct Image {
    int width = 0;
    int height = 0;
    std::vector<std::uint8_t> rgb;  // width * height * 3

    Image() = default;
    Image(int w, int h)
        : width(w), height(h), rgb(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3) {}
    std::uint8_t* pixel(int x, int y) {
        return &rgb[(static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                     static_cast<std::size_t>(x)) *
                    3];
    }
    const std::uint8_t* pixel(int x, int y) const {
        return &rgb[(static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                     static_cast<std::size_t>(x)) *
                    3];
    }
};

// Throw std::runtime_error naming the file.
void write_png(const std::filesystem::path& path, const Image& image);
Image read_png(const std::filesystem::path& path);

struct Camera {
    formats::Vec3 eye{0, 0, 0.6f};
    formats::Vec3 target{0, 0, 0};
    formats::Vec3 up{0, 1, 0};
    float fov_y_degrees = 22;
    float near_plane = 0.05f;
    float far_plane = 5;

    // Looks at the face from the front (+z): the box from the chin to above the eyes when the
    // head has feature points 2.1, 3.5 and 3.6, else the whole mesh's bounds, filling `fill` of
    // the image height (or width, if that is the tighter one).
    static Camera framing(const formats::HeadAsset& head, float aspect, float fill = 0.9f);
    static Camera framing(const formats::Vec3& min, const formats::Vec3& max, float aspect,
                          float fill = 0.9f);
};

struct RenderOptions {
    int width = 512;
    int height = 512;
    int samples = 4;                                                // multisampling; 1 = none
    std::array<float, 3> background_top{0.23f, 0.25f, 0.29f};       // sRGB
    std::array<float, 3> background_bottom{0.07f, 0.075f, 0.085f};  // sRGB
};

class Renderer {
  public:
    // The context must be current (and stay alive). Uploads the mesh; the camera frames it.
    // Throws GlError (shader, framebuffer or missing GL entry points).
    Renderer(GlContext& context, const formats::HeadAsset& head, const RenderOptions& options = {});
    // The same, starting from the rig's current positions and normals (which the rig computes
    // itself, so a head stored without normals shades right from the first frame).
    Renderer(GlContext& context, const FaceRig& rig, const RenderOptions& options = {});
    ~Renderer();
    Renderer(const Renderer&) = delete;
    Renderer& operator=(const Renderer&) = delete;

    const RenderOptions& options() const;
    const Camera& camera() const;
    void set_camera(const Camera& camera);
    // New image size (re-creates the framebuffer; the camera keeps its aspect unless reframed).
    void resize(int width, int height);

    // Uploads the vertices of a range (positions and normals, as the rig holds them).
    void update(std::span<const formats::Vec3> positions, std::span<const formats::Vec3> normals,
                DirtyRange range);
    void update(const FaceRig& rig, DirtyRange range) {
        update(rig.positions(), rig.normals(), range);
    }

    // Draws the head into the off-screen framebuffer.
    void render();
    // The last render() as an image (waits for the GPU).
    Image read_image();
    void read_image(Image& into);
    // Copies the last render() into the default framebuffer of a window of this size, scaled.
    void present(int framebuffer_width, int framebuffer_height);

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace facecast::player
