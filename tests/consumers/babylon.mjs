// Babylon.js's own glTF loader on NullEngine: loads one asset and prints what its
// EXT_lights_image_based light became: the pre-scaled harmonics of the environment texture's
// spherical polynomial (what its PBR shader evaluates, DEFAULT_USE_SPHERICAL_HARMONICS), its
// level, size and LOD scale, the world matrix of the loader's root node (its handedness change), and
// the meshes it loaded with their vertex counts, and the ambient (occlusion) texture each one's material reads.
// usage: node babylon.mjs FILE.gltf [right-handed]
// NullEngine has no GPU and node no image decoder, so the two calls that would need them (a raw
// cube texture's creation, a PNG's decode for upload) are stand-ins that keep the face's bytes
// and size; everything the loader reads from the file goes through Babylon's own code.
import fs from "node:fs";
import { NullEngine } from "@babylonjs/core/Engines/nullEngine.js";
import { InternalTexture } from "@babylonjs/core/Materials/Textures/internalTexture.js";
import { AppendSceneAsync } from "@babylonjs/core/Loading/sceneLoader.js";
import { Scene } from "@babylonjs/core/scene.js";
import "@babylonjs/core/Materials/Textures/baseTexture.polynomial.js";
import "@babylonjs/loaders/glTF/2.0/index.js";

const engine = new NullEngine();
engine.createRawCubeTexture = (data, size, format, type) => {
  const texture = new InternalTexture(engine, 8 /* InternalTextureSource.CubeRaw */);
  Object.assign(texture, { isCube: true, width: size, height: size, baseWidth: size, baseHeight: size, format, type });
  return texture;
};
const faces = [];
engine._features.forceBitmapOverHTMLImageElement = true;
engine.createImageBitmap = async (blob) => {
  const bytes = new Uint8Array(await blob.arrayBuffer());
  faces.push(bytes.length);
  const view = new DataView(bytes.buffer);  // PNG IHDR: width and height at bytes 16 and 20
  return { width: view.getUint32(16), height: view.getUint32(20), close() {} };
};
engine._uploadImageToTexture = () => {};
const scene = new Scene(engine);
scene.useRightHandedSystem = process.argv[3] === "right-handed";  // Babylon's default is left-handed
await AppendSceneAsync("data:" + fs.readFileSync(process.argv[2], "utf8"), scene, { pluginExtension: ".gltf" });
const texture = scene.environmentTexture;
const h = texture.sphericalPolynomial.preScaledHarmonics;
const v = (c) => [c.x, c.y, c.z];
const root = scene.getNodeByName("__root__");
console.log(JSON.stringify({
  harmonics: ["l00", "l1_1", "l10", "l11", "l2_2", "l2_1", "l20", "l21", "l22"].map((k) => v(h[k])),
  level: texture.level, size: texture.getSize().width, lodGenerationScale: texture.lodGenerationScale,
  faces: faces.length, root: root ? Array.from(root.computeWorldMatrix(true).m) : null,
  rightHanded: scene.useRightHandedSystem,
  meshes: Object.fromEntries(scene.meshes.filter((m) => m.getTotalVertices() > 0).map((m) => [m.name, m.getTotalVertices()])),
  // each mesh's ambient (glTF occlusion) texture as its material reads it: the UV set, grey or not, its size
  occlusion: Object.fromEntries(scene.meshes.filter((m) => m.material?.ambientTexture).map((m) => {
    const t = m.material.ambientTexture;
    return [m.name, { coordinatesIndex: t.coordinatesIndex, grayscale: m.material.useAmbientInGrayScale,
                      strength: m.material.ambientTextureStrength,
                      uvs: m.isVerticesDataPresent(t.coordinatesIndex ? `uv${t.coordinatesIndex + 1}` : "uv") }];
  })),
}));
