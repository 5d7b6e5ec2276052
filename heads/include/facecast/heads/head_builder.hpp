// Building heads: the project's own procedural head, and heads built from a neutral mesh with
// ARKit-named blendshapes (ICT-FaceKit's layout, or any glTF with such morph targets). What the
// player reads (formats::read_head) these make (formats::write_head, facecast-head).
#pragma once

#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "facecast/formats/head.hpp"

namespace facecast::heads {

// The default head, made entirely by code (no third-party data): a stylized head with neck and
// ears; lips with a mouth opening and inner lip contour, a mouth cavity, upper and lower teeth,
// a tongue; eyeballs (white, iris, pupil) under upper and lower eyelids, upper lashes; brows; a
// sculpted hair cap. Feature points for the FDPs of every FAP (2.x, 3.x, 4.x, 5.x, 6.x, 8.x, 9.x,
// 10.x, 11.1), FAPU measured on them, displacement fields or rotations for FAPs 3-68, and the 15
// visemes. `detail` scales the grids (1: about 32k vertices, 60k triangles; 0.5: about 10k, 19k).
formats::HeadAsset default_head(double detail = 1.0);

// The 15 MPEG-4 visemes as low-level FAP values (FAPU): jaw, inner and outer lips, corners,
// protrusion, chin and tongue tip. Any head whose fields follow the FAPU (one unit moves a
// feature point by one FAPU) shows them alike; every builder here uses them.
std::vector<formats::VisemeDefinition> standard_visemes();

// One term of a FAP's blendshape recipe: `weight` times a blendshape, restricted to a region.
enum class Region {
    All,
    Upper,  // what does not follow the jaw (jawOpen), i.e. the upper lip and above;
            // for the eyelid FAPs (19-22): above the eye's centre line
    Lower,  // what follows the jaw; for the eyelid FAPs: below the eye's centre line
    Left,   // the face's left half (+x), blended across the middle
    Right,  // the face's right half
};

struct BlendshapeTerm {
    std::string_view
        shape;  // ARKit name, e.g. "jawOpen", "mouthSmile_L" ("mouthSmileLeft" is read as that)
    float weight = 1;
    Region region = Region::All;
};

// How one direction of a FAP is made of blendshapes: the field is the weighted sum, scaled so
// that one FAP unit moves the FAP's feature point by one FAPU along the FAP's direction. Lip
// FAPs are further split between the inner (2.x) and outer (8.x) contour, and the mid-lip ones
// along the mouth (knots at the mid points 2.6/2.2/2.7, ...), the brow raisers into thirds
// (4.1, 4.3, 4.5): FAPs sent together add up to the whole blendshape. A recipe whose shape
// moves its point less than a twentieth of the FAP's range is left out (it would be scaled up
// many times).
struct BlendshapeRecipe {
    int fap = 0;
    bool negative = false;  // for values < 0 (else > 0)
    std::vector<BlendshapeTerm> terms;
    std::string_view feature_point;  // whose motion sets the scale ("" = the FAP table's FDP)
};

// The FAP -> ARKit blendshape mapping both builders use (the table in formats/README.md).
std::span<const BlendshapeRecipe> blendshape_fap_table();

struct BlendshapeHeadOptions {
    std::string name;
    std::string source;
    double unit_scale = 1.0;         // model units -> metres (ICT's OBJ is in centimetres: 0.01)
    double min_displacement = 1e-5;  // metres at the FAP's full range: entries below are dropped
    bool keep_hidden_parts =
        false;  // ICT: keep the overlay meshes (lacrimal fluid, occlusion, blend)
};

// A mesh with named blendshapes and the feature points needed (at least 2.1-2.5, 3.1, 3.3,
// 3.5, 3.6, 8.1-8.4, 9.15; more are used when present) -> a head. FAPs whose blendshapes are
// missing are left out; rotations for the head (48-50) are added about 7.1 (estimated when
// absent). Throws std::invalid_argument naming what is missing.
formats::HeadAsset head_from_blendshapes(
    const formats::MorphTargetMesh& mesh,
    std::vector<std::pair<std::string, std::uint32_t>> feature_points,
    const BlendshapeHeadOptions& options);

// ICT-FaceKit's folder (generic_neutral_mesh.obj[.gz], ict_expressions_sparse.txt[.gz],
// vertex_indices.json): feature points from its 68 landmark vertices; the eye overlays are
// dropped (no transparency), the iris split into iris and pupil. Throws std::runtime_error
// naming the file and line.
formats::HeadAsset ict_head(const std::filesystem::path& dir, BlendshapeHeadOptions options = {});

// ICT-FaceKit's folder as a mesh with its 53 ARKit-named blendshapes (centimetres, the OBJ's
// units; overlays dropped, iris split, lips in a part of their own), e.g. to export it with
// write_morph_target_glb() as a test input for gltf_blendshape_head().
formats::MorphTargetMesh ict_blendshapes(const std::filesystem::path& dir,
                                         bool keep_hidden_parts = false);

// A plain glTF binary with one mesh: a primitive per part sharing float positions and normals,
// and every blendshape as a float morph target (mesh.extras.targetNames), positions scaled by
// unit_scale. What avatar tools export; read back by formats::read_morph_target_mesh().
void write_morph_target_glb(const std::filesystem::path& path, const formats::MorphTargetMesh& mesh,
                            double unit_scale = 1.0);

// Any glTF with ARKit-named morph targets (formats::read_morph_target_mesh): feature points
// found from the blendshapes themselves (where jawOpen, mouthSmile_*, eyeBlink_*, eyeLook*
// and browInnerUp_* move the mesh most) and the mesh's shape.
formats::HeadAsset gltf_blendshape_head(const std::filesystem::path& file,
                                        BlendshapeHeadOptions options = {});

}  // namespace facecast::heads
