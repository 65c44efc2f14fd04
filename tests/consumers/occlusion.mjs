// three.js's own GLTFLoader on an exported glTF: prints, for each mesh, the ambient-occlusion map
// its material got from the glTF's occlusionTexture: the UV channel it reads, whether the geometry
// has that channel, its intensity and its image's size.
// usage: node occlusion.mjs FILE.gltf
// node has no image decoder: createImageBitmap (what GLTFLoader's ImageBitmapLoader calls on the
// fetched image bytes) is a stand-in keeping the PNG's size; the rest is three's own code.
import fs from "node:fs";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";

globalThis.ProgressEvent ??= class ProgressEvent extends Event {
  constructor(type, init = {}) { super(type); Object.assign(this, init); }
};
globalThis.self ??= globalThis;  // where GLTFLoader finds URL.createObjectURL for an image in a buffer view
globalThis.createImageBitmap = async (blob) => {
  const view = new DataView(await blob.arrayBuffer());  // PNG IHDR: width and height at bytes 16 and 20
  return { width: view.getUint32(16), height: view.getUint32(20), close() {} };
};

const text = fs.readFileSync(process.argv[2], "utf8");
const gltf = await new Promise((done, fail) => new GLTFLoader().parse(text, "", done, fail));
const out = {};
gltf.scene.traverse((object) => {
  if (!object.isMesh) return;
  const map = object.material.aoMap;
  const channel = map ? map.channel : null;
  out[object.name] = map ? { channel, uvs: object.geometry.attributes[channel ? `uv${channel}` : "uv"] !== undefined,
                             intensity: object.material.aoMapIntensity, size: map.image.width } : null;
});
console.log(JSON.stringify(out));
