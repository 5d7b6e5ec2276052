// The face's shading (fragment shader body, GLSL 3.30 core and GLSL ES 3.00 alike), shared by
// the native renderer (player/src/renderer.cpp, embedded at build time) and the web viewer
// (web/src/js/face_shading.js, copied into build/web/js by web/build.sh): one shading model.
// Each side puts its own "#version", precision and "#define SHADING k" (0 surfaces, 2 mouth
// interior, 3 teeth) before it; the inputs are the world position and normal, the eye, the
// part's linear colour and material (wrap, specular strength, shininess) and the lips' front.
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

vec3 diffuse(vec3 n, vec3 l) {
    return vec3(max((dot(n, l) + u_material.x) / (1.0 + u_material.x), 0.0));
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
    float spec = ndl > 0.0 ? highlight(max(dot(n, h), 0.0), u_material.z) * (u_material.z + 8.0) * 0.0398 *
                                 fresnel * u_material.y * min(ndl * 4.0, 1.0)
                           : 0.0;
    vec3 c = kKeyCol * (albedo * diffuse(n, kKeyDir) + spec);
    // Fill and back light (diffuse), hemispheric ambient, a rim at grazing angles.
    c += albedo * (kFillCol * diffuse(n, kFillDir) + kBackCol * max(dot(n, kBackDir), 0.0) +
                   mix(kGround, kSky, 0.5 + 0.5 * n.y));
    float nv = 1.0 - max(dot(n, v), 0.0);
    // The mouth and the teeth: darker the deeper behind the lips.
#if SHADING == 2
    c *= mix(0.06, 0.85, exp(-max(u_cavity_z - v_position.z, 0.0) / u_cavity_scale));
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
