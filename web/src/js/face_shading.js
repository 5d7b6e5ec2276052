// The face as the native player draws it (player/src/renderer.cpp), in three.js: the same
// fragment shader (js/face_shading.frag, which web/build.sh copies from player/src), the same
// parts' kinds, materials, culling and blending, the same background gradient and the same
// camera framing. web/test/render_compare.test.mjs compares the two pictures of a frame.
import * as THREE from 'three';

// RenderOptions' defaults (player/include/facecast/player/renderer.hpp), sRGB.
export const BACKGROUND_TOP = [0.23, 0.25, 0.29];
export const BACKGROUND_BOTTOM = [0.07, 0.075, 0.085];
export const FOV_Y_DEGREES = 22;

const VERTEX = `precision highp float;
in vec3 position;
in vec3 normal;
uniform mat4 modelMatrix;
uniform mat4 viewMatrix;
uniform mat4 projectionMatrix;
out vec3 v_position;
out vec3 v_normal;
void main() {
  vec4 world = modelMatrix * vec4(position, 1.0);
  v_position = world.xyz;
  v_normal = mat3(modelMatrix) * normal;
  gl_Position = projectionMatrix * viewMatrix * world;
}
`;

const BACKGROUND_VERTEX = `precision highp float;
in vec3 position;
out float v_y;
void main() {
  v_y = position.y * 0.5 + 0.5;
  gl_Position = vec4(position.xy, 1.0, 1.0);
}
`;
const BACKGROUND_FRAGMENT = `precision highp float;
in float v_y;
uniform vec3 u_top;
uniform vec3 u_bottom;
out vec4 o_color;
void main() { o_color = vec4(mix(u_bottom, u_top, clamp(v_y, 0.0, 1.0)), 1.0); }
`;

// The fragment shader's source (the native renderer's, as a file next to this module).
export async function loadShading(url = new URL('./face_shading.frag', import.meta.url)) {
  const response = await fetch(url);
  if (!response.ok) throw new Error(`${url}: HTTP ${response.status}`);
  return response.text();
}

// renderer.cpp's part_kind: 0 skin, 1 lips, 2 mouth interior, 3 teeth, 4 eyes, 5 lashes, brows
// and beard, 6 hair.
export function partKind(name) {
  const n = name.toLowerCase();
  const has = (s) => n.includes(s);
  if (has('teeth') || has('tooth')) return 3;
  if (has('mouth') || has('interior') || has('cavity') || has('gum') || has('tongue') || has('throat')) return 2;
  if (has('lip')) return 1;
  if (has('eye') && (has('white') || has('sclera') || has('ball'))) return 4;
  if (has('iris') || has('pupil') || has('cornea') || has('sclera')) return 4;
  if (has('lash') || has('brow') || has('beard')) return 5;
  if (has('hair')) return 6;
  return 0;
}

// renderer.cpp's part_hidden: overlays meant for transparency the renderer leaves out.
export function partHidden(name, alpha) {
  const n = name.toLowerCase();
  return alpha < 0.02 || n.includes('occlusion') || n.includes('lacrimal') || n.includes('eyeblend');
}

// The uniforms renderer.cpp gives a part (its look_of and shininess_of): wrap, specular
// strength, shininess.
const LOOKS = [
  [0.4, 0.3], // skin
  [0.4, 0.45], // lips
  [0.6, 0.04], // mouth interior, tongue
  [0.1, 0.28], // teeth
  [0.05, 1.0], // eyes
  [0.15, 0.05], // lashes, brows, beard
  [0.25, 0.12], // hair
];
function materialOf(kind, roughness) {
  const rough = Math.min(1, Math.max(0.08, roughness));
  const shininess = kind === 6 ? 20 + 120 * (1 - rough) : Math.min(1024, Math.max(4, 2 / rough ** 4 - 2));
  return new THREE.Vector3(LOOKS[kind][0], LOOKS[kind][1], shininess);
}

// renderer.cpp's shading kinds (face_shading.frag's SHADING).
function shadingOf(kind) {
  return kind === 2 ? 2 : kind === 3 ? 3 : kind === 6 ? 4 : 0;
}

// The lips' front (feature points 2.2, 2.3, 8.1, 8.2 at rest, else the front of the mouth and
// teeth parts) and the cavity's depth scale (0.22 of the mouth width), as renderer.cpp has them.
function cavityOf(rig, kinds) {
  let z = -Infinity;
  for (const name of ['2.2', '2.3', '8.1', '8.2']) {
    const v = rig.featurePoints[name];
    if (v !== undefined && v < rig.vertexCount) z = Math.max(z, rig.rest[3 * v + 2]);
  }
  if (z === -Infinity)
    for (const g of rig.geometry.groups) {
      if (kinds[g.materialIndex] !== 2 && kinds[g.materialIndex] !== 3) continue;
      for (let i = g.start; i < g.start + g.count; ++i) z = Math.max(z, rig.rest[3 * rig.index[i] + 2]);
    }
  if (z === -Infinity) z = 0;
  const mw = rig.fapu.MW0;
  return { z, scale: mw > 0 ? mw * 0.22 : 0.01 };
}

