// The face's shading (fragment shader body, GLSL 3.30 core and GLSL ES 3.00 alike), shared by
// the native renderer (player/src/renderer.cpp, embedded at build time) and the web viewer
// (web/src/js/face_shading.js, copied into build/web/js by web/build.sh): one shading model.
// Each side puts its own "#version", precision and "#define SHADING k" (0 surfaces, 2 mouth
// interior, 3 teeth, 4 hair) before it; the inputs are the world position and normal, the eye,
// the part's linear colour and material (wrap, specular strength, shininess) and the lips' front.
//
in vec3 v_position;
in vec3 v_normal;
uniform vec3 u_eye;
uniform vec4 u_color;        // linear RGBA
uniform vec3 u_material;     // wrap, specular strength, shininess
uniform float u_cavity_z;    // the lips' front
uniform float u_cavity_scale;
out vec4 o_color;

// Key (warm, from the face's upper right as seen by the camera), fill (cool, opposite), back.
const vec3 kKeyDir = vec3(-0.4193, 0.4992, 0.7587);
const vec3 kKeyCol = vec3(1.35, 1.22, 1.08);
const vec3 kFillDir = vec3(0.7593, 0.05, 0.6494);
const vec3 kFillCol = vec3(0.2, 0.25, 0.34);
const vec3 kBackDir = vec3(0.1208, 0.6039, -0.7951);
const vec3 kBackCol = vec3(0.5, 0.5, 0.55);
const vec3 kSky = vec3(0.2, 0.22, 0.26);
const vec3 kGround = vec3(0.09, 0.075, 0.065);

// x^n for x in [0, 1]: exp2(n log2 x) with ln x from its series about 1 (-u - u^2/2 - u^3/3,
// u = 1 - x), which is exact to 1e-4 of the peak wherever a highlight shows and costs llvmpipe
// half of what pow() does.
float highlight(float x, float n) {
    float u = 1.0 - x;
    return exp2(-1.442695 * n * u * (1.0 + u * (0.5 + u * 0.333333)));
}

// Wrapped Lambert (the wrap is the material's: wide on skin, about nothing on eyes and teeth),
// and warm where the light falls off: light that enters skin comes out a little beyond where it
// fell, its red furthest, so the edge of a shadow is a soft warm band rather than a grey line.
// Only there: the lit and the shaded skin keep their colour.
const vec3 kScatter = vec3(0.35, 0.09, 0.04);
vec3 diffuse(vec3 n, vec3 l) {
    float w = u_material.x;
    float d = dot(n, l);
    float edge = max(1.0 - abs(d) / (w + 0.001), 0.0);
    return vec3(max((d + w) / (1.0 + w), 0.0)) + kScatter * (w * edge * edge);
}

void main() {
    vec3 n = normalize(v_normal);
#if SHADING == 2
    // Seen from inside as well (not culled). Every other kind culls its back faces.
    if (!gl_FrontFacing) n = -n;
#endif
    vec3 v = normalize(u_eye - v_position);
    vec3 albedo = u_color.rgb;
    // Key light: wrapped Lambert and normalised Blinn-Phong with Schlick's Fresnel.
    float ndl = dot(n, kKeyDir);
    vec3 h = normalize(kKeyDir + v);
    float f = 1.0 - max(dot(h, v), 0.0);
    float f2 = f * f;
    float fresnel = 0.04 + 0.96 * f2 * f2 * f;
#if SHADING == 4
    // Hair: a cap, not strands, so the strands' direction is made up: round the head's
    // left-right axis (back over the top, down the sides and the back). The highlight runs
    // across the strands as on real hair (Kajiya-Kay), broken up by the cap's locks, instead of
    // the round spot of a plastic shell. (No streaks drawn here: the shader sees only where the
    // surface is now, and a pattern made from that would slide over the hair as the head turns.)
    vec3 strand = cross(n, vec3(1.0, 0.0, 0.0)) + vec3(0.0, -0.35, 0.0);
    strand = normalize(strand - n * dot(n, strand));
    float th = dot(strand, h);
    float spec = highlight(sqrt(max(1.0 - th * th, 0.0)), u_material.z) * u_material.y *
                 clamp(ndl * 2.0 + 0.3, 0.0, 1.0);
#else
    float spec = ndl > 0.0 ? highlight(max(dot(n, h), 0.0), u_material.z) * (u_material.z + 8.0) * 0.0398 *
                                 fresnel * u_material.y * min(ndl * 4.0, 1.0)
                           : 0.0;
#endif
    vec3 c = kKeyCol * (albedo * diffuse(n, kKeyDir) + spec);
    // Fill and back light (diffuse), hemispheric ambient, a rim at grazing angles.
    c += albedo * (kFillCol * diffuse(n, kFillDir) + kBackCol * max(dot(n, kBackDir), 0.0) +
                   mix(kGround, kSky, 0.5 + 0.5 * n.y));
    float nv = 1.0 - max(dot(n, v), 0.0);
    // The mouth and the teeth: darker the deeper behind the lips.
#if SHADING == 2
    // Soon dark: the lips and cheeks shade the inside, and its walls are never lit as the face
    // is; what light there is is soft (the mouth's wrap is wide, its specular faint).
    c *= mix(0.02, 0.55, exp(-max(u_cavity_z - v_position.z, 0.0) / (0.7 * u_cavity_scale)));
#else
    c += 0.22 * nv * nv * nv * kSky;
#endif
#if SHADING == 3
    c *= mix(0.25, 1.0, exp(-max(u_cavity_z - v_position.z, 0.0) / (2.5 * u_cavity_scale)));
#endif
    // Linear light to sRGB: 1.138 sqrt(c) - 0.138 c is within 0.5% of the sRGB curve above 0.05
    // (3/255 at worst near black), and much cheaper on llvmpipe than an sRGB framebuffer.
    c = clamp(c, 0.0, 1.0);
    o_color = vec4(1.138 * sqrt(c) - 0.138 * c, u_color.a);
}
