// three.js's own GLTFLoader on an exported .gltf: prints each mesh's vertex count and, for the
// vertices asked for of each baked mesh, max(0, sum_i L_i T_i) from the _BASIS_SH<k> attributes as
// three.js loaded them (it lowercases custom attribute names) and the radiance in the light's extras.
// usage: node shadows.mjs FILE.gltf VERTEX...
import fs from "node:fs";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";

// node has no ProgressEvent, which three's FileLoader reports a data: URI's progress with.
globalThis.ProgressEvent ??= class ProgressEvent extends Event {
  constructor(type, init = {}) { super(type); Object.assign(this, init); }
};

const text = fs.readFileSync(process.argv[2], "utf8");
const vertices = process.argv.slice(3).map(Number);
const gltf = await new Promise((done, fail) => new GLTFLoader().parse(text, "", done, fail));
const radiance = gltf.parser.json.extensions?.EXT_lights_image_based?.lights[0].extras?.basis_lighting_radiance;
const out = {};
gltf.scene.traverse((object) => {
  if (!object.isMesh) return;
  const attributes = object.geometry.attributes;
  out[object.name + ":count"] = attributes.position.count;
  if (radiance === undefined) return;
  const terms = Object.keys(attributes).filter((k) => k.startsWith("_basis_sh")).length * 4;
  out[object.name] = vertices.map((v) => [0, 1, 2].map((c) => {
    let sum = 0;
    for (let i = 0; i < Math.min(terms, radiance.coefficients.length); i++) {
      const attribute = attributes[`_basis_sh${Math.floor(i / 4)}`];
      sum += attribute.array[v * 4 + (i % 4)] * radiance.coefficients[i][c];
    }
    return Math.max(sum, 0);
  }));
});
console.log(JSON.stringify(out));
