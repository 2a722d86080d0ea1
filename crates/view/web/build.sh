#!/usr/bin/env bash
# Rebuilds ../assets/vendor.js (three.js, its BVH loader and orbit controls, tree-shaken and
# minified) from the versions pinned in package-lock.json. The output is committed and embedded
# in the binary, so building ggflow needs no Node.js; run this only to change three.js.
set -euo pipefail
cd "$(dirname "$0")"
npm ci --no-audit --no-fund
npx esbuild vendor.js --bundle --minify --format=esm --legal-comments=eof --outfile=../assets/vendor.js
cp node_modules/three/LICENSE ../assets/three.LICENSE
