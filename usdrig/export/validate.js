// Run the Khronos glTF Validator (npm package gltf-validator) on one .glb or .gltf file and
// print its report as JSON on stdout. Usage: node validate.js FILE [FOLDER_WITH_NODE_MODULES...]
// The folders are searched for gltf-validator before node's own search paths.
"use strict";
const fs = require("fs");
const path = require("path");

const [file, ...folders] = process.argv.slice(2);
let validator;
try {
  validator = require(require.resolve("gltf-validator", { paths: [...folders, ...module.paths] }));
} catch (error) {
  process.stderr.write("gltf-validator not found\n");
  process.exit(3);
}
const full = path.resolve(file);
validator
  .validateBytes(new Uint8Array(fs.readFileSync(full)), {
    uri: path.basename(full),
    maxIssues: 0,
    writeTimestamp: false,
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        fs.readFile(path.resolve(path.dirname(full), decodeURIComponent(uri)), (error, data) =>
          error ? reject(error.toString()) : resolve(new Uint8Array(data)));
      }),
  })
  .then(
    (report) => process.stdout.write(JSON.stringify(report) + "\n"),
    (error) => {
      process.stderr.write(String(error).split("\n")[0] + "\n");
      process.exit(4);
    });
