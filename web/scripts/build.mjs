// Copy the pinned browser assets (and their licences) from node_modules into web/vendor/,
// which the API app serves at /vendor/.  Run by `npm ci` (postinstall) or `npm run build`.
import { cpSync, mkdirSync, readFileSync, rmSync, writeFileSync } from "node:fs";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const web = join(dirname(fileURLToPath(import.meta.url)), "..");
const vendor = join(web, "vendor");

// package -> files to ship, relative to the package's folder in node_modules.
const ASSETS = {
  leaflet: ["dist/leaflet.js", "dist/leaflet.css", "dist/images", "LICENSE"],
  uplot: ["dist/uPlot.iife.min.js", "dist/uPlot.min.css", "LICENSE"],
};

rmSync(vendor, { recursive: true, force: true });
const manifest = {};
for (const [name, files] of Object.entries(ASSETS)) {
  const source = join(web, "node_modules", name);
  const { version, license } = JSON.parse(readFileSync(join(source, "package.json"), "utf8"));
  mkdirSync(join(vendor, name), { recursive: true });
  for (const file of files) {
    cpSync(join(source, file), join(vendor, name, file.split("/").pop()), { recursive: true });
  }
  manifest[name] = { version, license, files: files.map((file) => file.split("/").pop()) };
}
writeFileSync(join(vendor, "manifest.json"), `${JSON.stringify(manifest, null, 2)}\n`);
console.log(`web/vendor: ${Object.entries(manifest).map(([n, m]) => `${n} ${m.version}`).join(", ")}`);
