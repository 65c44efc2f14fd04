// Filament's own KTX1 reader (its Ktx1Bundle, compiled to WebAssembly in the npm package) on a
// cmgen-style _ibl.ktx: prints what Filament's createIblFromKtx1 reads from it, every level's
// faces as float32 values, and the "sh" metadata.
// usage: node filament.mjs FILE_ibl.ktx
import fs from "node:fs";
import { createRequire } from "node:module";

const Filament = createRequire(import.meta.url)("filament");
const bytes = fs.readFileSync(process.argv[2]);
const module = await Filament(); // the WebAssembly module itself: no engine or GPU needed to read a KTX
const buffer = new module.driver$BufferDescriptor(bytes.length);
buffer.getBytes().set(bytes);
const ktx = new module.Ktx1Bundle(buffer);
const info = ktx.info();
const levels = [];
for (let level = 0; level < ktx.getNumMipLevels(); level++) {
  const blob = ktx._getCubeBlob(level); // the six faces of a level, as Filament uploads them
  const b = blob.getBytes();
  levels.push(Array.from(new Float32Array(b.buffer.slice(b.byteOffset, b.byteOffset + b.byteLength))));
  blob.delete();
}
console.log(JSON.stringify({
  cubemap: ktx.isCubemap(),
  info: Object.fromEntries(["glType", "glTypeSize", "glFormat", "glInternalFormat", "glBaseInternalFormat",
    "pixelWidth", "pixelHeight", "pixelDepth"].map((k) => [k, info[k]])),
  sh: ktx.getMetadata("sh"),
  levels,
}));
