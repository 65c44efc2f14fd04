// three.js's own ObjectLoader on a LightProbe JSON: prints getIrradianceAt at the unit normals
// given as a JSON list on stdin, one RGB triple each.
// usage: node three.mjs FILE.lightprobe.json < normals.json
import fs from "node:fs";
import { ObjectLoader, Vector3 } from "three";

const probe = new ObjectLoader().parse(JSON.parse(fs.readFileSync(process.argv[2], "utf8")));
const normals = JSON.parse(fs.readFileSync(0, "utf8"));
console.log(JSON.stringify({
  type: probe.type,
  irradiance: normals.map(([x, y, z]) => {
    const e = probe.sh.getIrradianceAt(new Vector3(x, y, z), new Vector3());
    return [e.x, e.y, e.z].map((c) => c * probe.intensity);
  }),
}));