// Replaces the rig mesh's glTF materials by the native shading, one material per part.
export function applyShading(rig, fragmentSource) {
  const mesh = rig.mesh;
  const gltf = Array.isArray(mesh.material) ? mesh.material : [mesh.material];
  const kinds = gltf.map((m, i) => partKind(rig.parts[i] || m.name || ''));
  const cavity = cavityOf(rig, kinds);
  const materials = gltf.map((m, i) => {
    const kind = kinds[i];
    const alpha = m.opacity ?? 1;
    const translucent = alpha < 0.999;
    const material = new THREE.RawShaderMaterial({
      glslVersion: THREE.GLSL3,
      vertexShader: VERTEX,
      fragmentShader: `precision highp float;\n${fragmentSource}`,
      defines: { SHADING: shadingOf(kind) },
      uniforms: {
        u_eye: { value: new THREE.Vector3() },
        u_color: { value: new THREE.Vector4(m.color.r, m.color.g, m.color.b, alpha) },
        u_material: { value: materialOf(kind, m.roughness ?? 1) },
        u_cavity_z: { value: cavity.z },
        u_cavity_scale: { value: cavity.scale },
      },
      // back faces culled but for the mouth interior, which is seen from inside
      side: kind === 2 ? THREE.DoubleSide : THREE.FrontSide,
      transparent: translucent,
      depthWrite: !translucent,
      blending: translucent ? THREE.NormalBlending : THREE.NoBlending,
    });
    material.name = m.name;
    material.visible = !partHidden(rig.parts[i] || m.name || '', alpha);
    // the eye the shader lights for: the camera drawing this frame
    material.onBeforeRender = (renderer, scene, camera) => {
      material.uniforms.u_eye.value.setFromMatrixPosition(camera.matrixWorld);
    };
    return material;
  });
  mesh.material = materials;
  return materials;
}

// The background gradient (sRGB values written as they are), behind everything.
export function makeBackground(top = BACKGROUND_TOP, bottom = BACKGROUND_BOTTOM) {
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array([-1, -1, 0, 3, -1, 0, -1, 3, 0]), 3));
  const material = new THREE.RawShaderMaterial({
    glslVersion: THREE.GLSL3,
    vertexShader: BACKGROUND_VERTEX,
    fragmentShader: BACKGROUND_FRAGMENT,
    uniforms: { u_top: { value: new THREE.Vector3(...top) }, u_bottom: { value: new THREE.Vector3(...bottom) } },
    depthTest: false,
    depthWrite: false,
  });
  const mesh = new THREE.Mesh(geometry, material);
  mesh.frustumCulled = false;
  mesh.renderOrder = -1;
  return mesh;
}

// Camera::framing of a box: its height (or width) fills `fill` of the picture at its front.
function frameBox(camera, lo, hi, aspect, fill) {
  const center = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2];
  const halfH = Math.max((hi[1] - lo[1]) / 2, 1e-4), halfW = Math.max((hi[0] - lo[0]) / 2, 1e-4);
  const tanHalf = Math.tan(((FOV_Y_DEGREES * Math.PI) / 180) / 2);
  const need = Math.max(halfH, halfW / Math.max(aspect, 1e-3)) / (fill * tanHalf);
  const depth = hi[2] - lo[2];
  camera.fov = FOV_Y_DEGREES;
  camera.aspect = aspect;
  camera.near = Math.max((need - depth / 2) * 0.5, 1e-3);
  camera.far = need + depth * 2 + 1;
  camera.up.set(0, 1, 0);
  camera.position.set(center[0], center[1], center[2] + need);
  camera.lookAt(center[0], center[1], center[2]);
  camera.updateProjectionMatrix();
}

// Camera::framing of a head: from just below the chin (2.1) to the forehead, as wide as the eyes'
// (3.5, 3.6) separation allows for the cheeks; the whole rest mesh without those points.
export function frameHead(camera, rig, aspect, fill = 0.9) {
  const p = rig.rest;
  const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  for (let i = 0; i < p.length; i += 3)
    for (let k = 0; k < 3; ++k) {
      lo[k] = Math.min(lo[k], p[i + k]);
      hi[k] = Math.max(hi[k], p[i + k]);
    }
  const fp = (name) => {
    const v = rig.featurePoints[name];
    return v !== undefined && v < rig.vertexCount ? [p[3 * v], p[3 * v + 1], p[3 * v + 2]] : null;
  };
  const chin = fp('2.1'), le = fp('3.5'), re = fp('3.6');
  if (chin && le && re) {
    const eyeY = (le[1] + re[1]) / 2, span = eyeY - chin[1], es = Math.abs(le[0] - re[0]);
    if (span > 0 && es > 0) {
      const cx = (le[0] + re[0]) / 2;
      frameBox(camera, [cx - es * 1.2, chin[1] - span * 0.1, lo[2]], [cx + es * 1.2, eyeY + span * 0.6, hi[2]], aspect, fill);
      return;
    }
  }
  frameBox(camera, lo, hi, aspect, fill);
}
