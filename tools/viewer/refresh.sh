#!/usr/bin/env bash
# Refresh the three.js that the viewer page bundles (stepcli/viewer/three/) from the
# version pinned in tools/viewer/package.json and package-lock.json (`make viewer-lib`).
#
# 0.185.1 is the newest three.js release that ships minified builds (0.186 dropped
# them): the page inlines three.core.min.js and three.module.min.js as they are, so
# no bundler or minifier is needed, and a 0.8 s transition page stays well under 2 MB.
# OrbitControls (the camera) comes from the same package, unminified.
set -euo pipefail
cd "$(dirname "$0")"
npm ci --no-audit --no-fund
dest=../../stepcli/viewer/three
mkdir -p "$dest"
cp node_modules/three/build/three.core.min.js node_modules/three/build/three.module.min.js "$dest/"
cp node_modules/three/examples/jsm/controls/OrbitControls.js "$dest/"
cp node_modules/three/LICENSE "$dest/LICENSE"
node -p '"three " + require("./node_modules/three/package.json").version' > "$dest/VERSION"
echo "stepcli/viewer/three: $(cat "$dest/VERSION")"
